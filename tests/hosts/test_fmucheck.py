"""THE FMUs IN THE FMU COMPLIANCE CHECKER (modelica-tools/FMUComplianceChecker, FMI Library 2.0.3).

``../shared/tools/fmucheck/fmuCheck.linux64 -k cs -s 1 -h 0.001 -l 5 X.fmu`` checks the model
description against the standard (with FMI Library's parser), loads the binary, simulates 1 s of
co-simulation at 1 ms with the inputs at their start values and logs every call (log level 5,
verbose). It ends with a summary on its standard error::

    FMU check summary:
    FMU reported:
        0 warning(s) and error(s)
    Checker reported:
        0 Warning(s)
        0 Error(s)

Every one of our FMUs must get zeros in both parts, the simulation must reach 1 s and the checker
must exit 0. The Reference FMU BouncingBall runs through the same test as a control.
"""
from __future__ import annotations

import re
import subprocess

import pytest

import shared_tools
from components.catalog import MODELS

REFERENCE = "BouncingBall"
#: The checker's own counts, and the FMU's (the checker leaves that line empty when it stopped
#: before running the FMU, e.g. on a model description it cannot parse).
CHECKER = re.compile(r"Checker reported:\s*(\d+) Warning\(s\)\s*(\d+) Error\(s\)")
FMU_REPORTED = re.compile(r"FMU reported:\s*(\d+) warning\(s\) and error\(s\)")


@pytest.fixture(scope="module")
def fmucheck():
    return shared_tools.tool("fmucheck/fmuCheck.linux64")


def _log_excerpt(text: str) -> str:
    """The checker's output without its [VERBOSE] lines (one per FMI call at -l 5)."""
    return "\n".join(line for line in text.splitlines() if not line.startswith("[VERBOSE]"))


@pytest.mark.parametrize("model", [*MODELS, REFERENCE])
def test_fmucheck_reports_no_warning_and_no_error(model, fmucheck, host_fmu_dir, tmp_path):
    fmu = (shared_tools.reference_fmu(model) if model == REFERENCE
           else host_fmu_dir / f"{model}.fmu")
    args = [str(fmucheck), "-k", "cs", "-s", "1", "-h", "0.001", "-l", "5",
            "-o", str(tmp_path / "results.csv"), str(fmu)]    # -o: the results out of the log
    p = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=tmp_path,
                       env=shared_tools.tool_env(tmp_path))
    text = p.stdout + p.stderr
    context = f"{' '.join(args)}\nexit {p.returncode}\n{_log_excerpt(text)}"
    checker = CHECKER.search(text)
    assert checker, f"no summary from fmuCheck on {fmu.name}:\n{context}"
    warnings, errors = (int(n) for n in checker.groups())
    by_fmu = FMU_REPORTED.search(text)
    fmu_reported = int(by_fmu.group(1)) if by_fmu else None
    print(f"\n[hosts] fmuCheck {model}: FMU reported {fmu_reported} warning(s) and error(s); "
          f"checker {warnings} Warning(s) {errors} Error(s); exit {p.returncode}")
    assert (fmu_reported, warnings, errors) == (0, 0, 0), context
    assert "Simulation finished successfully at time 1" in text, context
    assert p.returncode == 0, context
