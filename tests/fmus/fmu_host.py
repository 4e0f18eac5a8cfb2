"""A minimal fmpy host for the FMU tests: load, run, and the same run on the bare component.

The logger callback is our own (fmpy's default treats messages as printf formats) and records
every message per instance, so tests can assert what reached the host.
"""
from __future__ import annotations

import math
import sys
import types
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)

from components.parameters import with_overrides
from components.stepping import BlockStepper

#: FMI 2.0 status codes.
OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4


@dataclass
class LogRecord:
    instance: str
    status: int
    category: str
    message: str


class Logger:
    """FMI logger callback collecting the messages (kept alive as long as this object)."""

    def __init__(self) -> None:
        self.records: list[LogRecord] = []

        def log(env, instance, status, category, message):  # noqa: ANN001 (ctypes callback)
            self.records.append(LogRecord((instance or b"").decode(errors="replace"), status,
                                          (category or b"").decode(errors="replace"),
                                          (message or b"").decode(errors="replace")))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

    def errors(self, instance: str | None = None) -> list[str]:
        """Messages with status error or worse (of ``instance`` if given)."""
        return [r.message for r in self.records
                if r.status >= 3 and (instance is None or r.instance == instance)]


def fmu_file(fmu_dir: Path, model: str) -> Path:
    """The built FMU of ``model`` in ``fmu_dir``; skips the test when it was not built."""
    path = Path(fmu_dir) / f"{model}.fmu"
    if not path.is_file():
        pytest.skip(f"{model}: component not available yet")
    return path


@dataclass
class Extracted:
    """One FMU extracted once; instances are created from it."""

    path: Path
    directory: str
    md: Any
    vr: dict[str, int] = field(default_factory=dict)

    @classmethod
    def of(cls, path: Path) -> Extracted:
        md = read_model_description(str(path))
        return cls(Path(path), extract(str(path)), md,
                   {v.name: v.valueReference for v in md.modelVariables})

    def names(self, causality: str) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == causality]


    def instantiate(self, name: str, logger: Logger) -> FMU2Slave:
        fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.directory,
                        modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate(callbacks=logger.callbacks, loggingOn=True)
        return fmu


