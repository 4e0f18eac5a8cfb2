"""Every value of a scenario is checked at load time by the rule its component declares, and
one cause gives exactly one problem: parameters and bound inputs against their ranges, the
estimator's RK4 stability, finite time tables and steps, the 1e9-step limit (``--force``); a
weight above the thrust limit is a warning. ``validate`` of the shipped default scenario, with
one bad value each."""
from __future__ import annotations

import pytest

from orchestration import load_scenario
from orchestration.cli import main
from orchestration.cosim.scenario import MAX_STEPS, Overrides, ScenarioError
from orchestration.project import SCENARIO_DIR

DEFAULT = SCENARIO_DIR / "default.toml"
TABLE = """
[[timetable]]
target = "plant.mass"
times = {times}
values = {values}
"""

#: (id, extra arguments of ``validate default``, text of the one problem)
CASES = [
    ("mass-negative", ["--set", "plant.mass=-12"], "input 'mass' = -12.0 kg is out of range"),
    ("mass-zero", ["--set", "plant.mass=0"], "input 'mass' = 0.0 kg is out of range"),
    ("mass-nan", ["--set", "plant.mass=nan"], "nan is not a finite Real value"),
    ("mass-not-a-number", ["--set", "plant.mass=heavy"], "'heavy' is not a Real value"),
    ("param-out-of-range", ["--set", "plant.Ixx=-1"], "parameter 'Ixx' = -1.0 kg.m2 is out of"),
    ("param-inf", ["--set", "controller.mass=inf"], "inf is not a finite Real value"),
    ("integer-overflow", ["--set", "plant.noise_seed=100000000000000"],
     "is not an Integer value in [-2147483648, 2147483647]"),
    ("rk4-unstable", ["--set", "estimator.w0_position=1e4"],
     "makes the RK4 integration of the position ESO unstable"),
    ("rk4-unstable-do", ["--set", "estimator.L_attitude=1e4"],
     "makes the RK4 integration of the DO unstable"),
    ("eso-condition", ["--set", "estimator.eso_c3=100"], "ESO stability condition"),
    ("overflowing-gain", ["--set", "estimator.w0_attitude=1e300"],
     "these parameter values cannot be used: OverflowError"),
    ("base-step-zero", ["--step", "0"], "base_step = 0.0 s must be > 0"),
    ("base-step-negative", ["--step", "-0.001"], "base_step = -0.001 s must be > 0"),
    ("base-step-inf", ["--step", "inf"], "'base_step' = inf must be a finite number"),
    ("stop-nan", ["--stop", "nan"], "'stop' = nan must be a finite number"),
    ("stop-before-start", ["--stop", "-1"], "is not after the start time"),
    ("too-many-steps", ["--stop", "1e12"],
     "1e+15 base steps (1e+12 s at 0.001 s); a run of more than 1e+09 base steps needs --force"),
    ("steps-not-finite", ["--stop", "1e300", "--step", "1e-300"],
     "is not a finite number of steps"),
]


def validate(capsys, *args: str) -> tuple[int, list[str], list[str]]:
    status = main(["validate", "default", "--backend", "inprocess", *args])
    captured = capsys.readouterr()
    err = captured.err
    problems = [ln for ln in err.splitlines() if ln.startswith("  - ")]
    warnings = [ln for ln in (captured.out + err).splitlines() if ln.startswith("warning: ")]
    assert "Traceback" not in err
    return status, problems, warnings


@pytest.mark.parametrize("args, text", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_bad_value_is_one_problem(capsys, args, text):
    status, problems, warnings = validate(capsys, *args)
    assert status == 2
    assert len(problems) == 1, problems
    assert text in problems[0]
    # a refused bound input is not also reported as unconnected
    assert not any("not connected" in w for w in warnings), warnings


def test_more_than_1e9_steps_run_with_force(capsys):
    status, problems, _ = validate(capsys, "--stop", "1e7", "--force")
    assert status == 0 and not problems
    assert MAX_STEPS == 10 ** 9


def test_a_weight_above_the_thrust_limit_is_a_warning(capsys):
    status, problems, warnings = validate(capsys, "--set", "plant.mass=1e300")
    assert status == 0 and not problems
    assert any("mass 1e+300 kg weighs m g = 9.8e+300 N, more than the thrust limit "
               "thrust_max = 264.6 N" in w for w in warnings), warnings
    status, _, warnings = validate(capsys, "--set", "plant.mass=18", "--set",
                                   "plant.thrust_max=150")
    assert status == 0 and any("thrust limit thrust_max = 150.0 N" in w for w in warnings)
    status, _, warnings = validate(capsys)
    assert status == 0 and not any("thrust limit" in w for w in warnings)


@pytest.mark.parametrize("times, values, text", [
    ("[0.0, 50.0]", "[12.0, nan]", "values must be finite numbers; got nan"),
    ("[0.0, inf]", "[12.0, 18.0]", "times must be finite numbers; got inf"),
    ("[0.0, 50.0]", "[12.0, -1.0]", "value at t = 50.0 s"),
    ("[0.0, 50.0, 80.0]", "[-1.0, -2.0, 18.0]", "value at t = 0.0 s"),
], ids=["value-nan", "time-inf", "value-out-of-range", "two-bad-values"])
def test_a_bad_time_table_is_one_problem(tmp_path, times, values, text):
    src = DEFAULT.read_text()
    binding = "parameters = { mass = 12.0 }"      # the table drives the mass instead
    assert binding in src
    path = tmp_path / "table.toml"
    path.write_text(src.replace(binding, "") + TABLE.format(times=times, values=values))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, backend="inprocess")
    problems = info.value.problems
    assert len(problems) == 1 and text in problems[0], problems
    assert not any("not connected" in w for w in info.value.warnings)


def test_a_bad_step_or_interval_is_one_problem(tmp_path):
    src = DEFAULT.read_text()
    for old, new, text in (("interval = 0.01", "interval = inf", "interval = inf s must be"),
                           ("interval = 0.01", "interval = nan", "interval = nan s must be")):
        assert old in src
        path = tmp_path / "bad.toml"
        path.write_text(src.replace(old, new, 1))
        with pytest.raises(ScenarioError) as info:
            load_scenario(path, Overrides(), backend="inprocess")
        assert len(info.value.problems) == 1 and text in info.value.problems[0]
