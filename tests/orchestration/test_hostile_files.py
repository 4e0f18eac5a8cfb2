"""Hostile but readable scenario files and command lines: each gets a clear message naming the
file (or the value), or is read exactly; never an internal error, never a file lost.

Real files through the real command line (``orchestration.cli.main``) and the test FMUs; the
SSPs are exported from a small TOML scenario by ``export`` itself. docs/reliability.md lists each
case with its test.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from orchestration.cli import main
from orchestration.cosim import ssp

#: a: first-order system, g: scalar gain; steps of 0.1 s over 1 s
SMALL = """\
title = "small"
connections = ["a.x -> g.u", "g.y -> a.u"]

[simulation]
stop = 1.0
base_step = 0.1
algorithm = "jacobi"

[instances.a]
fmu = "{CosimFirstOrder}"
parameters = { k = 0.5 }

[instances.g]
fmu = "{CosimGain}"
parameters = { select = 0 }
"""


@pytest.fixture
def small(write_scenario) -> Path:
    """The small scenario as a TOML file."""
    return write_scenario(SMALL, "small.toml")


@pytest.fixture
def ssd_dir(small, tmp_path, capsys) -> Path:
    """The small scenario exported to an SSP and unpacked: ``DIR/SystemStructure.ssd`` and its
    FMUs in ``DIR/resources``."""
    archive = tmp_path / "small.ssp"
    assert main(["export", str(small), "--ssp", str(archive)]) == 0
    out = tmp_path / "unpacked"
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(out)
    capsys.readouterr()
    return out


def _edit_ssd(folder: Path, old: str, new: str, doctype: str = "") -> Path:
    """The SSD in ``folder`` with ``old`` replaced by ``new`` (once) and ``doctype`` after the
    XML declaration."""
    path = folder / ssp.SSD_FILE
    text = path.read_text(encoding="utf-8")
    assert old in text, old
    text = text.replace(old, new, 1)
    if doctype:
        decl, rest = text.split("\n", 1)
        text = f"{decl}\n{doctype}\n{rest}"
    path.write_text(text, encoding="utf-8")
    return path


def _zip(folder: Path, archive: Path, extra: dict[str, bytes] | None = None) -> Path:
    """``folder`` packed as an SSP archive, with ``extra`` entries appended after."""
    with zipfile.ZipFile(archive, "w") as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(folder).as_posix())
        for name, data in (extra or {}).items():
            with pytest.warns(UserWarning, match="Duplicate name"):
                zf.writestr(name, data)
    return archive


# -- XML entities ----------------------------------------------------------------------------------
DOCTYPE = '<!DOCTYPE ssd:SystemStructureDescription [ <!ENTITY k "0.25"> <!ENTITY t "x"> ]>'


def test_an_entity_declared_in_the_ssd_is_read_in_element_text_and_in_attributes(ssd_dir, capsys):
    # before: an entity reference in element text gave "internal error: XMLSchemaValidateError";
    # an inline parameter value that is only an entity was refused as '' (the schema check of
    # the parameter set saw a copy without the DTD)
    path = _edit_ssd(ssd_dir, '<ssv:Real value="0.5"', '<ssv:Real value="&k;"', DOCTYPE)
    text = path.read_text(encoding="utf-8").replace("<ssd:Connections>",
                                                    "<ssd:Annotations>&t;</ssd:Annotations>"
                                                    "<ssd:Connections>", 1)
    path.write_text(text, encoding="utf-8")
    assert main(["validate", str(path)]) == 2        # text in Annotations: a schema problem
    err = capsys.readouterr().err
    assert "internal error" not in err
    assert f"{path}:" in err and "not valid against the SSP 1.0 schema" in err
    path.write_text(text.replace("<ssd:Annotations>&t;</ssd:Annotations>", ""), encoding="utf-8")
    assert main(["inspect", str(path)]) == 0
    assert main(["export", str(path), "--toml", str(ssd_dir / "back.toml")]) == 0
    assert "parameters = { k = 0.25 }" in (ssd_dir / "back.toml").read_text(encoding="utf-8")


@pytest.mark.parametrize("doctype, ref", [
    ('<!DOCTYPE ssd:SystemStructureDescription SYSTEM "ssd.dtd">', "&u;"),
    ('<!DOCTYPE ssd:SystemStructureDescription [ <!ENTITY u SYSTEM "file:///etc/hostname"> ]>',
     "&u;"),
], ids=["undeclared", "external"])
@pytest.mark.parametrize("place", ["text", "attribute"])
def test_an_entity_not_declared_in_the_ssd_is_a_problem_with_its_line(ssd_dir, capsys, doctype,
                                                                      ref, place):
    # before: in element text "internal error: XMLSchemaValidateError"; in an attribute it was
    # dropped silently (the title lost it)
    if place == "text":
        path = _edit_ssd(ssd_dir, "<ssd:Connection ", f"{ref}<ssd:Connection ", doctype)
    else:
        path = _edit_ssd(ssd_dir, 'title="small"', f'title="{ref}small"', doctype)
    line = next(i for i, t in enumerate(path.read_text().splitlines(), 1) if ref in t)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{line}: not well-formed XML: Entity 'u' not defined" in err
    assert "only entities declared in the document's internal DTD subset are read" in err
    assert "internal error" not in err


# -- archives ------------------------------------------------------------------------------------
def test_a_second_ssd_entry_in_an_archive_is_refused_naming_both(ssd_dir, tmp_path, capsys):
    # before: the last entry was read, silently
    size = (ssd_dir / ssp.SSD_FILE).stat().st_size
    archive = _zip(ssd_dir, tmp_path / "two.ssp", {ssp.SSD_FILE: b"<x/>"})
    n = len(zipfile.ZipFile(archive).infolist())
    assert main(["validate", str(archive)]) == 2
    err = capsys.readouterr().err
    assert (f"{archive}: 2 entries are named {ssp.SSD_FILE} (entry 1, {size} bytes; entry {n}, "
            f"4 bytes): which one is meant is ambiguous; remove all but one") in err
    assert "cannot read the SSP archive" not in err


def test_a_second_fmu_entry_in_an_archive_is_a_problem_of_its_component(ssd_dir, tmp_path, capsys):
    archive = _zip(ssd_dir, tmp_path / "two.ssp", {"resources/CosimGain.fmu": b"junk"})
    assert main(["validate", str(archive)]) == 2
    err = capsys.readouterr().err
    assert f"{archive}/{ssp.SSD_FILE}:" in err
    assert ("component 'g' source 'resources/CosimGain.fmu': " in err
            and "2 entries are named resources/CosimGain.fmu" in err)


# -- encodings -----------------------------------------------------------------------------------
def test_a_utf16_ssd_is_recorded_as_its_text(ssd_dir, tmp_path, capsys):
    # before: the metadata's scenario content was the UTF-16 bytes read as Latin-1 (mojibake)
    path = _edit_ssd(ssd_dir, 'title="small"', 'title="small \u2013 \u03a9"')
    text = path.read_text(encoding="utf-8").replace("encoding='UTF-8'", "encoding='UTF-16'")
    assert "encoding='UTF-16'" in text
    path.write_bytes(text.encode("utf-16"))
    archive = _zip(ssd_dir, tmp_path / "utf16.ssp")
    out = tmp_path / "res"
    assert main(["run", str(archive), "--out", str(out), "--no-plots"]) == 0
    scenario = json.loads((out / "metadata.json").read_text(encoding="utf-8"))["scenario"]
    assert scenario["title"] == "small \u2013 \u03a9"
    assert scenario["content"] == text


def test_a_mislabelled_encoding_is_named_with_the_archive_member_and_its_line(ssd_dir, tmp_path,
                                                                           capsys):
    # before: "cannot read the scenario: Error reading file '/tmp/biplane-cosim-ssp-.../
    # SystemStructure.ssd': Invalid bytes in character encoding" (a temporary path, removed)
    path = _edit_ssd(ssd_dir, 'title="small"', 'title="small \u00e9"')
    path.write_bytes(path.read_text(encoding="utf-8").encode("latin-1"))   # declared UTF-8
    line = next(i for i, t in enumerate(path.read_text("latin-1").splitlines(), 1) if "\u00e9" in t)
    archive = _zip(ssd_dir, tmp_path / "latin1.ssp")
    assert main(["validate", str(archive)]) == 2
    err = capsys.readouterr().err
    assert (f"{archive}/{ssp.SSD_FILE}:{line}: not well-formed XML: Invalid bytes in character "
            f"encoding") in err
    assert "biplane-cosim-ssp-" not in err and "/tmp" not in err.replace(str(tmp_path), "")


def test_a_mislabelled_ssv_file_is_named_with_its_line(ssd_dir, capsys):
    ssv = ssd_dir / "resources" / "a.ssv"
    ssv.write_bytes(textwrap.dedent(f"""\
        <?xml version="1.0" encoding="UTF-8"?>
        <ssv:ParameterSet xmlns:ssv="{ssp.SSV}" version="1.0" name="p">
          <ssv:Parameters><ssv:Parameter name="k\u00e9"><ssv:Real value="0.5"/></ssv:Parameter>
          </ssv:Parameters>
        </ssv:ParameterSet>
        """).encode("latin-1"))
    path = _edit_ssd(ssd_dir, "<ssd:ParameterBinding>",
                     '<ssd:ParameterBinding source="resources/a.ssv">')
    text = path.read_text(encoding="utf-8")
    start = text.index("<ssd:ParameterValues>", text.index('source="resources/a.ssv"'))
    end = text.index("</ssd:ParameterValues>", start) + len("</ssd:ParameterValues>")
    path.write_text(text[:start] + text[end:], encoding="utf-8")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{ssv}:3: not well-formed XML: Invalid bytes in character encoding" in err


# -- TOML ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("body, says", [
    ("x = " + "[" * 5000 + "]" * 5000 + "\n", "its arrays or inline tables are nested too deeply"),
    ("x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n",
     "its arrays or inline tables are nested too deeply"),
    ("[" + ".".join(["a"] * 5000) + "]\nb = 1\n",
     "its tables and arrays are nested more than 64 levels deep (under 'a.a.a ...'"),
    ("x = " + "[" * 100 + "]" * 100 + "\n",
     "its tables and arrays are nested more than 64 levels deep (under 'x'"),
], ids=["arrays-5000", "inline-tables-5000", "tables-5000", "arrays-100"])
@pytest.mark.parametrize("command", ["validate", "inspect", "run"])
def test_deeply_nested_toml_is_a_clear_error_naming_the_file(tmp_path, capsys, body, says,
                                                             command):
    # before: "internal error: RecursionError: maximum recursion depth exceeded"
    path = tmp_path / "deep.toml"
    path.write_text(body, encoding="utf-8")
    assert main([command, str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: cannot be read: {says}" in err and "a scenario needs at most 5" in err
    assert "internal error" not in err
    assert list(tmp_path.iterdir()) == [path]           # nothing written, nothing built


# -- names ---------------------------------------------------------------------------------------
def test_an_instance_name_with_a_trailing_newline_is_refused(write_scenario, capsys):
    # before: accepted ('$' matches before a trailing newline), then no connection found it
    path = write_scenario(SMALL.replace("[instances.g]", '[instances."g\\n"]'), "nl.toml")
    line = next(i for i, t in enumerate(path.read_text().splitlines(), 1) if "instances." in t
                and "g" in t and "\\n" in t)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert (f"{path}:{line}: instance name 'g\\n' must be an identifier (letters, digits, _)"
            in err)


def test_a_component_name_with_a_newline_is_refused_in_an_ssd(ssd_dir, capsys):
    path = _edit_ssd(ssd_dir, '<ssd:Component name="g"', '<ssd:Component name="g&#10;"')
    assert main(["validate", str(path)]) == 2
    assert "component name 'g\\n' must be an identifier" in capsys.readouterr().err


# -- steps ---------------------------------------------------------------------------------------
def test_an_instance_step_longer_than_the_run_is_warned_about(write_scenario, capsys, tmp_path):
    # before: accepted silently (the instance stepped once, by the run's length)
    path = write_scenario(SMALL.replace("parameters = { k = 0.5 }",
                                        "step = 1000.0\nparameters = { k = 0.5 }"), "long.toml")
    line = next(i for i, t in enumerate(path.read_text().splitlines(), 1) if "1000.0" in t)
    assert main(["validate", str(path)]) == 0
    err = capsys.readouterr().out           # validate lists its warnings with the scenario
    assert (f"warning: {path}:{line}: instance 'a': step 1000.0 s is longer than the run (1.0 s, "
            f"from 0.0 s to 1.0 s): it steps once, by 1.0 s; expected a step of at most the run's "
            f"length") in err
    out = tmp_path / "res"
    assert main(["run", str(path), "--out", str(out), "--no-plots"]) == 0
    meta = json.loads((out / "metadata.json").read_text(encoding="utf-8"))
    assert any("step 1000.0 s is longer than the run" in w for w in meta["warnings"])
    capsys.readouterr()
    # a step of the run's length is not warned about
    assert main(["validate", str(path), "--step", "a=1.0"]) == 0
    assert "longer than the run" not in "".join(capsys.readouterr())


# -- printing ------------------------------------------------------------------------------------
def test_control_characters_in_a_title_and_a_path_are_printed_escaped(write_scenario, tmp_path,
                                                                      capsys):
    # before: printed raw (the terminal cleared, the bell rung, the line overwritten)
    path = write_scenario(SMALL.replace('title = "small"',
                                        'title = "\\u001b[2J\\u0007T\\rx\\u202e"'), "ctl.toml")
    out = tmp_path / "res\x1b[1m"
    assert main(["run", str(path), "--out", str(out), "--no-plots", "--quiet"]) == 0
    printed = capsys.readouterr()
    assert "res\\x1b[1m" in printed.out
    assert main(["inspect", str(out)]) == 0
    printed2 = capsys.readouterr()
    assert "  \\x1b[2J\\x07T\\rx\\u202e  (scenario " in printed2.out
    missing = tmp_path / "no\x1b[2J.toml"
    assert main(["validate", str(missing)]) == 2
    printed3 = capsys.readouterr()
    assert "no\\x1b[2J.toml" in printed3.err
    for p in (printed, printed2, printed3):
        for c in "\x1b\x07\r\u202e":
            assert c not in p.out + p.err


# -- export --------------------------------------------------------------------------------------
def test_export_never_replaces_its_source_and_replaces_a_file_only_with_overwrite(small, tmp_path,
                                                                                  capsys):
    # before: `export S.toml --toml S.toml` overwrote the source; any file was replaced
    source = small.read_bytes()
    assert main(["export", str(small), "--toml", str(small)]) == 2
    assert (f"error: export: {small} is the scenario being exported ({small}); writing it would "
            f"replace the source: choose another file") in capsys.readouterr().err
    assert main(["export", str(small), "--toml", str(small), "--overwrite"]) == 2
    capsys.readouterr()
    assert small.read_bytes() == source
    target = tmp_path / "other.toml"
    target.write_text("# mine\n", encoding="utf-8")
    assert main(["export", str(small), "--toml", str(target)]) == 2
    assert (f"error: export: {target} exists; pass --overwrite to replace it, or choose another "
            f"file") in capsys.readouterr().err
    assert target.read_text(encoding="utf-8") == "# mine\n"
    assert main(["export", str(small), "--toml", str(target), "--overwrite"]) == 0
    assert 'title = "small"' in target.read_text(encoding="utf-8")
    overlay = small.parent / "overlay.toml"
    overlay.write_text('extends = "small.toml"\n[simulation]\nstop = 0.5\n', encoding="utf-8")
    assert main(["export", str(overlay), "--toml", str(small), "--overwrite"]) == 2
    assert (f"error: export: {small} is {small}, a base of the scenario being exported "
            f"({overlay}); writing it would replace the source") in capsys.readouterr().err
    assert small.read_bytes() == source
    archive = tmp_path / "s.ssp"
    assert main(["export", str(small), "--ssp", str(archive)]) == 0
    before = archive.read_bytes()
    assert main(["export", str(archive), "--ssp", str(archive), "--overwrite"]) == 2
    assert "is the scenario being exported" in capsys.readouterr().err
    assert archive.read_bytes() == before


# -- temporary folders ---------------------------------------------------------------------------
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("command", [["run", "--no-plots"], ["validate"],
                                     ["export", "--toml", "x.toml"]])
@pytest.mark.parametrize("kind", ["toml", "ssp"])
def test_no_temporary_folder_is_left_to_the_garbage_collector(small, ssd_dir, tmp_path, command,
                                                              kind):
    # before: "ResourceWarning: Implicitly cleaning up <TemporaryDirectory '/tmp/biplane-cosim-
    # ...'>" (the run's folder for the FMUs, an SSP's extraction folder) under -W error, -X dev
    scenario = small if kind == "toml" else _zip(ssd_dir, tmp_path / "s.ssp")
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    args = [command[0], str(scenario), *command[1:]]
    if command[0] == "run":
        args += ["--out", str(tmp_path / "res")]
    env = dict(os.environ, PYTHONPATH=str(ROOT), TMPDIR=str(tmpdir))
    done = subprocess.run([sys.executable, "-X", "dev", "-W", "error", "-m", "orchestration",
                           *args], capture_output=True, text=True, env=env, cwd=tmp_path,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert "ResourceWarning" not in done.stderr and "Implicitly" not in done.stderr, done.stderr
    assert list(tmpdir.iterdir()) == []
