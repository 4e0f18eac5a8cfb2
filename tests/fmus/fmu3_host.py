"""A minimal fmpy FMI 3.0 host for the FMU tests: the FMI 2.0 host's runs, through FMU3Slave.

The logMessage callback records every message (status, category, text), as ``fmu_host.Logger``
does for FMI 2.0, so tests can assert what reached the host.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

from fmu_host import LogRecord
from orchestration.build import fmu_path


class Logger3:
    """FMI 3.0 logMessage callback collecting the messages (kept alive with this object)."""

    def __init__(self) -> None:
        self.records: list[LogRecord] = []

        def log(env, status, category, message):  # noqa: ANN001 (ctypes callback)
            self.records.append(LogRecord("", status, (category or b"").decode(errors="replace"),
                                          (message or b"").decode(errors="replace")))

        self.callback = log
        self.c_callback = fmi3LogMessageCallback(log)

    def errors(self) -> list[str]:
        """Messages with status error or worse."""
        return [r.message for r in self.records if r.status >= 3]


@dataclass
class Extracted3:
    """One FMI 3.0 FMU extracted once; instances are created from it."""

    path: Path
    directory: str
    md: Any
    vr: dict[str, int] = field(default_factory=dict)

    @classmethod
    def of(cls, fmu_dir: Path, model: str) -> Extracted3:
        path = fmu_path(model, fmu_dir, fmi=3)
        md = read_model_description(str(path))
        return cls(path, extract(str(path)), md,
                   {v.name: v.valueReference for v in md.modelVariables})

    def names(self, causality: str) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == causality]

    def instantiate(self, name: str, logger: Logger3) -> FMU3Slave:
        fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.directory,
                        modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate(loggingOn=True, logMessage=logger.callback)
        return fmu


def set_parameters3(fmu: FMU3Slave, ex: Extracted3, params: dict[str, Any]) -> None:
    """Set FMI 3.0 parameters by name, each with its own type."""
    by_name = {v.name: v for v in ex.md.modelVariables}
    for name, value in params.items():
        v = by_name[name]
        if v.type == "Float64":
            fmu.setFloat64([v.valueReference], [float(value)])
        elif v.type == "Int32":
            fmu.setInt32([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            fmu.setBoolean([v.valueReference], [bool(value)])
        else:
            fmu.setString([v.valueReference], [str(value)])


def run_fmu3(ex: Extracted3, logger: Logger3, u: np.ndarray, h: float,
             params: dict | None = None, name: str = "run3", t0: float = 0.0) -> np.ndarray:
    """``fmu_host.run_fmu`` through FMI 3.0: the outputs before each step and after the last."""
    fmu = ex.instantiate(name, logger)
    try:
        ins = [ex.vr[n] for n in ex.names("input")]
        outs = [ex.vr[n] for n in ex.names("output")]
        set_parameters3(fmu, ex, params or {})
        if ins:
            fmu.setFloat64(ins, list(u[0]))
        fmu.enterInitializationMode(startTime=t0)
        fmu.exitInitializationMode()
        ys = []
        for k in range(len(u) - 1):
            if ins:
                fmu.setFloat64(ins, list(u[k]))
            ys.append(fmu.getFloat64(outs))
            fmu.doStep(t0 + k * h, h)
        if ins:
            fmu.setFloat64(ins, list(u[-1]))
        ys.append(fmu.getFloat64(outs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return np.array(ys, dtype=float)
