"""How well a run flew: ``run`` prints it, ``metadata.json`` keeps it, ``inspect`` shows it and
``Results.metrics`` gives it, for real runs of the project's FMUs; every number is checked
against numpy on the columns of ``results.csv`` (read with the csv module, not the project's
reader), and the time at the limits against a hand-made case."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from orchestration import read_results, simulate
from orchestration.api import load_scenario
from orchestration.cli import main
from orchestration.cosim.results import Results
from orchestration.metrics import definitions
from orchestration.metrics.flight import flight_metrics, format_flight_metrics
from orchestration.project import SCENARIO_DIR

DEFAULT = SCENARIO_DIR / "default.toml"


def csv_columns(folder: Path) -> dict[str, np.ndarray]:
    with open(folder / "results.csv", newline="") as f:
        rows = list(csv.reader(f))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, j] for j, name in enumerate(rows[0])}


def expected_metrics(c: dict[str, np.ndarray], plant: str = "plant", limit_l: float = 9.0
                     ) -> dict[str, float]:
    """The metrics computed here from the CSV's columns, without the project's functions."""
    ex = c[f"{plant}.state[9]"] - c["trajectory.pos[1]"]
    ey = c[f"{plant}.state[11]"] - c["trajectory.pos[2]"]
    ez = c[f"{plant}.state[7]"] - c["trajectory.pos[3]"]
    out = {"rmse.3d": math.sqrt(np.mean(ex ** 2 + ey ** 2 + ez ** 2))}
    for axis, e in (("x", ex), ("y", ey), ("z", ez)):
        out[f"rmse.{axis}"] = math.sqrt(np.mean(e ** 2))
        out[f"max.{axis}"] = np.abs(e).max()
    for i, angle in enumerate(("phi", "theta", "psi")):
        d = c[f"{plant}.state[{2 * i + 1}]"] - c[f"controller.att_des[{i + 1}]"]
        d = np.angle(np.exp(1j * d))                    # wrapped to (-pi, pi]
        out[f"att.{angle}"] = math.degrees(math.sqrt(np.mean(d ** 2)))
    # the plant clips a command to its limit exactly: at the limit is equal to it
    thrust, roll = c[f"{plant}.applied[1]"], np.abs(c[f"{plant}.applied[2]"])
    out["at.T"] = np.mean((thrust <= 0.0) | (thrust >= 264.6))
    out["at.L"] = np.mean(roll >= limit_l)
    return out


def check(m: dict, e: dict[str, float]) -> None:
    assert m["rmse"]["3d"] == pytest.approx(e["rmse.3d"], rel=1e-12)
    for axis in "xyz":
        assert m["rmse"][axis] == pytest.approx(e[f"rmse.{axis}"], rel=1e-12)
        assert m["max_abs_error"][axis] == pytest.approx(e[f"max.{axis}"], rel=1e-12)
    for angle in ("phi", "theta", "psi"):
        assert m["attitude_rmse_deg"][angle] == pytest.approx(e[f"att.{angle}"], rel=1e-9)
    assert m["limit_share"]["T"] == pytest.approx(e["at.T"], abs=1e-12)
    assert m["limit_share"]["L"] == pytest.approx(e["at.L"], abs=1e-12)


def test_run_prints_stores_and_inspect_shows_how_it_flew(tmp_path, capsys):
    out = tmp_path / "run"
    # a roll-moment limit of 4 N m: L sits at it for part of the flight (66 %)
    assert main(["run", "default", "--stop", "6", "--out", str(out), "--quiet", "--no-plots",
                 "--set", "plant.torque_max[1]=4"]) == 0
    printed = capsys.readouterr().out
    c = csv_columns(out)
    e = expected_metrics(c, limit_l=4.0)
    meta = json.loads((out / "metadata.json").read_text())
    m = meta["metrics"]
    check(m, e)
    assert 0.05 < e["at.L"] < 0.95 and m["limit_share"]["M"] == 0.0     # L saturates, M not
    assert m["samples"] == 601 and m["to_s"] == 6.0 and m["limits_of"] == "plant.applied"
    # printed with the units in the names, mm, mdeg and %
    lines = printed.splitlines()
    head = lines.index(next(ln for ln in lines if ln.startswith("How it flew")))
    shown = {ln.split("(")[0].strip(): ln.rsplit(")", 1)[1].split(", ") for ln in lines[head + 1:]}
    assert float(shown["3D RMSE"][0]) == pytest.approx(1e3 * e["rmse.3d"], rel=1e-3)
    assert [float(v) for v in shown["max error x, y, z"]] == pytest.approx(
        [1e3 * e["max.x"], 1e3 * e["max.y"], 1e3 * e["max.z"]], rel=1e-3)
    assert float(shown["attitude RMSE phi, theta, psi"][0]) == pytest.approx(
        1e3 * e["att.phi"], rel=1e-3)
    assert float(shown["time at the limit T, L, M, N"][1]) == pytest.approx(
        100 * e["at.L"], rel=1e-3)
    assert "(mm)" in lines[head + 1] and "(mdeg)" in printed and "(%)" in printed
    # inspect shows the same lines; the API reads the same numbers back
    assert main(["inspect", str(out)]) == 0
    assert "\n".join(lines[head:head + 6]) in capsys.readouterr().out
    assert read_results(out).metrics == m


def test_results_metrics_in_memory_find_the_plant_by_its_model(tmp_path):
    # the plant renamed: its role comes from the model registry, not from the name
    text = DEFAULT.read_text().replace("plant.", "vehicle.").replace("[instances.plant]",
                                                                      "[instances.vehicle]")
    path = tmp_path / "renamed.toml"
    path.write_text(text)
    res = simulate(load_scenario(path, backend="inprocess"), stop=2.0, out_dir=tmp_path / "r")
    m = res.metrics
    assert m is not None and "vehicle.state[9]" in res
    check(m, expected_metrics(csv_columns(tmp_path / "r"), plant="vehicle"))
    assert json.loads((tmp_path / "r" / "metadata.json").read_text())["metrics"] == \
        json.loads(json.dumps(m))


def test_no_reference_no_metrics(tmp_path, capsys):
    res = simulate(load_scenario(DEFAULT, backend="inprocess"), stop=0.05)
    assert res.metrics is not None
    plant_only = Results(time=res.time, signals={k: v for k, v in res.signals.items()
                                                 if k.startswith("plant.")},
                         metadata=res.metadata)
    assert flight_metrics(plant_only) is None and format_flight_metrics(None) == []


def test_time_at_the_limits_of_a_hand_made_case():
    # 10 samples: T at its upper limit in 3, L at -9 in 2 and beyond +9 (a command) in 1,
    # M at +9 in the same samples as T, N never
    v = np.zeros((10, 4))
    v[:, 0] = 117.6
    v[[0, 1, 2], 0] = 264.6
    v[[3, 4], 1] = -9.0
    v[5, 1] = 10.0
    v[[0, 1, 2], 2] = 9.0
    v[6, 3] = 8.99                      # near, not at
    lower, upper = [0.0, -9.0, -9.0, -9.0], [264.6, 9.0, 9.0, 9.0]
    assert definitions.limit_shares(v, lower, upper) == pytest.approx([0.3, 0.3, 0.3, 0.0])
    assert definitions.limit_fraction(v, lower, upper) == pytest.approx(0.6)
    # the same through a run's results: instances named freely, limits from the plant's
    # parameters (L limited to 5 N m: the -9 and 10 count, and a 5 too)
    v[7, 1] = 5.0
    t = np.arange(10) * 0.1
    sig = {f"quad.state[{j + 1}]": np.zeros(10) for j in range(12)}
    sig.update({f"ref.pos[{j + 1}]": np.zeros(10) for j in range(3)})
    sig.update({f"quad.applied[{j + 1}]": v[:, j] for j in range(4)})
    sig["quad.state[9]"] = np.array([0.0, 0.3, -0.4, 0, 0, 0, 0, 0, 0, 0])
    meta = {"instances": {"quad": {"model": "BiplanePlant",
                                   "parameters": {"torque_max[1]": 5.0}},
                          "ref": {"model": "BiplaneTrajectory"}}}
    m = flight_metrics(Results(time=t, signals=sig, metadata=meta))
    assert m["limit_share"] == pytest.approx({"T": 0.3, "L": 0.4, "M": 0.3, "N": 0.0})
    assert m["rmse"]["x"] == pytest.approx(math.sqrt(0.25 / 10))
    assert m["max_abs_error"]["x"] == pytest.approx(0.4) and "attitude_rmse_deg" not in m
