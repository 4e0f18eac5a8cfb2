"""What ``validate`` and ``run`` print about a bad scenario, read as a user reads it: the cause
first, the problems that only follow from it folded into one line, errors before warnings, each
problem placed where its value came from (the file and line, or the option), numbers short.

Every case runs the real command line (:func:`orchestration.cli.main`) on the shipped default
scenario or a copy of it with one mistake."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from orchestration.build import build_fmus
from orchestration.cli import main
from orchestration.cosim.messages import fold, short
from orchestration.project import SCENARIO_DIR

DEFAULT = SCENARIO_DIR / "default.toml"
TEXT = DEFAULT.read_text(encoding="utf-8")


def line_of(text: str, fragment: str) -> int:
    """The 1-based line of the first line of ``text`` holding ``fragment``."""
    return next(i for i, ln in enumerate(text.splitlines(), 1) if fragment in ln)


def cli(capsys, *args: str) -> tuple[int, list[str], str]:
    """Exit status, the lines on stderr, and stdout of ``biplane-cosim ARGS``."""
    status = main(list(args))
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return status, out.err.splitlines(), out.out


@pytest.fixture
def typo(tmp_path) -> Path:
    """The default scenario with its controller's table renamed: 'controller' -> 'controler'."""
    assert TEXT.count("[instances.controller]") == 1
    path = tmp_path / "typo.toml"
    path.write_text(TEXT.replace("[instances.controller]", "[instances.controler]"))
    return path


def test_a_renamed_instance_gives_its_cause_and_one_folded_line(capsys, typo):
    status, err, _ = cli(capsys, "validate", str(typo), "--backend", "inprocess")
    assert status == 2
    first = line_of(TEXT, "controller.pos")
    assert err == [
        "error: 12 problems in the scenario:",
        f"  - {typo}:{first}: connection 'trajectory.pos -> controller.pos': unknown instance "
        f"'controller'; did you mean 'controler'?",
        "    and 11 more problems and 7 warnings that follow from the unknown instance "
        "'controller'"], err


def test_the_folded_problems_are_all_kept_in_the_error(typo):
    from orchestration import load_scenario
    from orchestration.cosim.scenario import ScenarioError

    with pytest.raises(ScenarioError) as info:
        load_scenario(typo, backend="inprocess")
    e = info.value
    # nothing is lost: the API keeps every problem and warning, and what each follows from
    assert len(e.problems) == 12 and len(e.warnings) == 7
    assert all("unknown instance 'controller'" in p for p in e.problems)
    assert all("instance 'controler': input" in w for w in e.warnings)
    assert set(e.causes.values()) == {"the unknown instance 'controller'"}
    # the inputs the refused connections would have fed are not called unconnected
    assert not any("'plant'" in w or "'estimator'" in w for w in e.warnings)
    assert e.shown_warnings() == []


def test_errors_come_before_warnings(capsys, tmp_path):
    # one unconnected input (a warning) and one bad parameter (an error), unrelated
    link = '"controller.lambda_hat -> estimator.inv_mass",'
    assert link in TEXT
    path = tmp_path / "two.toml"
    path.write_text(TEXT.replace(link, "").replace("mass = 12.0", "mass = 12.0, Ixz = 'x'"))
    assert "Ixz = 'x'" in path.read_text()
    status, err, _ = cli(capsys, "validate", str(path), "--backend", "inprocess")
    assert status == 2
    kinds = [ln.split(":")[0] for ln in err if not ln.startswith(" ")]
    assert kinds == ["error", "warning"], err
    assert err[1] == (f"  - {path}:{line_of(TEXT, 'mass = 12.0')}: instance 'plant': parameter "
                      f"'Ixz' is Real; 'x' is not a Real value")
    assert err[2] == (f"warning: {path}:{line_of(TEXT, '[instances.estimator]')}: instance "
                      f"'estimator': input 'inv_mass' is not connected; it stays at its start "
                      f"value 0.0833333")


def test_two_sources_of_a_vector_are_one_line(capsys):
    status, err, _ = cli(capsys, "validate", "default", "--backend", "inprocess",
                         "--set", "estimator.meas=[1, 2, 3, 4, 5, 6]")
    assert status == 2
    assert err[0] == "error: 6 problems in the scenario:"
    assert err[1].endswith(": input 'estimator.meas[1]' has two sources: the value 1.0 bound in "
                           "its parameters and connection 'plant.meas -> estimator.meas'")
    assert err[2:] == ["    and 5 more that follow from connection 'plant.meas -> "
                       "estimator.meas' to inputs that already have a source"]


