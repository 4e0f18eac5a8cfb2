"""Whether an FMU build is running: :func:`building`.

The builder instantiates the slave to write the model description, from a staging folder whose
stamp may name other code than the one loaded; inside :func:`building` the stamp is not checked,
the life-cycle rules are off and errors raise (so a broken FMU is never written). Read the flag
as ``build_mode.ACTIVE`` (it changes; a name imported from here would not).
"""
from __future__ import annotations

import contextlib
from collections.abc import Iterator

#: Inside :func:`building`.
ACTIVE = False


@contextlib.contextmanager
def building() -> Iterator[None]:
    """Context of an FMU build (see the module documentation)."""
    global ACTIVE
    previous, ACTIVE = ACTIVE, True
    try:
        yield
    finally:
        ACTIVE = previous
