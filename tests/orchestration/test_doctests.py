"""The Examples of the Python API's docstrings run (numpydoc, as python-control checks its own)."""
from __future__ import annotations

import doctest

import orchestration.api
import orchestration.cosim.master
import orchestration.cosim.messages
import orchestration.cosim.names
import orchestration.cosim.results


def test_api_docstring_examples_run():
    for module in (orchestration.api, orchestration.cosim.results, orchestration.cosim.names,
                   orchestration.cosim.master, orchestration.cosim.messages):
        flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
        failed, attempted = doctest.testmod(module, optionflags=flags)
        assert failed == 0, f"{module.__name__}: {failed} of {attempted} examples failed"
