"""A pytest plugin (``-p sigint_plugin`` in pyproject's addopts): SIGINT reaches the tests even
when the test command starts with SIGINT ignored, as every command started in the background by
a non-interactive shell does (POSIX: ``cmd &`` in a CI script), and as the processes the tests
start would inherit. The Ctrl-C tests of the FMUs, the master and the studies need it."""
from __future__ import annotations

import signal


def pytest_configure(config: object) -> None:
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
