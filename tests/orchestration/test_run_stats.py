"""Run statistics: per instance its steps, calls and (timed) the time in its set, doStep and get
calls and their share of the stepping loop, and the master's own share; in ``metadata.json``,
printed by ``run --stats`` and ``inspect RESULTS_DIR``. Real FMUs, really stepped."""
from __future__ import annotations

import json

import numpy as np
import pytest

from orchestration import load_scenario, read_results, simulate
from orchestration.cli import main
from orchestration.cosim import plan
from orchestration.cosim.master import Master
from orchestration.cosim.observers import CsvRecorder

# a <-> b coupled (b every 2 base steps); c free-running (no inputs set); g reads a.x and no
# output of g is read (no get)
SCENARIO = """
connections = ["a.x -> b.u", "b.x -> a.u", "a.x -> g.u"]
[simulation]
stop = 1.0
base_step = 0.01
algorithm = "{algorithm}"
order = ["a", "b", "c", "g"]
[instances.a]
fmu = "{{CosimFirstOrder}}"
parameters = {{ a = 1.0, k = 0.5, x0 = 1.0 }}
[instances.b]
fmu = "{{CosimFirstOrder}}"
step = 0.02
parameters = {{ a = 2.0, k = 1.0 }}
[instances.c]
fmu = "{{CosimFirstOrder}}"
parameters = {{ x0 = 1.0 }}
[instances.g]
fmu = "{{CosimGain}}"
parameters = {{ select = 0 }}
[recording]
signals = ["a.x", "b.x", "c.x", "b.steps"]
interval = 0.05
"""

STEPS = {"a": 100, "b": 50, "c": 100, "g": 100}
CALLS = {"a": (100, 100, 100), "b": (50, 50, 50), "c": (0, 100, 100), "g": (100, 100, 0)}


def strict(text):
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON: {c}"))


def check_counts(stats):
    assert list(stats["instances"]) == ["a", "b", "c", "g"]        # the stepping order
    assert stats["steps"] == 100
    for name, row in stats["instances"].items():
        assert row["steps"] == STEPS[name], name
        calls = row["calls"]
        assert (calls["set_inputs"], calls["do_step"], calls["get_outputs"]) == CALLS[name], name


@pytest.mark.parametrize("algo", ["gauss-seidel", "jacobi"])
def test_timed_statistics_count_every_call_and_sum_to_at_most_the_loop(write_scenario, tmp_path,
                                                                       algo):
    sc = load_scenario(write_scenario(SCENARIO.format(algorithm=algo)))
    summary = Master(sc, [CsvRecorder(tmp_path / "out")], time_calls=True).run()
    stats = summary.statistics
    assert stats["timed_calls"] is True
    check_counts(stats)
    loop = stats["loop_time_s"]
    assert loop == summary.loop_time > 0 and stats["loop_cpu_s"] > 0
    spent = 0.0
    for name, row in stats["instances"].items():
        t = row["time_s"]
        assert t["total"] == pytest.approx(t["set_inputs"] + t["do_step"] + t["get_outputs"])
        assert t["do_step"] > 0 and all(v >= 0 for v in t.values()), name
        assert (t["set_inputs"] > 0) == (name != "c") and (t["get_outputs"] > 0) == (name != "g")
        assert row["share"] == pytest.approx(t["total"] / loop)
        spent += t["total"]
    assert spent <= loop
    master = stats["master"]
    assert master["time_s"] == pytest.approx(loop - spent) and master["time_s"] >= 0
    assert 0 < master["recording_time_s"] <= master["time_s"]
    assert sum(r["share"] for r in stats["instances"].values()) + master["share"] == \
        pytest.approx(1.0)
    # the same statistics in metadata.json (strict JSON)
    meta = strict((tmp_path / "out" / "metadata.json").read_text())
    assert meta["statistics"] == stats


def test_without_timing_the_statistics_keep_the_counts_and_the_loop_time(write_scenario,
                                                                        tmp_path):
    sc = load_scenario(write_scenario(SCENARIO.format(algorithm="gauss-seidel")))
    r = simulate(sc, out_dir=tmp_path / "out")
    stats = r.metadata["statistics"]
    assert stats["timed_calls"] is False and stats["loop_time_s"] == r.summary.loop_time
    check_counts(stats)
    assert "master" not in stats and all("time_s" not in row
                                         for row in stats["instances"].values())
    assert read_results(tmp_path / "out").metadata["statistics"] == stats


