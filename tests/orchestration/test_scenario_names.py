"""Every command resolves a scenario argument the same way: a path, or a shipped scenario's
name, and a name that is neither gets the nearest shipped ones."""
from __future__ import annotations

import pytest

from orchestration.cli import main
from orchestration.project import SCENARIO_DIR, find_scenario


def test_names_paths_and_subfolders_resolve():
    assert find_scenario("default") == SCENARIO_DIR / "default.toml"
    assert find_scenario("default.toml") == SCENARIO_DIR / "default.toml"
    assert find_scenario("paper/bsc_do") == SCENARIO_DIR / "paper" / "bsc_do.toml"
    assert find_scenario(str(SCENARIO_DIR / "mass_change_ahc.toml")).is_file()


@pytest.mark.parametrize("command", [["validate"], ["run", "--no-plots"],
                                     ["export", "--toml", "x.toml"],
                                     ["sweep", "--vary", "wind.mean_speed=1"]])
def test_a_misspelt_name_gets_did_you_mean_in_every_command(command, tmp_path, monkeypatch,
                                                            capsys):
    monkeypatch.chdir(tmp_path)
    assert main([command[0], "defualt", *command[1:]]) == 2
    err = capsys.readouterr().err
    assert "scenario 'defualt' not found: it is neither a file nor a shipped scenario; did " \
           "you mean 'default'?" in err
    assert list(tmp_path.iterdir()) == []      # nothing written, nothing built


def test_a_shipped_name_works_in_every_command(tmp_path, capsys):
    # in-process: whether the FMUs are built yet in fmus/build is not what this test is about
    assert main(["validate", "mass_change_ahc", "--backend", "inprocess"]) == 0
    assert main(["export", "paper/bsc_do", "--toml", str(tmp_path / "b.toml")]) == 0
    assert (tmp_path / "b.toml").is_file()
    assert main(["inspect", "paper/bsc_do"]) == 0
    assert 'fmu = "BiplaneBSC"' in capsys.readouterr().out
