"""Every mistake a user can make on the command line, and every fault of the machine it runs on,
is one message and an exit status, never a traceback (``--debug`` adds it); ``metadata.json`` is
strict JSON whatever happened; values the components would refuse are refused at load time,
each by one problem.

Each case of :data:`CASES` runs ``biplane-cosim`` in-process through :func:`main`; the faults that
need a real process or a real device (a full disk, /dev/full) run it in a subprocess."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import mounted_tmpfs
from orchestration import load_scenario
from orchestration.cli import main
from orchestration.cosim.master import Master, SimulationError
from orchestration.cosim.observers import CsvRecorder
from orchestration.cosim.results import read_results
from orchestration.cosim.results_folder import LOCK_NAME

ROOT = Path(__file__).resolve().parents[2]

SMALL = """
[simulation]
stop = 0.3
base_step = 0.1
[instances.a]
fmu = "{CosimFirstOrder}"
parameters = { u = 1.0 }
"""


def strict_json(path: Path) -> dict:
    def refuse(name: str) -> None:
        raise AssertionError(f"{path} contains the non-JSON literal {name}")
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def with_entry(src: Path, dest: Path, entry: str) -> Path:
    """A copy of FMU ``src`` with one more archive entry named ``entry``."""
    shutil.copy(src, dest)
    with zipfile.ZipFile(dest, "a") as zf:
        zf.writestr(zipfile.ZipInfo(entry), "evil")
    return dest


@pytest.fixture
def files(tmp_path, test_fmus, write_scenario):
    """The bad files and folders of the cases, by name."""
    f = {"tmp": tmp_path}
    (tmp_path / "afile").write_text("a regular file")
    (tmp_path / "empty").mkdir()
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00 not text")
    (tmp_path / "broken.toml").write_text("[simulation\nstop = ")
    (tmp_path / "fake.fmu").write_text("not a zip archive")
    os.mkfifo(tmp_path / "pipe.toml")     # reading would block forever
    os.mkfifo(tmp_path / "pipe.fmu")
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "results.csv").write_text("a,b\n1,2\n")
    notnum = tmp_path / "notnumbers"
    notnum.mkdir()
    (notnum / "results.csv").write_text("time,x\n0.0,1.0\nabc,2.0\n")
    for name, entry in (("backslash", "resources\\evil.txt"), ("absolute", "/tmp/evil.txt"),
                        ("dotdot", "../evil.txt")):
        fmu = with_entry(test_fmus["CosimFirstOrder"], tmp_path / f"{name}.fmu", entry)
        f[name] = write_scenario(SMALL.replace("{CosimFirstOrder}", fmu.as_posix()),
                                 f"{name}.toml")
    f["fake"] = write_scenario(SMALL.replace("{CosimFirstOrder}", "fake.fmu"), "fake.toml")
    f["small"] = write_scenario(SMALL, "small.toml")
    finished = tmp_path / "finished"
    finished.mkdir()
    (finished / "metadata.json").write_text('{"status": "ok"}')
    (finished / "results.csv").write_text("time\n0.0\n")
    return f


def t(name: str) -> str:
    return "{tmp}/" + name


#: (id, arguments ({tmp} is the test's folder), exit status, text the message must contain)
CASES = [
    # results folders and files
    ("out-under-a-file", ["run", t("small.toml"), "--out", t("afile/res"), "--quiet"], 1,
     "afile is a file, not a folder"),
    ("out-is-a-file", ["run", t("small.toml"), "--out", t("afile"), "--quiet"], 1,
     "it is a file, not a folder"),
    ("out-cannot-be-made", ["run", t("small.toml"), "--out", "/proc/1/res", "--quiet"], 1,
     "cannot create the results folder /proc/1/res"),
    ("out-has-earlier-results", ["run", t("small.toml"), "--out", t("finished"), "--quiet"], 2,
     "holds the results of an earlier run; pass --overwrite"),
    ("plot-empty-folder", ["plot", t("empty")], 2, "holds no results (results.csv is missing)"),
    ("plot-missing-subfolder", ["plot", t("finished/missing")], 2, "does not exist"),
    ("plot-missing-folder", ["plot", t("nowhere")], 2, "does not exist"),
    ("plot-not-results", ["plot", t("garbage")], 1, "is not a results file of this tool"),
    ("plot-row-not-numbers", ["plot", t("notnumbers")], 1, "a row is not numbers"),
    ("plot-no-rows", ["plot", t("finished")], 1, "no figure"),
    # FMU archives
    ("fmu-entry-backslash", ["validate", t("backslash.toml")], 2, "contains a backslash"),
    ("fmu-entry-absolute", ["validate", t("absolute.toml")], 2, "is an absolute path"),
    ("fmu-entry-dotdot", ["run", t("dotdot.toml"), "--out", t("r"), "--quiet"], 2,
     "has a '..' component"),
    ("fmu-not-a-zip", ["validate", t("fake.toml")], 2, "not an FMU (cannot read it as a ZIP"),
    ("inspect-not-a-zip", ["inspect", t("fake.fmu")], 2, "not an FMU"),
    ("inspect-folder", ["inspect", t("empty")], 2, "neither an FMU file nor a model name"),
    ("inspect-unknown-model", ["inspect", "NoSuchModel"], 2, "neither an FMU file"),
    # scenario files
    ("scenario-not-utf8", ["validate", t("binary.toml")], 2, "not UTF-8 text (byte 0xff"),
    ("scenario-not-toml", ["validate", t("broken.toml")], 2, "not valid TOML"),
    ("scenario-is-a-folder", ["validate", t("empty")], 2, "cannot read the scenario"),
    ("scenario-missing", ["run", t("missing.toml"), "--quiet"], 2,
     "missing.toml: cannot read the scenario: No such file or directory"),
    ("scenario-named-pipe", ["validate", t("pipe.toml")], 2, "not a regular file"),
    ("inspect-named-pipe", ["inspect", t("pipe.fmu")], 2, "neither an FMU file"),
    # subcommands with bad arguments
    ("run-bad-float", ["run", t("small.toml"), "--stop", "abc"], 2, "invalid float value"),
    ("run-bad-algorithm", ["run", t("small.toml"), "--algorithm", "euler"], 2, "invalid choice"),
    ("run-bad-set", ["validate", t("small.toml"), "--set", "a.u"], 2,
     "expected instance.parameter=value"),
    ("validate-unknown-option", ["validate", t("small.toml"), "--bogus"], 2,
     "unrecognized arguments"),
    ("no-subcommand", [], 2, "required"),
    ("plot-no-folder", ["plot"], 2, "required: results"),
    ("build-out-under-a-file", ["build", "--out", t("afile/fmus"), "--models", "BiplanePlant"],
     1, "afile/fmus"),
    ("build-unknown-model", ["build", "--out", t("fmus"), "--models", "NoSuch"], 1,
     "unknown model(s) NoSuch"),
    ("paper-no-seeds", ["paper", "--seeds", "0", "--out", t("paper")], 2, "--seeds must be >= 1"),
    ("paper-report-nothing", ["paper", "--report-only", "--out", t("empty")], 2,
     "no recorded runs"),
]


@pytest.mark.parametrize("argv, status, text", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_bad_input_is_one_message_and_an_exit_status(files, capsys, argv, status, text):
    args = [a.replace("{tmp}", str(files["tmp"])) for a in argv]
    try:
        got = main(args)
    except SystemExit as e:          # argparse's own usage errors
        got = e.code
    err = capsys.readouterr().err
    assert got == status, err
    assert text in err
    assert "Traceback" not in err


def test_a_plot_of_a_missing_subfolder_leaves_the_parent_alone(files, capsys):
    parent = files["tmp"] / "finished"
    before = sorted(p.name for p in parent.iterdir())
    assert main(["plot", str(parent / "sub")]) == 2
    assert sorted(p.name for p in parent.iterdir()) == before


def test_debug_adds_the_traceback(files, capsys):
    assert main(["--debug", "plot", str(files["tmp"] / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and "ResultsMissing" in err and "does not exist" in err
    assert main(["plot", str(files["tmp"] / "nowhere"), "--debug"]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_an_unsafe_archive_is_refused_by_the_master_too(write_scenario, test_fmus, tmp_path):
    """A scenario loaded from a good FMU whose file is replaced before the run: the master
    checks the archive again before extracting it, and nothing lands outside its folder."""
    fmu = tmp_path / "swapped.fmu"
    shutil.copy(test_fmus["CosimFirstOrder"], fmu)
    sc = load_scenario(write_scenario(SMALL.replace("{CosimFirstOrder}", fmu.as_posix())))
    with_entry(test_fmus["CosimFirstOrder"], fmu, "../../escaped.txt")
    with pytest.raises(SimulationError) as info:
        Master(sc, [CsvRecorder(tmp_path / "out")]).run()
    assert "extracting the FMU" in str(info.value) and "'..' component" in str(info.value)
    assert not list(tmp_path.rglob("escaped.txt"))
    meta = strict_json(tmp_path / "out" / "metadata.json")
    assert meta["status"] == "failed" and meta["failure"]["instance"] == "a"


def test_metadata_of_an_early_failure_is_strict_json(write_scenario, tmp_path):
    """A failure in initialisation (no step taken: no loop time, no steps per second)."""
    path = write_scenario("""
        [simulation]
        stop = 0.1
        base_step = 0.01
        [instances.plant]
        fmu = "BiplanePlant"
        parameters = { mass = 12.0, force = [0.0, 0.0, 0.0], moment = [0.0, 0.0, 0.0] }
        """)
    sc = load_scenario(path, backend="inprocess")
    sc.instances["plant"].parameters["mass"] = 0.0     # past the loader (which refuses it)
    with pytest.raises(SimulationError):
        Master(sc, [CsvRecorder(tmp_path / "out")]).run()
    meta = strict_json(tmp_path / "out" / "metadata.json")
    assert meta["status"] == "failed" and meta["steps_per_second"] is None
    assert meta["steps_done"] == 0


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "orchestration", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=300)


def test_a_results_file_linked_to_dev_full_is_refused(files):
    """A link to /dev/full (every write fails with ENOSPC) in the place of results.csv: not
    written through (``test_results_files.py`` has the other links and pipes)."""
    out = files["tmp"] / "devfull"
    out.mkdir()
    (out / "results.csv").symlink_to("/dev/full")
    proc = _cli(["run", str(files["small"]), "--out", str(out), "--quiet", "--overwrite"],
                files["tmp"])
    assert proc.returncode == 1, proc.stderr
    assert f"refusing to write {out / 'results.csv'}: it is a symbolic link" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (out / LOCK_NAME).exists()


@pytest.fixture
def tiny_disk(tmp_path):
    """A 400 KiB tmpfs (root only; skipped where it cannot be mounted)."""
    yield from mounted_tmpfs(tmp_path / "tiny", "400k")


def test_a_disk_that_fills_up_during_the_run_stops_it_with_the_metadata_complete(tiny_disk,
                                                                                 tmp_path):
    out = tiny_disk / "res"
    proc = _cli(["run", "default", "--out", str(out), "--stop", "10", "--quiet", "--no-plots"],
                tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert "No space left on device" in proc.stderr and "Traceback" not in proc.stderr
    assert "fmi2" not in proc.stderr and "instance '" not in proc.stderr   # not an FMU's fault
    meta = strict_json(out / "metadata.json")        # written in the space the lock reserved
    assert meta["status"] == "failed" and "No space left on device" in meta["error"]
    assert meta["failure"]["function"] == "writing the results"
    r = read_results(out)
    assert meta["rows"] == len(r.time) > 10 and 0 < meta["steps_done"] < 10000
    assert not (out / LOCK_NAME).exists()


def test_a_closed_stdout_is_not_an_error(test_fmus, tmp_path):
    """``biplane-cosim inspect X | head -1``: the reader goes away after one line."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "orchestration", "inspect",
                             str(test_fmus["CosimVector"])], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env, cwd=tmp_path)
    proc.stdout.close()                      # before the command writes anything
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141, err
    assert err == ""


def test_after_a_run_nothing_in_the_process_points_into_its_removed_temp_folder(write_scenario,
                                                                                tmp_path):
    """pythonfmu FMUs carry a copy of pythonfmu and put their resources folder on sys.path; the
    process must not keep importing from the extraction folder the master removed (seen: a
    later in-process FMU build wrote FMUs without a binary)."""
    import pythonfmu
    import pythonfmu.builder

    Master(load_scenario(write_scenario(SMALL)), [CsvRecorder(tmp_path / "out")]).run()
    assert not [p for p in sys.path if "biplane-cosim-" in str(p)]
    assert "biplane-cosim-" not in pythonfmu.__file__
    assert list((pythonfmu.builder.HERE / "resources" / "binaries").rglob("*.so"))
