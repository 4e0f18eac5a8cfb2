"""``biplane-cosim sweep`` end to end on short in-process flights: the table, resuming, failed
runs, a changed scenario, Ctrl-C, the summary."""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestration.cli import main as cli_main
from orchestration.study.table import RunTable

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "orchestration" / "scenarios" / "default.toml"


def rows(out: Path) -> list[dict[str, str]]:
    with open(out / "runs.csv", newline="") as f:
        return list(csv.DictReader(f))


def sweep(*args: str) -> int:
    return cli_main(["sweep", *args, "--quiet"])


def test_sweep_table_resume_failures_and_retry(tmp_path, capsys):
    out = tmp_path / "s"
    base = [str(DEFAULT), "--vary", "wind.mean_speed=3,1e30", "--seeds", "1-2", "--stop", "0.3",
            "--backend", "inprocess", "--workers", "2", "--out", str(out)]
    # a wind of 1e30 m/s makes the wind force NaN: those runs fail, the others go on
    assert sweep(*base) == 1
    table = rows(out)
    assert len(table) == 4
    assert [(r["wind.mean_speed"], r["seed"], r["status"]) for r in table] == [
        ("3.0", "1", "ok"), ("3.0", "2", "ok"), ("1e+30", "1", "failed"), ("1e+30", "2", "failed")]
    ok, bad = table[0], table[2]
    assert float(ok["rmse.3d"]) > 0 and ok["message"] == "" and float(ok["wall_time_s"]) > 0
    assert "is NaN" in bad["message"] and "wind" in bad["message"] and bad["rmse.3d"] == ""
    assert table[0]["rmse.3d"] != table[1]["rmse.3d"]              # other seed, other wind
    assert (out / "runs.parquet").is_file() and (out / "summary.md").is_file()
    keys = [r["key"] for r in table]
    # the same command again runs nothing (the failed runs are kept)
    before = (out / "runs.jsonl").read_text()
    assert sweep(*base) == 1
    assert (out / "runs.jsonl").read_text() == before
    assert [r["key"] for r in rows(out)] == keys
    # a grid extended by a value runs only the new point
    assert sweep(*[a if a != "wind.mean_speed=3,1e30" else "wind.mean_speed=3,1e30,1"
                   for a in base]) == 1
    lines = (out / "runs.jsonl").read_text().splitlines()
    assert len(lines) == 6 and len(rows(out)) == 6
    # --retry-failed reruns the failed ones only (they fail again)
    assert sweep(*base, "--retry-failed") == 1
    recs = [json.loads(s) for s in (out / "runs.jsonl").read_text().splitlines()]
    assert len(recs) == 8 and {r["status"] for r in recs[6:]} == {"failed"}
    assert len(rows(out)) == 6                   # one row per run: the latest record counts
    summary = (out / "summary.md").read_text()
    assert "## Failed runs" in summary and "### `rmse.3d`" in summary
    assert (out / "figures" / "metrics-vs-wind.mean_speed.png").stat().st_size > 5000


def test_a_changed_scenario_never_mixes_into_the_table(tmp_path, capsys):
    scen = tmp_path / "scenario.toml"
    scen.write_text(DEFAULT.read_text())
    out = tmp_path / "s"
    args = [str(scen), "--vary", "estimator.L_position=5,10", "--stop", "0.2", "--backend",
            "inprocess", "--workers", "1", "--out", str(out)]
    assert sweep(*args) == 0
    before = (out / "runs.csv").read_text()
    scen.write_text(DEFAULT.read_text().replace("stop = 180.0", "stop = 170.0"))
    capsys.readouterr()
    assert sweep(*args) == 2
    err = capsys.readouterr().err
    assert "another version of the scenario" in err and "Use another --out" in err
    assert (out / "runs.csv").read_text() == before
    assert sweep(*args[:-1], str(tmp_path / "s2")) == 0


