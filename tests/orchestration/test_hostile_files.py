"""Hostile but readable scenario files and command lines: each gets a clear message naming the
file (or the value), or is read exactly; never an internal error, never a file lost.

Real files through the real command line (``orchestration.cli.main``) and the test FMUs; the
SSPs are exported from a small TOML scenario by ``export`` itself. docs/reliability.md lists each
case with its test.
"""
from __future__ import annotations

import json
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