# -- where a problem comes from ------------------------------------------------------------------
def test_a_set_problem_names_the_option_a_file_problem_the_file_and_line(capsys, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(TEXT.replace("mass = 12.0", "mass = 12.0, Izzz = 1.0"))
    status, err, _ = cli(capsys, "validate", str(path), "--backend", "inprocess",
                         "--set", "controller.fmu=BiplaneBSC", "--set", "controler.k=1",
                         "--stop", "-1")
    assert status == 2
    assert err == [
        "error: 4 problems in the scenario:",
        "  - --set 'controler.k=1': unknown instance 'controler'; did you mean 'controller'?",
        "  - --stop: [simulation]: stop time -1.0 s is not after the start time 0.0 s",
        f"  - {path}:{line_of(TEXT, 'mass = 12.0')}: instance 'plant': unknown parameter "
        f"'Izzz' (model 'BiplanePlant'); did you mean 'Izz'?",
        "  - --set 'controller.fmu=BiplaneBSC': instance 'controller': unknown parameter 'fmu' "
        "(model 'BiplaneHC'): 'fmu' is not a parameter but its model, a key of "
        "[instances.controller]: give it with --use controller=BiplaneBSC (in a file: fmu = ... "
        "in [instances.controller])"], err


def test_a_warning_about_a_set_value_names_the_option(capsys):
    status, _, out = cli(capsys, "validate", "default", "--backend", "inprocess",
                         "--set", "plant.mass=1e9")
    assert status == 0
    assert out.splitlines()[:1] == [
        "warning: --set 'plant.mass=1e9': instance 'plant': mass 1000000000.0 kg weighs m g = "
        "9.8e+09 N, more than the thrust limit thrust_max = 264.6 N: the vehicle cannot hold its "
        "altitude"], out


@pytest.mark.parametrize("command", ["validate", "run"])
def test_a_missing_file_is_one_line_saying_it_cannot_be_read(capsys, tmp_path, command):
    missing = tmp_path / "nope.toml"
    status, err, _ = cli(capsys, command, str(missing), *(["--quiet"] if command == "run" else []))
    assert status == 2
    assert err == [f"error: {missing}: cannot read the scenario: No such file or directory"]


def test_a_folder_is_one_line_saying_it_cannot_be_read(capsys, tmp_path):
    status, err, _ = cli(capsys, "validate", str(tmp_path))
    assert (status, err) == (2, [f"error: {tmp_path}: cannot read the scenario: Is a directory"])


# -- an FMU not built yet ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def without_controller(tmp_path_factory) -> Path:
    """A folder of the default loop's FMUs but the controller's (BiplaneHC): not built yet."""
    out = tmp_path_factory.mktemp("partial_fmus")
    build_fmus(out, ["BiplanePlant", "BiplaneWind", "BiplaneTrajectory", "BiplaneEstimator"])
    assert not (out / "BiplaneHC.fmu").exists()
    return out


def test_validate_of_an_fmu_not_built_says_run_builds_it_and_warns_nothing(
        capsys, without_controller):
    status, err, _ = cli(capsys, "validate", "default", "--fmu-dir", str(without_controller))
    assert status == 2
    fmu_line = line_of(TEXT, 'fmu = "BiplaneHC"')
    assert err == [
        "error: 1 problem in the scenario:",
        f"  - {DEFAULT}:{fmu_line}: FMU of model 'BiplaneHC' not found at "
        f"{without_controller / 'BiplaneHC.fmu'} (not built yet): 'biplane-cosim run' builds it "
        f"on the way, or 'biplane-cosim build --out {without_controller}' builds them all now"], err


def test_an_ssp_problem_from_an_option_names_the_option(capsys, tmp_path, without_controller):
    ssp = tmp_path / "default.ssp"
    fmus = tmp_path / "fmus"
    shutil.copytree(without_controller, fmus)
    build_fmus(fmus, ["BiplaneHC"])
    assert cli(capsys, "export", "default", "--ssp", str(ssp), "--fmu-dir", str(fmus))[0] == 0
    status, err, _ = cli(capsys, "validate", str(ssp), "--fmu-dir", str(fmus),
                         "--set", "plant.Ixz=abc")
    assert status == 2
    assert err == ["error: 1 problem in the scenario:",
                   "  - --set 'plant.Ixz=abc': instance 'plant': parameter 'Ixz' is Real; 'abc' "
                   "is not a Real value"], err


# -- numbers -------------------------------------------------------------------------------------
def test_numbers_in_messages_are_short(capsys, tmp_path):
    link = '"controller.cmd -> plant.cmd",'
    assert link in TEXT
    path = tmp_path / "open.toml"
    path.write_text(TEXT.replace(link, ""))
    status, _, out = cli(capsys, "validate", str(path), "--backend", "inprocess")
    assert status == 0
    # the plant's start command is its hover thrust m g = 12 * 9.8 = 117.60000000000001 N
    assert 12 * 9.8 != 117.6
    assert ("instance 'plant': input 'cmd' is not connected; it stays at its start values "
            "(117.6, 0.0, 0.0, 0.0)") in out
    assert "0.0 s to 180.0 s, base step 0.001 s (180000 steps)" in out


@pytest.mark.parametrize("value, text", [
    (12 * 9.8, "117.6"), (0.1 + 0.2, "0.3"), (1 / 12, "0.0833333"), (0.001, "0.001"),
    (1.23456789, "1.23456789"), (1e9, "1000000000.0"), (1e300, "1e+300"), (2.5e-7, "2.5e-07"),
    (-3.0, "-3.0"), (0.0, "0.0"), (float("nan"), "nan"), (float("-inf"), "-inf"), (7, "7"),
    (True, "True"), ("abc", "'abc'"), ((117.60000000000001,), "(117.6,)"),
    ([1 / 3, 2], "[0.333333, 2]"), (12.0000001, "12.0000001"),
])
def test_short_prints_a_number_as_it_reads(value, text):
    assert short(value) == text


def test_fold_keeps_the_first_of_a_cause_and_counts_the_rest():
    causes = {"f:1: a": "X", "f:3: c": "X", "f:5: w2": "X", "f:6: w3": "Y", "f:7: w4": "Y"}
    problems, warnings = fold(["f:1: a", "f:2: b", "f:3: c"],
                              ["f:4: w1", "f:5: w2", "f:6: w3", "f:7: w4"], causes)
    assert problems == ["f:1: a", "and 1 more problem and 1 warning that follow from X",
                        "f:2: b"]
    assert warnings == ["f:4: w1", "f:6: w3", "and 1 more warning that follows from Y"]