def test_values_out_of_range_run_nothing(tmp_path, capsys):
    out = tmp_path / "s"
    assert sweep(str(DEFAULT), "--vary", "controller.k1=8,-2", "--backend", "inprocess",
                 "--out", str(out)) == 2
    err = capsys.readouterr().err
    assert "'k1' = -2.0" in err and "out of range" in err
    assert not (out / "runs.csv").exists()
    assert sweep(str(DEFAULT), "--backend", "inprocess") == 2     # nothing to vary
    assert "give --vary" in capsys.readouterr().err


def test_ctrl_c_leaves_a_consistent_table_and_the_rest_runs_later(tmp_path):
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "orchestration", "sweep", str(DEFAULT), "--vary",
           "estimator.L_position=2,3,4,5,6,7,8,9", "--stop", "1.5", "--backend", "inprocess",
           "--workers", "2", "--out", str(out)]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         start_new_session=True)
    rec = out / "runs.jsonl"
    deadline = time.time() + 240
    while time.time() < deadline and p.poll() is None:
        if rec.is_file() and rec.read_text().count("\n") >= 2:
            break
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGINT)          # as Ctrl-C in a terminal: the whole group
    _, err = p.communicate(timeout=120)
    if p.returncode == 0:
        pytest.skip("the study finished before the signal (a very fast machine)")
    assert p.returncode == 130, err.decode()
    assert "study interrupted" in err.decode()
    done = RunTable(out).records
    table = rows(out)
    assert 2 <= len(table) < 8 and {r["key"] for r in table} == set(done)
    assert all(r["status"] == "ok" for r in table)
    # the same command does the rest
    r = subprocess.run(cmd + ["--quiet"], cwd=ROOT, capture_output=True, timeout=600)
    assert r.returncode == 0, r.stderr.decode()
    assert len(rows(out)) == 8 and len(RunTable(out).records) == 8


def test_study_file_with_claims_overrides_and_traces(tmp_path):
    paper = ROOT / "orchestration" / "scenarios" / "paper"
    study = tmp_path / "study.toml"
    study.write_text(f"""
title = "two controllers"
seeds = "1-3"
stop = 30.0
backend = "inprocess"
claims = true
metrics = ["rmse.3d", "leg_summary.x.overshoot_max_m", "attitude_rmse_deg.phi"]
[scenarios]
bsc_do = "{(paper / 'bsc_do.toml').as_posix()}"
hc_do = "{(paper / 'hc_do.toml').as_posix()}"
[[vary]]
"controller.k1" = [6.0, 8.0]
[[override]]
where = {{ scenario = "hc_do", "controller.k1" = 6.0 }}
set = ["controller.k2=7.0"]
""")
    out = tmp_path / "s"
    # the command line's --seeds and --stop replace the file's
    assert sweep(str(study), "--seeds", "1-2", "--stop", "0.5", "--workers", "2",
                 "--keep-traces", "--out", str(out)) == 0
    table = rows(out)
    assert len(table) == 8 and list(table[0])[:6] == ["key", "scenario", "controller.k1", "seed",
                                                    "status", "message"]
    assert list(table[0])[-3:] == ["rmse.3d", "leg_summary.x.overshoot_max_m",
                                   "attitude_rmse_deg.phi"]
    recs = RunTable(out).records.values()
    hc6 = [r for r in recs if r["scenario"] == "hc_do" and r["point"]["controller.k1"] == 6.0]
    assert all("controller.k2=7.0" in r["set"] for r in hc6) and len(hc6) == 2
    for r in recs:                              # --keep-traces: results.csv and metadata.json
        meta = json.loads((out / "runs" / r["scenario"] / r["key"] / "metadata.json").read_text())
        assert meta["stop"] == 0.5 and meta["instances"]["wind"]["parameters"]["seed"] == r["seed"]
        assert meta["instances"]["controller"]["parameters"]["k1"] == r["point"]["controller.k1"]
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["claims"]) == 2                     # one entry per grid point
    verdicts = summary["claims"][0]["verdicts"]
    assert verdicts["C13"] in ("holds", "partly", "does not hold") and verdicts["C1"] == "no data"
    text = (out / "summary.md").read_text()
    assert "## The paper's claims at every point" in text
    # C8 (z overshoot) has no data: at 0.5 s the climb (0-10 s) has not arrived, so its
    # overshoot is n/a (it compared two zeros before)
    assert "| controller.k1 | C10 | C13 | C20 |" in text
    assert "components (version, source digest)" in text


