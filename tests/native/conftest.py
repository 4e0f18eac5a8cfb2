"""Fixtures of the host tests: the nine FMUs built once, the C host compiled with ``cc``, and an
environment as a non-Python host has it (no LD_PRELOAD)."""
from __future__ import annotations

import os
import shutil
import subprocess
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest
from fmpy import read_model_description

from components.catalog import MODELS
from orchestration.build import build_fmus

HERE = Path(__file__).resolve().parent
#: The five FMUs of the default scenario.
DEFAULT_LOOP = ("BiplanePlant", "BiplaneWind", "BiplaneTrajectory", "BiplaneEstimator",
                "BiplaneHC")


@dataclass(frozen=True)
class Unzipped:
    """An extracted FMU as the C host needs it."""

    model: str
    folder: Path
    guid: str
    n_signals: int      # inputs and outputs: value references 0 .. n_signals - 1

    def host_args(self) -> list[str]:
        return [str(self.folder), self.model, self.guid, str(self.n_signals)]


def unzip(fmu: Path, folder: Path) -> Unzipped:
    """Extract ``fmu`` into ``folder`` (overwriting what is there)."""
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    md = read_model_description(str(folder / "modelDescription.xml"))
    signals = [v.valueReference for v in md.modelVariables if v.causality in ("input", "output")]
    return Unzipped(md.coSimulation.modelIdentifier, folder, md.guid, max(signals) + 1)


@pytest.fixture(scope="session")
def host_fmus(tmp_path_factory) -> dict[str, Path]:
    """Model name -> FMU file of all nine models, built once."""
    out = tmp_path_factory.mktemp("host_fmus")
    return {p.stem: p for p in build_fmus(out, list(MODELS))}


@pytest.fixture(scope="session")
def unzipped(host_fmus, tmp_path_factory) -> dict[str, Unzipped]:
    root = tmp_path_factory.mktemp("unzipped")
    return {m: unzip(p, root / m) for m, p in host_fmus.items()}


@pytest.fixture(scope="session")
def c_host(tmp_path_factory) -> Path:
    """tests/native/fmi_host.c compiled (skips without a C compiler)."""
    cc = os.environ.get("CC") or "cc"
    if shutil.which(cc) is None:
        pytest.skip(f"no C compiler '{cc}'")
    exe = tmp_path_factory.mktemp("c_host") / "fmi_host"
    subprocess.run([cc, "-std=c11", "-O1", "-Wall", "-o", str(exe), str(HERE / "fmi_host.c"),
                    "-ldl"], check=True)
    return exe


@pytest.fixture
def host_env(tmp_path) -> dict[str, str]:
    """The environment of a host that has not preloaded libpython."""
    return {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}


def parse_host_output(text: str) -> dict[str, list[float]]:
    """``{model: values}`` of the C host's last run."""
    out = {}
    for line in text.splitlines():
        if line.startswith("t="):
            _, model, *values = line.split()
            out[model] = [float(v) for v in values]
    return out


@pytest.fixture(scope="session")
def teardown_host(tmp_path_factory) -> Path:
    """tests/native/teardown_host.c compiled (skips without a C compiler)."""
    cc = os.environ.get("CC") or "cc"
    if shutil.which(cc) is None:
        pytest.skip(f"no C compiler '{cc}'")
    exe = tmp_path_factory.mktemp("teardown_host") / "teardown_host"
    subprocess.run([cc, "-std=c11", "-O1", "-Wall", "-o", str(exe),
                    str(HERE / "teardown_host.c"), "-ldl"], check=True)
    return exe
