"""End to end: a shortened paper study through the real FMUs in worker processes."""
from __future__ import annotations

import json

import numpy as np
import pytest

from orchestration.cosim.results import read_results
from orchestration.paper import runner

pytestmark = pytest.mark.slow


def test_short_study_writes_figures_tables_claims_and_report(tmp_path):
    out = tmp_path / "paper"
    docs = tmp_path / "docs"
    status = runner.main(["--out", str(out), "--seeds", "2", "--workers", "2", "--stop", "4",
                          "--runs", "bsc_do", "bsc", "hc_do", "--publish", str(docs)])
    assert status == 0
    # one folder per run and seed, the seed set through the scenario override
    for run in ("bsc_do", "bsc"):
        for k in (1, 2):
            folder = out / "runs" / run / f"seed{k}"
            meta = json.loads((folder / "metadata.json").read_text())
            assert meta["status"] == "ok" and meta["backend"] == "fmu" and meta["stop"] == 4.0
            assert meta["instances"]["wind"]["parameters"]["seed"] == k
            assert (folder / "metrics.json").is_file() and (folder / "traces.npz").is_file()
    a = read_results(out / "runs" / "bsc" / "seed1")
    b = read_results(out / "runs" / "bsc" / "seed2")
    assert not np.array_equal(a["plant.state[12]"], b["plant.state[12]"])   # other wind
    # figures of every manifest figure that shows one of these runs
    for fig in ("fig4", "fig6", "fig7"):
        assert (out / "figures" / f"paper-{fig}.png").stat().st_size > 10_000, fig
    assert not (out / "figures" / "paper-fig8.png").exists()       # ABSC/AHC were not run
    # seed 1 of HC+ESO+DO (through the FMUs) against the monolithic reference
    info = json.loads((out / "runs.json").read_text())
    (check,) = info["verification"]
    assert check["run"] == "hc_do" and check["backend"] == "fmu" and check["error"] is None
    assert 0.0 < check["max_m"] < check["bound_m"] and check["holds"]
    assert check["bound_m"] == pytest.approx(0.001 * 1.875)
    # metrics: mean over the two seeds, with the labels of the manifest
    metrics = json.loads((out / "metrics.json").read_text())
    st = metrics["runs"]["bsc"]["rmse.3d"]
    assert st["n"] == 2 and st["mean"] == pytest.approx(np.mean(st["values"]))
    assert "| ESO+BSC+DO |" in (out / "metrics.md").read_text()
    # claims: altitude RMSE with and without DO is evaluated; the x legs (from 15 s) and the
    # runs not made have no data
    claims = {c["id"]: c for c in json.loads((out / "claims.json").read_text())["claims"]}
    assert claims["C3"]["verdict"] in ("holds", "partly", "does not hold")
    assert len(claims["C3"]["checks"][0]["per_seed"]) == 2
    assert claims["C1"]["verdict"] == "no data" and claims["C14"]["verdict"] == "no data"
    report = (out / "paper-results.md").read_text()
    assert "![fig4](figures/paper-fig4.png)" in report and "@@" not in report
    assert "wall time of the whole command" in report
    assert "## Verification against the monolithic reference" in report
    assert (docs / "paper-results.md").read_text() == report
    assert (docs / "figures" / "paper-fig4.png").is_file()
    # the report can be regenerated from the recorded runs alone
    (out / "claims.json").unlink()
    assert runner.main(["--out", str(out), "--report-only", "--quiet"]) == 0
    again = {c["id"]: c for c in json.loads((out / "claims.json").read_text())["claims"]}
    assert again["C3"]["checks"] == claims["C3"]["checks"]


def test_bad_arguments_are_reported(tmp_path, capsys):
    with pytest.raises(runner.PaperError, match="unknown run"):
        runner.run_paper(tmp_path, seeds=1, runs=["nope"], log=None)
    assert runner.main(["--out", str(tmp_path), "--seeds", "0", "--quiet"]) == 2
    assert "--seeds must be >= 1" in capsys.readouterr().err
    assert runner.main(["--out", str(tmp_path / "none"), "--report-only", "--quiet"]) == 2
    assert "no recorded runs" in capsys.readouterr().err


def test_a_failing_run_is_reported_not_raised(tmp_path):
    task = runner.Task("bsc", 1, str(tmp_path / "missing.toml"), str(tmp_path / "o"), 1.0,
                       "inprocess", None)
    o = runner.run_task(task)
    assert o.status == "failed" and "missing.toml" in o.error and o.metrics is None