@pytest.mark.slow
def test_fmu_backend_on_local_workers_builds_once_and_matches_in_process(tmp_path):
    fmus = tmp_path / "fmus"
    common = [str(DEFAULT), "--vary", "estimator.L_position=4,6", "--stop", "0.3"]
    assert sweep(*common, "--workers", "2", "--fmu-dir", str(fmus), "--out",
                 str(tmp_path / "fmu")) == 0
    assert len(list(fmus.glob("*.fmu"))) == 5          # the default loop's models only
    assert sweep(*common, "--workers", "1", "--backend", "inprocess", "--out",
                 str(tmp_path / "inproc")) == 0
    a, b = rows(tmp_path / "fmu"), rows(tmp_path / "inproc")
    assert [r["key"] for r in a] == [r["key"] for r in b]      # the backend is not in the key
    assert [r["rmse.3d"] for r in a] == [r["rmse.3d"] for r in b]   # bit-identical results


def test_a_record_line_cut_short_is_dropped(tmp_path):
    out = tmp_path / "s"
    assert sweep(str(DEFAULT), "--vary", "estimator.L_position=4,6", "--stop", "0.2",
                 "--backend", "inprocess", "--workers", "1", "--out", str(out)) == 0
    rec = out / "runs.jsonl"
    lines = rec.read_text().splitlines()
    rec.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])     # a kill mid-write
    assert len(RunTable(out).records) == 1
    assert rec.read_text() == lines[0] + "\n"
    assert sweep(str(DEFAULT), "--vary", "estimator.L_position=4,6", "--stop", "0.2",
                 "--backend", "inprocess", "--workers", "1", "--out", str(out)) == 0
    assert len(rows(out)) == 2


def test_sigterm_stops_the_study_with_143_and_a_whole_table(tmp_path):
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "orchestration", "sweep", str(DEFAULT), "--vary",
           "estimator.L_position=2,3,4,5,6,7", "--stop", "4", "--backend", "inprocess",
           "--workers", "1", "--out", str(out), "--quiet"]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    rec = out / "runs.jsonl"
    deadline = time.time() + 240
    while time.time() < deadline and p.poll() is None:
        if rec.is_file() and rec.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    if p.returncode == 0:
        pytest.skip("the study finished before the signal (a very fast machine)")
    assert p.returncode == 143, err.decode()
    assert 1 <= len(rows(out)) < 6 and len(rows(out)) == len(RunTable(out).records)


def test_legs_a_short_run_stopped_in_are_n_a_in_the_summary(tmp_path):
    # stopped at 50 s: the first y leg (45-65 s) has not arrived, so the y overshoot and
    # settling time have no value (they read 0 and 0 s before); the x leg (15-35 s) has them
    out = tmp_path / "short"
    assert sweep(str(DEFAULT), "--stop", "50", "--seeds", "1", "--backend", "inprocess",
                 "--workers", "1", "--out", str(out)) == 0
    row = rows(out)[0]
    for key in ("leg_summary.y.overshoot_max_m", "leg_summary.y.settling_mean_s"):
        assert row[key] in ("nan", ""), row[key]           # no value, never 0
    assert float(row["leg_summary.x.overshoot_max_m"]) > 0
    summary = (out / "summary.md").read_text()
    for key in ("leg_summary.y.overshoot_max_m", "leg_summary.y.settling_mean_s"):
        section = summary.split(f"### `{key}`")[1].split("###")[0]
        assert "| default | 0 | n/a | n/a | n/a | n/a |" in section, section
    section = summary.split("### `leg_summary.x.overshoot_max_m`")[1].split("###")[0]
    assert "| default | 1 | " in section and "n/a" not in section.split("|---|")[-1]
