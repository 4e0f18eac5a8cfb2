"""Archives from elsewhere: extraction bounded, only referenced members written, sources kept
inside the archive. Real archives (zipfile; the large members are zeros that compress to a few
hundred kilobytes), real FMUs, the real command line."""
from __future__ import annotations

import os
import re
import resource
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from orchestration.cli import main

ROOT = Path(__file__).resolve().parents[2]
MIB = 1024 * 1024

GAINS = """
connections = ["a.y -> b.u"]
[simulation]
stop = 0.05
base_step = 0.01
[instances.a]
fmu = "{CosimGain}"
[instances.b]
fmu = "{CosimGain}"
"""


def add_zeros(archive: Path, member: str, size: int) -> None:
    """Append ``member``: ``size`` zero bytes, deflated (written in chunks, never held)."""
    chunk = bytes(MIB)
    with zipfile.ZipFile(archive, "a", compression=zipfile.ZIP_DEFLATED) as zf, \
            zf.open(member, "w", force_zip64=True) as out:
        for _ in range(size // MIB):
            out.write(chunk)


@pytest.fixture
def gains_ssp(write_scenario, tmp_path) -> Path:
    """The two-gain scenario exported as an SSP (its FMU under resources/)."""
    toml = write_scenario(GAINS)
    ssp = tmp_path / "gains.ssp"
    assert main(["export", str(toml), "--ssp", str(ssp)]) == 0
    return ssp


def cli(*args: str, tmpdir: Path, fsize: int | None = None) -> subprocess.CompletedProcess:
    """``python -m orchestration ARGS`` with ``TMPDIR=tmpdir``; files limited to ``fsize``."""
    def limit() -> None:
        if fsize is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # a write over it fails with EFBIG
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    env = dict(os.environ, TMPDIR=str(tmpdir), PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "orchestration", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, preexec_fn=limit, timeout=300)


def test_validate_writes_only_the_members_the_ssd_names(gains_ssp, tmp_path):
    # a 600 MiB member nothing names; the process may write no file above 20 MiB
    add_zeros(gains_ssp, "resources/unreferenced.bin", 600 * MIB)
    assert gains_ssp.stat().st_size < 5 * MIB
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    r = cli("validate", str(gains_ssp), tmpdir=tmpdir, fsize=20 * MIB)
    assert r.returncode == 0, r.stderr
    assert "OK: 2 instances, 1 connections" in r.stdout
    assert list(tmpdir.iterdir()) == []


def test_a_member_over_the_limit_is_refused_naming_it_and_the_option(gains_ssp, tmp_path):
    with zipfile.ZipFile(gains_ssp) as zf:
        fmu_bytes = zf.read("resources/CosimGain.fmu")
    big_fmu = tmp_path / "BigGain.fmu"
    big_fmu.write_bytes(fmu_bytes)
    add_zeros(big_fmu, "resources/table.bin", 600 * MIB)       # an FMU with a 600 MiB resource
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    toml = tmp_path / "big.toml"
    toml.write_text(GAINS.replace("{CosimGain}", big_fmu.as_posix()), encoding="utf-8")
    for command in ("validate", "run"):
        r = cli(command, str(toml), "--out", str(tmp_path / "res"), "--no-plots", "--quiet",
                tmpdir=tmpdir) if command == "run" else cli(command, str(toml), tmpdir=tmpdir)
        assert r.returncode == 2, r.stderr
        assert (f"instance 'a': {big_fmu}: 600.6 MiB uncompressed in all (the largest member: "
                f"'resources/table.bin', 600 MiB), over the limit of 512 MiB extracted from one "
                f"archive (--max-extract SIZE raises it)") in r.stderr
        assert list(tmpdir.iterdir()) == []
    assert not (tmp_path / "res" / "results.csv").exists()
    r = cli("validate", str(toml), "--max-extract", "1G", tmpdir=tmpdir)
    assert r.returncode == 0, r.stderr


def test_an_ssp_member_over_the_limit_is_a_problem_at_its_component(gains_ssp, capsys):
    with zipfile.ZipFile(gains_ssp) as zf:
        size = zf.getinfo("resources/CosimGain.fmu").file_size
    assert size > 100 * 1024
    assert main(["validate", str(gains_ssp), "--max-extract", "100K"]) == 2
    err = capsys.readouterr().err
    assert re.search(rf"gains.ssp/SystemStructure.ssd:\d+: component 'a' source "
                     rf"'resources/CosimGain.fmu': {re.escape(str(gains_ssp))}: member "
                     rf"'resources/CosimGain.fmu' is [\d.]+ KiB uncompressed, over the limit of "
                     rf"100 KiB extracted from one archive \(--max-extract SIZE raises it\)", err)


def test_an_archive_with_too_many_entries_is_refused(gains_ssp, tmp_path, capsys):
    with zipfile.ZipFile(gains_ssp, "a") as zf:
        for i in range(50):
            zf.writestr(f"extra/{i}.txt", "")
    assert main(["validate", str(gains_ssp), "--max-entries", "20"]) == 2
    err = capsys.readouterr().err
    assert re.search(rf"{re.escape(str(gains_ssp))}: 5\d entries, more than the limit of 20 "
                     r"entries an archive may have \(--max-entries N raises it\)", err)
    assert main(["validate", str(gains_ssp)]) == 0


def test_a_tmpdir_too_small_for_the_extraction_is_an_io_failure_exit_1(gains_ssp, tmp_path):
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    r = cli("validate", str(gains_ssp), tmpdir=tmpdir, fsize=64 * 1024)   # the FMU is larger
    assert r.returncode == 1, r.stderr
    assert re.search(r"error: cannot extract 'resources/CosimGain.fmu' of .*gains.ssp into "
                     r".*: File too large", r.stderr), r.stderr
    assert list(tmpdir.iterdir()) == []


def _with_source(ssp: Path, source: str, out: Path) -> Path:
    """A copy of ``ssp`` whose components' source is ``source``."""
    with zipfile.ZipFile(ssp) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "SystemStructure.ssd":
                data = data.replace(b'source="resources/CosimGain.fmu"',
                                    f'source="{source}"'.encode())
            zout.writestr(info, data)
    return out


def test_a_file_uri_outside_the_archive_is_refused_unless_allowed(gains_ssp, test_fmus,
                                                                  tmp_path, capsys):
    outside = test_fmus["CosimGain"].resolve()
    uri = outside.as_uri()
    trojan = _with_source(gains_ssp, uri, tmp_path / "trojan.ssp")
    assert main(["validate", str(trojan)]) == 2
    err = capsys.readouterr().err
    assert (f"component 'a' source '{uri}' points outside the archive (a source must be a "
            f"member of {trojan}; --allow-outside-sources reads files outside it)") in err
    assert "component 'b'" in err
    assert main(["validate", str(trojan), "--allow-outside-sources"]) == 0
    assert f"a: CosimGain, step 0.01 s, {outside}" in capsys.readouterr().out


def test_a_file_uri_relative_to_the_ssd_stays_in_the_archive(gains_ssp, tmp_path, capsys):
    inside = _with_source(gains_ssp, "file:resources/CosimGain.fmu", tmp_path / "inside.ssp")
    assert main(["validate", str(inside)]) == 0
    escape = _with_source(gains_ssp, "file:../CosimGain.fmu", tmp_path / "escape.ssp")
    assert main(["validate", str(escape)]) == 2
    assert "source 'file:../CosimGain.fmu' points outside the archive" in capsys.readouterr().err
