"""Per-run metrics on synthetic recorded signals with known answers (column wiring included)."""
import math

import numpy as np
import pytest

from components.trajectory import Trajectory
from orchestration.cosim.results import Results
from orchestration.metrics import run as analysis
from orchestration.metrics.aggregate import add_derived, aggregate, metrics_markdown
from orchestration.paper import manifest


def synthetic_run(stop=100.0, dx=0.003, dy=-0.004, dz=0.002, mass_change=True):
    """The paper trajectory tracked with constant offsets (x, y, z differ), a 5 cm x overshoot
    after the first x leg, an ESO with known errors and a DO estimating 80 % of d."""
    t = np.round(np.arange(0.0, stop + 1e-9, 0.01), 10)
    traj = Trajectory()
    out = np.array([traj.output(x) for x in t])
    pos, yaw = out[:, 0:3], out[:, 9]
    state = np.zeros((t.size, 12))
    bump = 0.05 * np.exp(-((t - 37.0) / 1.0) ** 2)          # beyond x = 20 m at 37 s
    state[:, 8] = pos[:, 0] + dx + bump
    state[:, 10] = pos[:, 1] + dy
    state[:, 6] = pos[:, 2] + dz
    state[:, 4] = yaw
    state[:, 0] = np.radians(1.0) * np.sin(t)                # phi
    att = np.column_stack([state[:, 0] - np.radians(0.01), np.zeros_like(t), yaw])
    zeta1 = state[:, [0, 2, 4, 6, 8, 10]] + [0, 0, 0, 1e-4, 2e-4, 3e-4]
    zeta2 = state[:, [1, 3, 5, 7, 9, 11]]
    dist = np.column_stack([0.1 * np.sin(0.5 * t + k) for k in range(6)])
    dhat = 0.8 * dist
    cmd = np.tile([117.6, 0.0, 0.0, 0.0], (t.size, 1))
    cmd[:10, 0] = 264.6                                      # 10 samples at the thrust limit
    sig = {}
    for name, arr in (("plant.state", state), ("trajectory.pos", pos), ("controller.att_des", att),
                      ("estimator.zeta1", zeta1), ("estimator.zeta2", zeta2),
                      ("estimator.dhat", dhat), ("plant.disturbance", dist),
                      ("controller.cmd", cmd), ("plant.applied", cmd)):
        for j in range(arr.shape[1]):
            sig[f"{name}[{j + 1}]"] = arr[:, j]
    sig["trajectory.yaw[1]"] = yaw
    meta = {"instances": {"trajectory": {"parameters": {}}, "plant": {"parameters": {}}},
            "timetables": []}
    m_true = np.full_like(t, 12.0)
    if mass_change:
        meta["timetables"] = [{"target": "plant.mass", "times": [0.0, 50.0, 80.0],
                               "values": [18.0, 12.0, 18.0], "interpolation": "hold"}]
        m_true = np.where((t >= 50.0) & (t < 80.0), 12.0, 18.0)
    sig["plant.mass"] = m_true
    sig["controller.lambda_hat"] = 1.0 / (m_true * 1.02)     # 2 % over the true mass
    return Results(time=t, signals=sig, metadata=meta)


def test_run_metrics_recover_the_known_errors():
    m = analysis.run_metrics(synthetic_run())
    assert m["rmse"]["y"] == pytest.approx(0.004, rel=1e-9)
    assert m["rmse"]["z"] == pytest.approx(0.002, rel=1e-9)
    assert m["rmse"]["x"] > 0.003 and m["max_abs_error"]["x"] == pytest.approx(0.053, abs=1e-4)
    legs = {(g["axis"], g["t0"]): g for g in m["legs"]}
    # the x overshoot: 3 mm offset + the 5 cm bump at 37 s, in the window of the first x leg
    assert legs[("x", 15.0)]["overshoot_m"] == pytest.approx(0.053, abs=1e-4)
    # the climb to z = -10 (NED): a +2 mm offset is below the target in altitude, no overshoot
    assert legs[("z", 0.0)]["overshoot_m"] == 0.0
    # y offset -4 mm inside the 10 mm band: settled at arrival
    assert legs[("y", 45.0)]["settling_time_s"] == 0.0
    assert m["leg_summary"]["x"]["overshoot_max_m"] == pytest.approx(0.053, abs=1e-4)
    assert m["attitude_rmse_deg"]["phi"] == pytest.approx(0.01, rel=1e-6)
    assert m["attitude_rmse_deg"]["psi"] == pytest.approx(0.0, abs=1e-9)
    assert m["max_tilt_deg"] == pytest.approx(1.0, rel=1e-3)
    assert m["saturation_fraction"] == pytest.approx(10 / 10001)
    obs = m["observer"]
    assert obs["zeta1"]["x"] == pytest.approx(2e-4) and obs["zeta1"]["y"] == pytest.approx(3e-4)
    assert obs["zeta1"]["z"] == pytest.approx(1e-4) and obs["zeta2"]["x"] == 0.0
    assert obs["dhat"]["x"]["ratio"] == pytest.approx(0.2, rel=1e-9)
    # the mass change
    assert m["mass_changes"] == [50.0, 80.0]
    assert m["steady_state_max_abs"]["y"] == pytest.approx(0.004, rel=1e-9)
    assert m["steady_state_max_abs"]["z"] == pytest.approx(0.002, rel=1e-9)
    est = m["mass_estimate"]
    assert [e["mass"] for e in est] == [18.0, 12.0, 18.0]
    assert all(e["error_pct"] == pytest.approx(2.0) for e in est)
    assert all(e["settling_time_s"] == 0.0 for e in est)    # within 5 % throughout