def set_parameters(fmu: FMU2Slave, ex: Extracted, params: dict[str, Any]) -> None:
    """Set FMI parameters by name (vector ones as ``name[i]``), each with its own type."""
    by_name = {v.name: v for v in ex.md.modelVariables}
    for name, value in params.items():
        v = by_name[name]
        if v.type == "Real":
            fmu.setReal([v.valueReference], [float(value)])
        elif v.type == "Integer":
            fmu.setInteger([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            fmu.setBoolean([v.valueReference], [bool(value)])
        else:
            fmu.setString([v.valueReference], [str(value)])


def script_module(model: str) -> types.ModuleType:
    """The model's generated FMU script as the module an FMU imports (``biplane_plant``),
    registered in ``sys.modules``: its slave class for in-process tests."""
    from orchestration import build

    file_name, source = build.script(model)
    name = file_name.removesuffix(".py")
    if name not in sys.modules:
        module = types.ModuleType(name)
        module.__file__ = f"<generated {file_name}>"
        with build._project_on_path():
            exec(compile(source, module.__file__, "exec"), module.__dict__)
        sys.modules[name] = module
    return sys.modules[name]


def status_of(call: Any, *args: Any) -> int:
    """Make an fmpy call and return its FMI status (fmpy raises for Discard and worse)."""
    try:
        call(*args)
    except FMICallException as e:
        return e.status
    return OK


def slave_status(fmu: FMU2Slave) -> int:
    """The slave's error state (0 OK, 3 Error), asked from the slave of the fmpy instance
    ``fmu`` itself (the FMU's ``biplane_fmu_support.binding.LIVE``, in this process)."""
    binding = sys.modules["biplane_fmu_support.binding"]
    status = sys.modules["biplane_fmu_support.status"]
    return int(status.answer(binding.LIVE[fmu.component]))


# -- input sequences -------------------------------------------------------------------------------
#: Amplitude of the input excitation by unit (about the inputs' start values).
_SCALE = {"rad": 0.05, "rad/s": 0.2, "rad/s2": 0.3, "m": 0.5, "m/s": 0.5, "m/s2": 0.3,
          "N": 6.0, "N.m": 0.4, "kg": 1.0, "1/kg": 0.004}
#: Offsets that put an input where the block is meant to work (the wind at 10 m altitude).
_OFFSET = {("BiplaneWind", "position[3]"): -10.0, ("BiplaneWind", "velocity[1]"): 3.0}


def input_sequence(block_class: type, n_steps: int, seed: int = 7) -> np.ndarray:
    """``(n_steps + 1, n_u)`` inputs: starts + offsets + smooth sines + white noise."""
    rng = np.random.default_rng(seed)
    starts, scales, offsets = [], [], []
    for sig in block_class.inputs:
        for i, name in enumerate(sig.element_names()):
            starts.append(sig.starts()[i])
            scales.append(_SCALE.get(sig.element_unit(i), 0.1))
            offsets.append(_OFFSET.get((block_class.model_name, name), 0.0))
    n_u = len(starts)
    k = np.arange(n_steps + 1)[:, None]
    phase = rng.uniform(0.0, 2 * math.pi, n_u)
    freq = rng.uniform(0.05, 0.3, n_u)
    noise = rng.standard_normal((n_steps + 1, n_u))
    return (np.array(starts) + np.array(offsets)
            + np.array(scales) * (np.sin(freq * k + phase) + 0.3 * noise))


# -- the two ways of running ---------------------------------------------------------------------
def run_fmu(ex: Extracted, logger: Logger, u: np.ndarray, h: float,
            params: dict | None = None, name: str = "run", t0: float = 0.0) -> np.ndarray:
    """Run one instance: initial inputs ``u[0]``, then per step set ``u[k]``, read, step.

    Returns the outputs read before each step and after the last, ``(len(u), n_y)``.
    """
    fmu = ex.instantiate(name, logger)
    try:
        ins = [ex.vr[n] for n in ex.names("input")]
        outs = [ex.vr[n] for n in ex.names("output")]
        fmu.setupExperiment(startTime=t0)
        set_parameters(fmu, ex, params or {})
        fmu.enterInitializationMode()
        if ins:
            fmu.setReal(ins, list(u[0]))
        fmu.exitInitializationMode()
        ys = []
        for k in range(len(u) - 1):
            if ins:
                fmu.setReal(ins, list(u[k]))
            ys.append(fmu.getReal(outs))
            fmu.doStep(t0 + k * h, h)
        if ins:
            fmu.setReal(ins, list(u[-1]))
        ys.append(fmu.getReal(outs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return np.array(ys)


def make_block(block_class: type, params: dict | None = None) -> Any:
    p = with_overrides(block_class.Params, params or {}, block_class.model_name)
    return block_class(p)


def run_reference(block_class: type, u: np.ndarray, h: float, params: dict | None = None,
                  t0: float = 0.0) -> np.ndarray:
    """The same run on the bare component with :class:`BlockStepper`."""
    st = BlockStepper(make_block(block_class, params), t0)
    st.set_inputs(list(u[0]))
    st.initialize()
    ys = []
    for k in range(len(u) - 1):
        st.set_inputs(list(u[k]))
        ys.append(st.outputs())
        st.step(t0 + k * h, h)
    st.set_inputs(list(u[-1]))
    ys.append(st.outputs())
    return np.array(ys)


def steps(fmu: FMU2Slave, ins: Sequence[int], outs: Sequence[int], u: np.ndarray, k0: int,
          n: int, h: float) -> np.ndarray:
    """``n`` steps from step index ``k0`` (inputs ``u[k]``); outputs after each step."""
    ys = []
    for k in range(k0, k0 + n):
        if len(ins):
            fmu.setReal(list(ins), list(u[k]))
        fmu.doStep(k * h, h)
        ys.append(fmu.getReal(list(outs)))
    return np.array(ys)
