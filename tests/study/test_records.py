"""A damaged line of a study's record (``runs.jsonl``) is reported with its file, line and what
is wrong, moved byte for byte to ``runs.rejected.jsonl``, and only its run is done again; no
damage gives an internal error. Real studies (short in-process flights), real files."""
from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

from orchestration.cli import main as cli_main
from orchestration.study.table import RunTable, read_records

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "orchestration" / "scenarios" / "default.toml"


def study_args(out: Path) -> list[str]:
    return ["sweep", str(DEFAULT), "--vary", "estimator.L_position=4,5,6", "--stop", "0.2",
            "--backend", "inprocess", "--workers", "1", "--out", str(out), "--quiet"]


@pytest.fixture(scope="module")
def done(tmp_path_factory) -> Path:
    """A finished study of three runs."""
    out = tmp_path_factory.mktemp("records") / "study"
    assert cli_main(study_args(out)) == 0
    assert len((out / "runs.jsonl").read_bytes().splitlines()) == 3
    return out


def _edit(field: str, value):
    def change(line: bytes) -> bytes:
        rec = json.loads(line)
        rec[field] = value
        return json.dumps(rec).encode()
    return change


DAMAGES = {
    "garbage": (lambda line: b"this is not a record", "not valid JSON (Expecting value"),
    "not-utf8": (lambda line: line.replace(b'"status"', b'"st\xffatus"'),
                 "not UTF-8 text (byte 0xff at column"),
    "list-key": (lambda line: _edit("key", ["a", "b"])(line),
                 "its 'key' is a list [\"a\", \"b\"], not a string"),
    "string-metrics": (_edit("metrics", "fast"), "its 'metrics' is a str \"fast\", not an object"),
    "string-metric": (lambda line: _edit("metrics", {**json.loads(line)["metrics"],
                                                      "rmse.x": "1"})(line),
                      "its 'metrics' entry 'rmse.x' is a str \"1\", not a number or null"),
    "json-array": (lambda line: b"[1, 2, 3]", "it is a JSON list, not an object"),
    "no-key": (lambda line: b'{"status": "ok"}', "it has no 'key'"),
    "point-list": (_edit("point", [1]), "its 'point' is a list [1], not an object"),
    "seed-text": (_edit("seed", "3"), "its 'seed' is a str \"3\", not an integer or null"),
    "nan-literal": (lambda line: line.replace(b'"stop": 0.2', b'"stop": NaN'),
                    "not valid JSON (the literal NaN, which a record never holds"),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_line_is_reported_kept_aside_and_only_its_run_redone(done, tmp_path, capsys,
                                                                        damage):
    out = tmp_path / "study"
    shutil.copytree(done, out)
    rec = out / "runs.jsonl"
    lines = rec.read_bytes().splitlines()
    change, why = DAMAGES[damage]
    bad = change(lines[1])
    assert bad != lines[1]
    rec.write_bytes(lines[0] + b"\n" + bad + b"\n" + lines[2] + b"\n")
    capsys.readouterr()
    assert cli_main(study_args(out)) == 0                      # no internal error
    err = capsys.readouterr().err
    assert f"warning: {rec}: line 2 is not the record of a run: {why}" in err, err
    assert f"moved to {out / 'runs.rejected.jsonl'}, and its run will be done again" in err
    assert (out / "runs.rejected.jsonl").read_bytes() == bad + b"\n"   # byte for byte
    now = rec.read_bytes().splitlines()
    assert now[:2] == [lines[0], lines[2]]                      # the intact lines untouched
    assert len(now) == 3                                        # one run done again, only one
    assert json.loads(now[2])["key"] == json.loads(lines[1])["key"]
    with open(out / "runs.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == 3
    # a second start finds nothing wrong and runs nothing
    assert cli_main(study_args(out)) == 0
    assert "warning" not in capsys.readouterr().err
    assert rec.read_bytes().splitlines() == now


def test_a_line_cut_short_by_a_kill_says_so(done, tmp_path):
    out = tmp_path / "study"
    shutil.copytree(done, out)
    rec = out / "runs.jsonl"
    lines = rec.read_bytes().splitlines()
    rec.write_bytes(lines[0] + b"\n" + lines[1][:40])
    table = RunTable(out)
    [problem] = table.problems
    assert problem.startswith(f"{rec}: line 2 is not the record of a run: not valid JSON (")
    assert "(the last line, without a line break: cut short by a kill?)" in problem
    assert list(table.records) == [json.loads(lines[0])["key"]]
    assert rec.read_bytes() == lines[0] + b"\n"
    assert (out / "runs.rejected.jsonl").read_bytes() == lines[1][:40] + b"\n"


def test_reading_the_records_of_a_damaged_study_is_no_internal_error(done, tmp_path):
    out = tmp_path / "study"
    shutil.copytree(done, out)
    rec = out / "runs.jsonl"
    lines = rec.read_bytes().splitlines()
    rec.write_bytes(b"\n".join([b"\xfe\xff", lines[0], _edit("metrics", "x")(lines[1]),
                                _edit("key", {"a": 1})(lines[2])]) + b"\n")
    records = read_records(out)
    assert [r["key"] for r in records] == [json.loads(lines[0])["key"]]
    assert len((out / "runs.rejected.jsonl").read_bytes().splitlines()) == 3