def test_no_mass_table_no_mass_metrics_and_aggregation_over_seeds():
    runs = {"a": [analysis.flatten(analysis.run_metrics(synthetic_run(mass_change=False, dy=dy)))
                  for dy in (0.002, 0.004)]}
    assert "steady_state_max_abs.y" not in runs["a"][0]
    agg = aggregate({r: [add_derived(s) for s in v] for r, v in runs.items()})
    st = agg["a"]["rmse.y"]
    assert st["mean"] == pytest.approx(0.003) and st["std"] == pytest.approx(0.002 / math.sqrt(2))
    assert st["values"] == pytest.approx([0.002, 0.004])
    legs = analysis.run_metrics(synthetic_run(mass_change=False))["legs"]
    text = metrics_markdown(agg, {"a": "run A"}, 2, legs)
    assert "| run A | " in text and "| 3 ± 1.4 | 2 ± 0 |" in text        # RMSE y in mm
    # the per-leg table: the first x leg (0 -> 20 m over 15-35 s) overshoots by 53 mm and
    # settles (inside 10 mm) once the bump at 37 s has decayed
    assert "x 0->20 m (15-35 s)" in text
    row = next(ln for ln in text.splitlines() if ln.startswith("| run A |") and " / " in ln)
    cells = [c.strip() for c in row.split("|")[2:-1]]
    assert cells[0] == "0 / 0"                              # the climb: no overshoot, settled
    over, settle = cells[1].split(" / ")
    assert float(over) == pytest.approx(53.0, abs=0.1) and 2.0 < float(settle) < 4.0


def test_the_shipped_manifest_and_its_scenarios():
    man = manifest.load_manifest()
    assert set(man.runs) == {"bsc_do", "bsc", "itsmc_do", "itsmc", "hc_do", "absc_do",
                             "ahc_do", "absc", "ahc"}
    assert [f.id for f in man.figures][:7] == [f"fig{n}" for n in range(4, 11)]
    from orchestration import load_scenario
    for name, spec in man.runs.items():
        sc = load_scenario(spec.scenario, backend="inprocess")
        assert sc.simulation.stop == 180.0 and sc.simulation.base_step == 0.001
        assert not sc.warnings, name
        ctrl = sc.instances["controller"].model_name
        assert ctrl == "Biplane" + name.split("_")[0].upper()
        assert sc.instances["estimator"].parameters["do_enabled"] is name.endswith("_do")
        assert sc.instances["wind"].parameters["intensity"] == "light"
        tables = {f"{t.target}.{t.variable}": t.values for t in sc.timetables}
        if name.startswith(("absc", "ahc")):
            assert tables == {"plant.mass": (18.0, 12.0, 18.0)}
        else:
            assert tables == {} and sc.instances["plant"].parameters["mass"] == 12.0


def test_manifest_problems_are_all_reported(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text('[runs.a]\nscenario = "missing.toml"\nlabl = "A"\n'
                 '[[figure]]\nid = "f"\nruns = ["a", "b"]\npanels = ["x", "speed"]\n'
                 'marks = "gusts"\n')
    with pytest.raises(manifest.ManifestError) as e:
        manifest.load_manifest(p)
    text = str(e.value)
    for part in ("missing.toml", "labl", "unknown run 'b'", "unknown panel 'speed'",
                 "marks = 'gusts'"):
        assert part in text, part


def test_legs_the_run_stopped_in_are_n_a_not_zero():
    # stopped at 60 s: the y leg (45-65 s) has not arrived; z and x have
    m = analysis.run_metrics(synthetic_run(stop=60.0, mass_change=False))
    y_legs = [g for g in m["legs"] if g["axis"] == "y"]
    assert len(y_legs) == 1 and y_legs[0]["t_end"] == 60.0
    assert math.isnan(y_legs[0]["overshoot_m"]) and math.isnan(y_legs[0]["settling_time_s"])
    y = m["leg_summary"]["y"]
    assert math.isnan(y["overshoot_max_m"]) and math.isnan(y["settling_mean_s"])
    assert y["unsettled_legs"] == 0.0 and math.isfinite(y["lag_mean_s"])
    assert m["leg_summary"]["x"]["overshoot_max_m"] == pytest.approx(0.053, abs=1e-4)
    flat = analysis.flatten(m)
    assert math.isnan(flat["leg_summary.y.overshoot_max_m"])
