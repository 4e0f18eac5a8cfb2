"""The README's code runs as written: its Python blocks, the ``examples/`` scripts (short stop
times; as scripts and imported), and its exit-status table against the CLI's real statuses."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _python(args: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))}
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def python_blocks(text: str) -> list[str]:
    """The ```python blocks of a Markdown text, in order."""
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def exit_table(text: str) -> list[tuple[int, list[str]]]:
    """The rows of the exit-status table: (status, the example commands of the row)."""
    start = text.index("| status | when | for example |")
    rows = []
    for line in text[start:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        status, _, examples = (c.strip() for c in line.strip("|").split("|"))
        commands = re.findall(r"`biplane-cosim ([^`]+)`", examples)
        if status.isdigit():
            rows.append((int(status), commands))
    return rows


def test_every_python_block_of_the_readme_runs(tmp_path):
    blocks = python_blocks(README)
    assert len(blocks) >= 2
    check = ('\nassert r.summary.status == "ok", r.summary\n'
             'assert bsc.instances["controller"].model_name == "BiplaneBSC"\n'
             'assert bsc.instances["controller"].step == 0.002\n')
    proc = _python(["-c", "\n".join(blocks) + check], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "[controller: BiplaneBSC instead of BiplaneHC; controller step 0.002 s]" in proc.stdout


@pytest.mark.parametrize("script, extra", [("default_loop", ["--controller", "BiplaneBSC"]),
                                           ("parameter_sweep", [])])
def test_every_example_runs_as_a_script_and_as_a_module(tmp_path, script, extra):
    figure = tmp_path / f"{script}.png"
    proc = _python([str(ROOT / "examples" / f"{script}.py"), "--stop", "0.2", "--out",
                    str(figure), *extra], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "3D RMSE" in proc.stdout and figure.stat().st_size > 0
    # imported from the repository root, without a change of sys.path
    module = tmp_path / "module.png"
    proc = _python(["-m", f"examples.{script}", "--stop", "0.1", "--out", str(module)], ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert module.stat().st_size > 0


def test_the_examples_cover_every_script_in_the_folder():
    scripts = {p.stem for p in (ROOT / "examples").glob("*.py") if p.stem != "__init__"}
    assert scripts == {"default_loop", "parameter_sweep"}


def test_the_exit_status_table_is_what_the_cli_returns(tmp_path):
    rows = exit_table(README)
    assert [s for s, _ in rows] == [0, 1, 2]
    (tmp_path / "notes.txt").write_text("a regular file\n")
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "metadata.json").write_text("{not json")
    for status, commands in rows:
        assert commands, f"no example for exit status {status}"
        for command in commands:
            proc = _python(["-m", "orchestration", *command.split()], tmp_path)
            assert proc.returncode == status, (command, proc.stderr[-2000:])
            if status:
                assert "error" in proc.stderr and "Traceback" not in proc.stderr, command