def test_timing_and_a_cycle_computed_per_step_change_no_number(write_scenario, tmp_path,
                                                               monkeypatch):
    """The timed loop, and the due instances computed at every step (a multi-rate cycle
    longer than MAX_PLAN), give the untimed loop's numbers bit for bit."""
    path = write_scenario(SCENARIO.format(algorithm="gauss-seidel"))
    plain = simulate(load_scenario(path))
    timed = simulate(load_scenario(path), time_calls=True)
    monkeypatch.setattr(plan, "MAX_PLAN", 1)
    computed = simulate(load_scenario(path), time_calls=True)
    check_counts(computed.summary.statistics)
    for r in (timed, computed):
        assert r.columns == plain.columns
        for name in ["time", *plain.columns]:
            np.testing.assert_array_equal(r[name], plain[name], err_msg=name)
    assert plain["b.steps"][-1] == 50


def test_run_stats_prints_the_table_and_inspect_shows_the_results_folder(write_scenario,
                                                                         tmp_path, capsys):
    path = write_scenario(SCENARIO.format(algorithm="gauss-seidel"))
    out = tmp_path / "res"
    assert main(["run", str(path), "--out", str(out), "--stats", "--quiet", "--no-plots"]) == 0
    printed = capsys.readouterr().out
    lines = printed.splitlines()
    assert any(line.startswith("stepping loop: 100 base steps") for line in lines)
    for name, model in (("a", "CosimFirstOrder"), ("b", "CosimFirstOrder"),
                        ("c", "CosimFirstOrder"), ("g", "CosimGain")):
        row = next(line.split() for line in lines if line.strip().startswith(f"{name} ("))
        assert row[1] == f"({model})" and int(row[2]) == STEPS[name]
    assert any(line.strip().startswith("master (loop minus the instances)") for line in lines)
    meta = strict((out / "metadata.json").read_text())
    assert meta["statistics"]["timed_calls"] is True

    assert main(["inspect", str(out)]) == 0
    shown = capsys.readouterr().out
    assert f"{out}  (results of a run: metadata.json)" in shown and "status ok" in shown
    assert "order: a -> b -> c -> g" in shown
    for name in "abcg":
        assert any(line.strip().startswith(f"{name} (") for line in shown.splitlines())
    # the same table as the run printed
    assert printed[printed.index("stepping loop:"):].strip() in shown
    assert main(["inspect", str(out / "metadata.json")]) == 0
    assert capsys.readouterr().out == shown


def test_inspect_of_a_run_without_timing_says_how_to_get_it(write_scenario, tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["run", str(write_scenario(SCENARIO.format(algorithm="jacobi"))), "--out",
                 str(out), "--quiet", "--no-plots"]) == 0
    capsys.readouterr()
    assert main(["inspect", str(out)]) == 0
    shown = capsys.readouterr().out
    assert "calls not timed: run with --stats" in shown
    assert any(line.split()[:3] == ["b", "(CosimFirstOrder)", "50"]
               for line in shown.splitlines())


def test_inspect_of_a_folder_without_metadata_is_an_error(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["inspect", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert "neither an FMU file nor a model name" in err and "not a results folder" in err


@pytest.mark.parametrize("meta", [
    {},                                                              # nothing known
    {"instances": [1], "order": "ab", "statistics": {"instances": [2]}},   # wrong types
    {"scenario": 3, "instances": {"a": 5}, "statistics": {"instances": {"a": 1}, "steps": "x"}},
    {"status": "running", "instances": {"a": {"model": "M"}}},       # a run still going
])
def test_inspect_shows_any_metadata_without_a_traceback(tmp_path, capsys, meta):
    (tmp_path / "metadata.json").write_text(json.dumps(meta))
    assert main(["inspect", str(tmp_path)]) == 0
    shown = capsys.readouterr().out
    assert shown.startswith(f"{tmp_path}  (results of a run: metadata.json)")


def test_inspect_of_metadata_that_is_not_json_is_a_message(tmp_path, capsys):
    (tmp_path / "metadata.json").write_text("{not json")
    assert main(["inspect", str(tmp_path)]) == 1
    assert "cannot read" in capsys.readouterr().err
