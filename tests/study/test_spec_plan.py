"""Study files, --vary values, the grid, run keys and the range checks (nothing is simulated)."""
from __future__ import annotations

from pathlib import Path

import pytest

from orchestration.paper.manifest import load_manifest
from orchestration.study import plan as plan_mod
from orchestration.study.spec import (
    STUDIES_DIR,
    StudyError,
    from_args,
    load_study,
    parse_seeds,
    parse_vary,
    values_from_text,
)

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "orchestration" / "scenarios" / "default.toml"
PAPER = ROOT / "orchestration" / "scenarios" / "paper"


def test_vary_values_lists_ranges_and_log_ranges():
    assert parse_vary("controller.k1=4,8,16") == ("controller.k1", [4, 8, 16])
    assert values_from_text("1:2:5") == [1.0, 1.25, 1.5, 1.75, 2.0]
    assert values_from_text("log:1:100:3") == [1.0, 10.0, 100.0]
    assert values_from_text('light,"moderate",true') == ["light", "moderate", True]
    for bad in ("k1[1]=1,2", "controller.k1", "controller.k1=", "controller="):
        with pytest.raises(ValueError):
            parse_vary(bad)


def test_seeds():
    assert parse_seeds("1-3,7") == (1, 2, 3, 7)
    assert parse_seeds(4) == (1, 2, 3, 4)
    assert parse_seeds([5, 2, 2]) == (2, 5)
    for bad in ("3-1", "", 0, True):
        with pytest.raises(ValueError):
            parse_seeds(bad)


def test_grid_zip_and_keys_independent_of_order():
    spec = from_args(DEFAULT, ["estimator.L_position=5,10", "wind.mean_speed=1,3,6"],
                     seeds="1-2")
    plan = plan_mod.make_plan(spec)
    assert len(plan.points) == 6 and len(plan.runs) == 12
    assert plan.points[0] == (("estimator.L_position", 5.0), ("wind.mean_speed", 1.0))
    # the same runs given in another order have the same keys
    other = plan_mod.make_plan(from_args(DEFAULT, ["wind.mean_speed=6,3,1",
                                                   "estimator.L_position=10.0,5.0"],
                                         seeds="2,1"))
    assert {r.key for r in other.runs} == {r.key for r in plan.runs}
    # zipped: pairs, not a grid; mismatched lengths are refused
    z = plan_mod.make_plan(from_args(DEFAULT, ["estimator.L_position=5,10",
                                               "wind.mean_speed=1,3"], zip_values=True))
    assert [r.point for r in z.runs] == [
        (("estimator.L_position", 5.0), ("wind.mean_speed", 1.0)),
        (("estimator.L_position", 10.0), ("wind.mean_speed", 3.0))]
    with pytest.raises(StudyError, match="as many values"):
        from_args(DEFAULT, ["estimator.L_position=5,10", "wind.mean_speed=1"], zip_values=True)


def test_a_parameter_a_scenario_lacks_is_not_varied_there_and_runs_once(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(f"""
seeds = [1]
[scenarios]
bsc_do = "{(PAPER / 'bsc_do.toml').as_posix()}"
itsmc_do = "{(PAPER / 'itsmc_do.toml').as_posix()}"
[[vary]]
"controller.k1" = [4.0, 8.0]
[[override]]
where = {{ scenario = "itsmc_do" }}
set = ["controller.att_w=10.0"]
""")
    plan = plan_mod.make_plan(load_study(study))
    assert plan.skipped == {"bsc_do": [], "itsmc_do": ["controller.k1"]}
    assert sorted(r.scenario for r in plan.runs) == ["bsc_do", "bsc_do", "itsmc_do"]
    (itsmc,) = [r for r in plan.runs if r.scenario == "itsmc_do"]
    assert "controller.att_w=10.0" in itsmc.sets and itsmc.point == ()
    # both grid points use that one ITSMC run
    assert plan.cells[(0, "itsmc_do", 1)] == plan.cells[(1, "itsmc_do", 1)] == itsmc.key


def test_values_out_of_range_and_unknown_names_are_refused_before_running():
    spec = from_args(DEFAULT, ["controller.k1=8,-1,0"], seeds="1-2")
    with pytest.raises(StudyError) as e:
        plan_mod.check(plan_mod.make_plan(spec))
    text = str(e.value)
    assert "2 problem(s)" in text and "'k1' = -1.0" in text and "'k1' = 0.0" in text
    assert "out of range" in text
    with pytest.raises(StudyError, match=r"did you mean estimator\.L_position"):
        plan_mod.make_plan(from_args(DEFAULT, ["estimator.L_positio=1,2"]))


def test_study_file_problems_are_all_reported(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("""
scenario = "missing.toml"
seeds = "3-1"
backend = "gpu"
colour = 1
[[vary]]
"controller.k1" = [1.0, 2.0]
"controller.k2" = [1.0]
[[vary]]
"controller.k3" = { start = 1, stop = 2 }
""")
    with pytest.raises(StudyError) as e:
        load_study(bad)
    text = str(e.value)
    for part in ("missing.toml", "seeds", "gpu", "colour", "as many values", "needs num"):
        assert part in text, part


def test_shipped_study_files_load_and_check():
    gains = plan_mod.make_plan(load_study(STUDIES_DIR / "gains_open_claims.toml"))
    plan_mod.check(gains)
    assert len(gains.points) == 27 and len(gains.runs) == 165
    fine = plan_mod.make_plan(load_study(STUDIES_DIR / "gains_position_fine.toml"))
    plan_mod.check(fine)
    assert len(fine.points) == 4 and len(fine.runs) == 70
    paper = load_study(STUDIES_DIR / "paper.toml")
    man = load_manifest()
    assert paper.scenarios == {name: spec.scenario for name, spec in man.runs.items()}
    assert paper.seeds == tuple(range(1, 11)) and paper.claims
    # `biplane-cosim paper` runs exactly the runs of this study file (same keys)
    from orchestration.paper.runner import paper_plan
    engine = paper_plan(man, list(man.runs), 10, None)
    assert len(engine.runs) == 90
    assert {r.key for r in engine.runs} == {r.key for r in plan_mod.make_plan(paper).runs}
