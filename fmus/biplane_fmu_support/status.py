"""The instance's status for the FMU's binary, and the checks at instantiation (the GUID).

The binary (``fmus/native/biplane_fmu.c``) asks :func:`answer` after the calls that can leave
the instance in error without logging (entering and exiting initialisation, a failed step,
reading a state's bytes), and calls :func:`announce` right after making the slave
(:mod:`.binding`): the host's GUID is checked against the FMU's own there.
"""
from __future__ import annotations

import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree

from pythonfmu.enums import Fmi2Status

from . import errors, interrupts, lifecycle
from .states import ERROR

if TYPE_CHECKING:
    from .slave import BlockSlave

STATUS_OK = 0
STATUS_ERROR = 3

#: Rejections by ``fmi2DeSerializeFMUstate`` (a class method: no instance to report through)
#: not yet reported, by thread; the next status query of the thread reports it.
PENDING_REJECTIONS: dict[int, str] = {}

#: The FMU's GUID, written into its ``resources/`` when the build writes the model description
#: (hosts such as fmpy's ``simulate_fmu`` extract only ``resources/`` and ``binaries/``).
GUID_NAME = "fmu_guid.txt"


def answer(slave: BlockSlave) -> int:
    """The instance's status as an ``fmi2Status`` number; never raises.

    0 (OK) while it is fine, 3 (Error) once it is in error or while a parameter is invalid.
    """
    try:
        rejected = PENDING_REJECTIONS.pop(threading.get_ident(), None)
        if rejected is not None:
            errors.refuse(slave, "fmi2DeSerializeFMUstate", rejected)
        lifecycle.ensure_block(slave)        # a parameter set since: its error counts now
        failed = slave._error is not None or slave._mode == ERROR
    except Exception:
        failed = True
    return STATUS_ERROR if failed else STATUS_OK


def resources_dir(resources: str | None) -> Path | None:
    """The resources folder from what pythonfmu passes (a path or a ``file:`` URI)."""
    if not resources:
        return None
    if resources.startswith("file:"):
        return Path(unquote(urlparse(resources).path))
    return Path(resources)


def fmu_guid(resources: Path) -> tuple[str, Path]:
    """The FMU's own GUID and where it was read; raises OSError or ValueError.

    From ``resources/fmu_guid.txt``, else the ``modelDescription.xml`` beside ``resources`` (read at
    every instantiation: no cache that grows with the folders FMUs are extracted to).
    """
    path = resources / GUID_NAME
    guid: str | None
    if path.is_file():
        guid = path.read_text(encoding="utf-8").strip()
    else:
        path = resources.parent / "modelDescription.xml"
        with open(path, "rb") as f:
            _event, element = next(iter(ElementTree.iterparse(f, events=("start",))))
        guid = element.get("guid") if element.tag == "fmiModelDescription" else None
    if not guid:
        raise ValueError(f"{path} holds no GUID")
    return guid, path


def announce(slave: BlockSlave, guid: str) -> None:
    """Check the host's GUID against the FMU's own, right after instantiation by the binary.

    A mismatch is logged with status Error, and ``fmi2Instantiate`` returns NULL.
    """
    try:
        slave._loader = True
        interrupts.loader_seen()
        interrupts.install_sigint_handler()
        res = resources_dir(slave.resources)
        own: str | None = None
        source: Path | None = None
        try:
            if res is not None:
                own, source = fmu_guid(res)
        except (OSError, ValueError) as e:
            slave.log(f"{slave._owner}: cannot read the FMU's own GUID to check the host's "
                      f"({e})", Fmi2Status.warning)
        if own is not None and guid != own:
            message = (f"{slave._owner}: fmi2Instantiate refused: the GUID {guid!r} given by "
                       f"the host is not this FMU's GUID {own!r} ({source}); the host read "
                       f"the model description of another FMU or of another build of this "
                       f"one")
            print(f"[{slave.modelName} '{slave.instance_name}'] ERROR: {message}",
                  file=sys.stderr, flush=True)
            errors.fail(slave, message)
    except KeyboardInterrupt:
        interrupts.note()
    except Exception:
        errors.failed(slave, "fmi2Instantiate")
    if interrupts.PENDING:
        interrupts.pass_on(slave, "fmi2Instantiate")
