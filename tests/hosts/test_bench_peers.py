"""The peer benchmark (``benchmarks/bench_peers.py``) on a short flight: every peer runs.

Each peer (our master with Jacobi and Gauss-Seidel, in-process, libcosim, ecos, fmpy's container
FMU) flies the default loop for 0.2 s in its own subprocess, from the FMUs built once for the
host tests. A peer that is not installed here is skipped with the benchmark's reason; one that
fails (a crash of its process included) fails its test. Jacobi peers must match our Jacobi run,
Gauss-Seidel ones our Gauss-Seidel run, to 1e-9 m; the table must have a row per peer that ran
and a line per peer that was skipped. Speed is measured by the benchmark, never asserted here.
"""
from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

import pytest

import host_common as hc

STOP = 0.2       # s: 200 base steps, 20 readings
#: One worker runs the module's fixture (every peer once), not one per xdist worker.
pytestmark = pytest.mark.xdist_group("bench_peers")


def _bench() -> ModuleType:
    path = hc.REPO / "benchmarks" / "bench_peers.py"
    spec = importlib.util.spec_from_file_location("bench_peers", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module      # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


bench = _bench()


@pytest.fixture(scope="module")
def outcomes(host_fmu_dir, tmp_path_factory):
    """``peer -> Outcome`` of one short run of every peer."""
    return bench.run_all(bench.PEERS, STOP, host_fmu_dir, tmp_path_factory.mktemp("bench_peers"))


@pytest.mark.parametrize("peer", bench.PEERS)
def test_each_peer_flies_the_loop_like_our_master(peer, outcomes):
    o = outcomes[peer]
    assert o.failed is None, o.failed
    if o.skipped:
        pytest.skip(o.skipped)
    r = o.run
    assert r.steps == 200
    assert len(r.time) == len(r.positions) == 20
    assert r.time[-1] == pytest.approx(STOP, abs=1e-12)
    assert 0 < r.loop <= r.whole
    jacobi = outcomes[bench.REFERENCE].run
    same = jacobi if r.algorithm == "Jacobi" else outcomes[bench.RATIO_REFERENCE].run
    diff = bench.largest_difference(r, same)
    hc.report(f"bench_peers {peer}, {STOP} s, largest position difference vs our "
              f"{r.algorithm} run", diff)
    assert diff < 1e-9
    if r.algorithm != "Jacobi":      # the one-step delay of Jacobi shows, and is small
        assert 0 < bench.largest_difference(r, jacobi) < 1e-3


def test_the_table_has_a_row_per_peer_that_ran_and_the_reason_for_each_skip(outcomes):
    text = bench.table(outcomes, STOP)
    rows = [line for line in text.splitlines()
            if line.startswith("| ") and not line.startswith("| peer ")]
    ran = [p for p in bench.PEERS if outcomes[p].run is not None]
    assert len(rows) == len(ran)
    for peer, row in zip(ran, rows, strict=True):
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[0] == bench.LABEL[peer] and cells[2] == outcomes[peer].run.algorithm
        assert all(cells), row
    ratio = {p: float(r.split("|")[6]) for p, r in zip(ran, rows, strict=True)}
    assert ratio[bench.RATIO_REFERENCE] == 1.0
    for peer in bench.PEERS:
        if outcomes[peer].skipped:
            assert f"skipped {peer}: {outcomes[peer].skipped}" in text
