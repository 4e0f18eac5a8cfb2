"""A bare FMI 2.0 co-simulation host in the standard library only, with numpy made unimportable.

    python -I -S raw_fmi2_host.py WORK_DIR FMU [FMU ...]

Blocks ``import numpy`` first (``sys.modules["numpy"] = None`` makes it raise ImportError), then
for each FMU: extract it with zipfile into ``WORK_DIR/<model>``, read the GUID, the model
identifier and the Real variables from modelDescription.xml, dlopen
``binaries/linux64/<id>.so`` with ctypes and call the FMI 2.0 C API directly: instantiate
(with a logger), setup, enter/exit initialisation, set the Real inputs to their start values,
``STEPS`` doSteps, getReal of the outputs after each (all finite), terminate, free.
Prints ``ok <model> <number of outputs>`` per FMU; on a failure the FMU's log and exit status 1.
(Run it with ``-S``: no site-packages, so only the standard library and what the FMU bundles.)
"""
import sys

sys.modules["numpy"] = None          # before anything else: no code below may import numpy

import ctypes  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import xml.etree.ElementTree as ET  # noqa: E402
import zipfile  # noqa: E402
from pathlib import Path  # noqa: E402

STEPS, H = 20, 1e-3                   # 20 ms: the wind's noise is sampled at 0 and 10 ms
OK, CO_SIMULATION = 0, 1

LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                          ctypes.c_char_p, ctypes.c_char_p)   # variadic in C; no format args


class CallbackFunctions(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", ctypes.c_void_p),
                ("freeMemory", ctypes.c_void_p), ("stepFinished", ctypes.c_void_p),
                ("componentEnvironment", ctypes.c_void_p)]


LOG: list[str] = []


@LOGGER
def log(env, instance, status, category, message):  # noqa: ANN001 (ctypes callback)
    LOG.append(f"[{status}] {(message or b'').decode(errors='replace')}")


LIBC = ctypes.CDLL(None)
CALLBACKS = CallbackFunctions(log, ctypes.cast(LIBC.calloc, ctypes.c_void_p).value,
                              ctypes.cast(LIBC.free, ctypes.c_void_p).value, None, None)


def bind(lib, name, restype, *argtypes):
    f = getattr(lib, name)
    f.restype, f.argtypes = restype, list(argtypes)
    return f


def run(fmu: Path, work: Path) -> int:
    folder = work / fmu.stem
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    md = ET.parse(folder / "modelDescription.xml").getroot()
    model_id = md.find("CoSimulation").get("modelIdentifier")
    reals = [(v.get("causality"), int(v.get("valueReference")), v.find("Real"))
             for v in md.iter("ScalarVariable") if v.find("Real") is not None]
    inputs = [(vr, float(r.get("start", "0"))) for c, vr, r in reals if c == "input"]
    outputs = [vr for c, vr, _ in reals if c == "output"]

    lib = ctypes.CDLL(str(folder / "binaries" / "linux64" / f"{model_id}.so"))
    c_void, c_int, c_dbl, c_str = ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_char_p
    c_vrs = ctypes.POINTER(ctypes.c_uint)
    instantiate = bind(lib, "fmi2Instantiate", c_void, c_str, c_int, c_str, c_str,
                       ctypes.POINTER(CallbackFunctions), c_int, c_int)
    setup = bind(lib, "fmi2SetupExperiment", c_int, c_void, c_int, c_dbl, c_dbl, c_int, c_dbl)
    enter = bind(lib, "fmi2EnterInitializationMode", c_int, c_void)
    exit_ = bind(lib, "fmi2ExitInitializationMode", c_int, c_void)
    set_real = bind(lib, "fmi2SetReal", c_int, c_void, c_vrs, ctypes.c_size_t,
                    ctypes.POINTER(c_dbl))
    get_real = bind(lib, "fmi2GetReal", c_int, c_void, c_vrs, ctypes.c_size_t,
                    ctypes.POINTER(c_dbl))
    do_step = bind(lib, "fmi2DoStep", c_int, c_void, c_dbl, c_dbl, c_int)
    terminate = bind(lib, "fmi2Terminate", c_int, c_void)
    free = bind(lib, "fmi2FreeInstance", None, c_void)

    resources = (folder / "resources").as_uri().encode()
    c = instantiate(model_id.encode(), CO_SIMULATION, md.get("guid").encode(), resources,
                    ctypes.byref(CALLBACKS), 0, 1)
    if not c:
        raise RuntimeError("fmi2Instantiate returned NULL")

    def check(status: int, what: str) -> None:
        if status != OK:
            raise RuntimeError(f"{what} returned status {status}")

    in_vr = (ctypes.c_uint * len(inputs))(*[vr for vr, _ in inputs])
    in_val = (c_dbl * len(inputs))(*[v for _, v in inputs])
    out_vr = (ctypes.c_uint * len(outputs))(*outputs)
    out_val = (c_dbl * len(outputs))()
    check(setup(c, 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment")
    check(enter(c), "fmi2EnterInitializationMode")
    check(set_real(c, in_vr, len(inputs), in_val), "fmi2SetReal")
    check(exit_(c), "fmi2ExitInitializationMode")
    for k in range(STEPS):
        check(do_step(c, k * H, H, 1), f"fmi2DoStep at t = {k * H:g}")
        check(get_real(c, out_vr, len(outputs), out_val), "fmi2GetReal")
        if not all(math.isfinite(v) for v in out_val):
            raise RuntimeError(f"non-finite output after step {k}: {list(out_val)}")
    check(terminate(c), "fmi2Terminate")
    free(c)
    return len(outputs)


def main() -> int:
    work = Path(sys.argv[1])
    for fmu in map(Path, sys.argv[2:]):
        LOG.clear()
        try:
            n = run(fmu, work)
        except Exception as e:
            print(f"FAILED {fmu.stem}: {e}", *LOG, sep="\n", flush=True)
            return 1
        print(f"ok {fmu.stem} {n}", flush=True)
    print(f"numpy importable: {sys.modules.get('numpy') is not None}", flush=True)
    return 0


if __name__ == "__main__":
    # No interpreter teardown: pythonfmu 0.7's library can abort in its exit-time destructors
    # (docs: toolchain.md, 'Other hosts'); that is tested elsewhere, not the point here.
    os._exit(main())
