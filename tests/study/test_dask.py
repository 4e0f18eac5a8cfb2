"""Studies on a real Dask cluster on the loopback interface (scheduler and workers as
subprocesses): FMUs built on the workers, a worker killed mid-study, threads refused, the paper
study with ``--scheduler``."""
from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestration.cli import main as cli_main
from orchestration.study.table import RunTable

pytest.importorskip("distributed")
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("dask")]

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "orchestration" / "scenarios" / "default.toml"


def test_fmus_are_built_on_the_workers_and_the_study_runs_there(tmp_path, loopback_cluster):
    cluster = loopback_cluster(2)
    fmus = tmp_path / "fmus"              # empty: the workers build into it on first use
    out = tmp_path / "s"
    status = cli_main(["sweep", str(DEFAULT), "--vary", "estimator.L_position=4,6", "--seeds",
                       "1-2", "--stop", "0.3", "--scheduler", cluster.address, "--fmu-dir",
                       str(fmus), "--out", str(out), "--quiet"])
    assert status == 0
    recs = RunTable(out).records.values()
    assert len(recs) == 4 and {r["status"] for r in recs} == {"ok"}
    assert all(r["metrics"]["rmse.3d"] > 0 for r in recs)
    pids = {int(p.pid) for p in cluster.workers}
    assert {int(r["worker"].rsplit(":", 1)[1]) for r in recs} <= pids   # ran on the workers
    assert len(list(fmus.glob("*.fmu"))) >= 5
    # the same FMU results as a local run of the same study (same keys, same numbers)
    local = tmp_path / "local"
    assert cli_main(["sweep", str(DEFAULT), "--vary", "estimator.L_position=4,6", "--seeds",
                     "1-2", "--stop", "0.3", "--workers", "1", "--backend", "inprocess",
                     "--out", str(local), "--quiet"]) == 0
    mine = {r["key"]: r["metrics"]["rmse.3d"] for r in RunTable(local).records.values()}
    assert mine == {r["key"]: r["metrics"]["rmse.3d"] for r in recs}


def test_a_worker_killed_mid_study_loses_nothing(tmp_path, loopback_cluster):
    cluster = loopback_cluster(2)
    victim = cluster.workers[0]
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "orchestration", "sweep", str(DEFAULT), "--vary",
           "estimator.L_position=2,3,4,5,6,7", "--stop", "12", "--backend", "inprocess",
           "--scheduler", cluster.address, "--out", str(out), "--quiet"]
    study = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    started = re.compile(r"study: run (\w+) started on \S+:(\d+)")
    lost = None
    deadline = time.time() + 300
    while time.time() < deadline and study.poll() is None:
        done = set(RunTable(out).records) if (out / "runs.jsonl").is_file() else set()
        mine = [k for k, pid in started.findall(cluster.worker_log(victim))
                if int(pid) == victim.pid]
        # kill the worker while it runs a run that is not its first one
        if len(mine) >= 2 and mine[-1] not in done:
            time.sleep(0.5)
            victim.send_signal(signal.SIGKILL)
            victim.wait()
            lost = mine[-1]
            break
        time.sleep(0.05)
    assert lost is not None, "the worker never had a run in flight"
    _, err = study.communicate(timeout=600)
    assert study.returncode == 0, err.decode()
    recs = RunTable(out).records
    assert len(recs) == 6 and {r["status"] for r in recs.values()} == {"ok"}
    # the lost run was done again, by the other worker
    assert int(recs[lost]["worker"].rsplit(":", 1)[1]) == cluster.workers[1].pid
    assert lost in cluster.worker_log(cluster.workers[1])
    assert len((out / "runs.jsonl").read_text().splitlines()) == 6      # each run once


def test_workers_with_several_threads_are_refused(tmp_path, loopback_cluster, capsys):
    cluster = loopback_cluster(1, nthreads=2)
    out = tmp_path / "s"
    args = ["sweep", str(DEFAULT), "--vary", "estimator.L_position=4", "--stop", "0.2",
            "--backend", "inprocess", "--scheduler", cluster.address, "--out", str(out),
            "--quiet"]
    assert cli_main(args) == 2
    err = capsys.readouterr().err
    assert "more than one thread" in err and "(2 threads)" in err and "--nthreads 1" in err
    assert not (out / "runs.jsonl").exists()
    assert cli_main(args + ["--allow-threads"]) == 0               # warned, not refused


def test_the_paper_study_runs_on_the_cluster(tmp_path, loopback_cluster):
    from orchestration.paper import runner

    cluster = loopback_cluster(2)
    out = tmp_path / "paper"
    status = runner.main(["--out", str(out), "--seeds", "2", "--stop", "1", "--runs", "hc_do",
                          "bsc_do", "--backend", "inprocess", "--scheduler", cluster.address,
                          "--no-verify", "--quiet"])
    assert status == 0
    info = json.loads((out / "runs.json").read_text())
    assert info["workers"] == 2 and len(info["outcomes"]) == 4
    assert {o["status"] for o in info["outcomes"]} == {"ok"}
    assert (out / "runs" / "hc_do" / "seed2" / "traces.npz").is_file()
    assert (out / "paper-results.md").is_file()
