"""The Model Exchange plant (``BiplanePlant_me.fmu``): the host integrates it with its own solver.

Built by ``build_fmus(..., fmi=3, model_exchange=True)`` (what ``biplane-cosim build --fmi 3``
asks for) beside the FMI 3.0 co-simulation plant, from this tree. What is checked:

- ``fmpy.validation.validate_fmu`` finds no problem (nor in the Reference FMU VanDerPol, an ME
  FMU, the control), and the model description declares what Model Exchange needs;
- fmpy's own ME simulation (``simulate_fmu(fmi_type='ModelExchange')``, Euler and CVode) runs it
  to the closed form of a constant yaw moment (psi = N t^2 / (2 Izz));
- a fixed-step RK4 host written here over fmpy's FMU3Model (set time, states, inputs; get the
  derivatives; four stages, the operations of ``components.rk4.rk4_step``) gives the
  co-simulation plant's trajectory with the same inputs held over each 1 ms step, every output
  the same bit pattern, with the actuator saturation active and the held sensor noise drawn at
  time events (the host's step from t = k h spans (t + h) - t, as the co-simulation step from
  that communication point does: with h itself the states differ by up to 1e-15 from 9 ms on);
- the refusals: a co-simulation FMU asked for Model Exchange, ``fmi3DoStep`` on a Model Exchange
  instance, an input outside its range at a derivative.

fmusim's CVode runs it in ``tests/hosts/test_fmusim_me.py``.
"""
from __future__ import annotations

import ctypes
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model
from fmpy.validation import validate_fmu

from components.plant import Plant
from fmu3_host import Extracted3, Logger3, run_fmu3, set_parameters3
from fmu_host import input_sequence
from orchestration.build import build_fmus, fmu_path

REPO = Path(__file__).resolve().parents[2]
VAN_DER_POL = REPO.parent / "shared" / "tools" / "reference-fmus" / "3.0" / "VanDerPol.fmu"
H = 1e-3
N_STEPS = 400
N_X = 12


@pytest.fixture(scope="module")
def me_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("me")
    paths = build_fmus(out, ["BiplanePlant"], fmi=3, model_exchange=True)
    assert [p.name for p in paths] == ["BiplanePlant_fmi3.fmu", "BiplanePlant_me.fmu"]
    return out


@pytest.fixture(scope="module")
def me_fmu(me_dir) -> Path:
    return fmu_path("BiplanePlant", me_dir, fmi=3, model_exchange=True)


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


class MEHost:
    """One Model Exchange instance through fmpy's FMU3Model, and the calls of a host's solver."""

    def __init__(self, path: Path, logger: Logger3, name: str = "me"):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.ex = Extracted3(path, extract(str(path)), self.md, self.vr)
        self.fmu = FMU3Model(guid=self.md.guid, unzipDirectory=self.ex.directory,
                             modelIdentifier=self.md.modelExchange.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(loggingOn=True, logMessage=logger.callback)
        self.x = (ctypes.c_double * N_X)()
        self.dx = (ctypes.c_double * N_X)()
        self.next_event: float | None = None

    def start(self, params: dict, u0) -> list[float]:
        set_parameters3(self.fmu, self.ex, params)
        self.fmu.setFloat64(self.inputs(), list(u0))
        self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()
        self.event()
        self.fmu.getContinuousStates(self.x, N_X)
        return list(self.x)

    def inputs(self) -> list[int]:
        return [self.vr[n] for n in self.ex.names("input")]

    def event(self) -> None:
        """Event mode (the FMU is in it after initialisation), then continuous-time mode."""
        need, terminate, _, _, defined, next_time = self.fmu.updateDiscreteStates()
        assert not need and not terminate
        self.next_event = next_time if defined else None
        self.fmu.enterContinuousTimeMode()

    def f(self, t: float, x: list[float]) -> list[float]:
        self.fmu.setTime(t)
        self.fmu.setContinuousStates((ctypes.c_double * N_X)(*x), N_X)
        self.fmu.getContinuousStateDerivatives(self.dx, N_X)
        return list(self.dx)

    def at(self, t: float, x: list[float]) -> None:
        """The solver's accepted point: time, states, completed step, time event if due."""
        self.fmu.setTime(t)
        self.fmu.setContinuousStates((ctypes.c_double * N_X)(*x), N_X)
        enter, terminate = self.fmu.completedIntegratorStep()
        assert not enter and not terminate
        if self.next_event is not None and t >= self.next_event - 1e-9:
            self.fmu.enterEventMode()
            self.event()


def rk4(f, t: float, x: list[float], h: float) -> list[float]:
    """The host's classical RK4 step (as ``components.rk4.rk4_step`` writes it)."""
    hh = 0.5 * h
    k1 = f(t, x)
    k2 = f(t + hh, [a + hh * b for a, b in zip(x, k1)])
    k3 = f(t + hh, [a + hh * b for a, b in zip(x, k2)])
    k4 = f(t + h, [a + h * b for a, b in zip(x, k3)])
    h6 = h / 6.0
    return [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]


def run_me_rk4(path: Path, logger: Logger3, u: np.ndarray, params: dict) -> np.ndarray:
    """The outputs at each step's start (inputs ``u[k]`` held over step k) and after the last."""
    host = MEHost(path, logger)
    fmu = host.fmu
    try:
        ins = host.inputs()
        outs = [host.vr[n] for n in host.ex.names("output")]
        x = host.start(params, u[0])
        ys = []
        for k in range(len(u) - 1):
            # the co-simulation FMU steps from t = k H (the master's communication point) to
            # t + H, and its RK4 step spans (t + H) - t: in floating point not always H
            t = k * H
            t_end = t + H
            fmu.setFloat64(ins, list(u[k]))
            ys.append(fmu.getFloat64(outs))
            x = rk4(host.f, t, x, t_end - t)
            host.at(t_end, x)
        fmu.setFloat64(ins, list(u[-1]))
        ys.append(fmu.getFloat64(outs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return np.array(ys, dtype=float)


def plant_inputs() -> np.ndarray:
    """The FMU tests' excitation, with the thrust and the roll moment beyond their limits."""
    u = input_sequence(Plant, N_STEPS)
    u[100:150, 1] = 20.0         # L above torque_max 9 N m
    u[200:220, 0] = 300.0        # T above thrust_max 264.6 N
    u[300:320, 0] = -5.0         # T below thrust_min 0
    return u


def test_model_description_declares_model_exchange(me_dir, me_fmu):
    assert validate_fmu(str(me_fmu)) == []
    assert validate_fmu(str(VAN_DER_POL)) == []          # the control
    md = read_model_description(str(me_fmu))
    assert md.modelExchange.modelIdentifier == "BiplanePlant" and md.coSimulation is None
    states = [v for v in md.modelVariables if v.name.startswith("state[")]
    derivatives = [d.variable for d in md.derivatives]
    assert [d.name for d in derivatives] == [f"der({s.name})" for s in states]
    assert [d.derivative for d in derivatives] == states
    assert {u.variable for u in md.initialUnknowns} >= set(derivatives)
    cs = read_model_description(str(fmu_path("BiplanePlant", me_dir, fmi=3)))
    assert md.guid != cs.guid                        # a token of its own
    with zipfile.ZipFile(me_fmu) as zf:
        root = ElementTree.fromstring(zf.read("modelDescription.xml"))
    attrs = root.find("ModelExchange").attrib
    assert (attrs["canGetAndSetFMUState"], attrs["needsExecutionTool"]) == ("true", "false")


@pytest.mark.parametrize("solver", ["Euler", "CVode"])
def test_fmpy_simulates_it_to_the_closed_form(me_fmu, solver):
    moment = 0.5                                   # a yaw moment N: the thrust stays vertical
    result = simulate_fmu(str(me_fmu), fmi_type="ModelExchange", solver=solver, stop_time=1.0,
                          step_size=H, output_interval=0.01, relative_tolerance=1e-10,
                          start_values={"cmd[1]": 12.0 * 9.8, "cmd[4]": moment},
                          output=["state[5]", "state[6]", "state[7]"])
    b9 = 1.0 / 3.617                               # 1 / Izz at Ixz = 0
    t = result["time"]
    assert t[-1] == pytest.approx(1.0)
    # r' = b9 N exactly (p = q = 0), so psi = b9 N t^2 / 2; fmpy's Euler steps by the output
    # interval h, and its psi_n = b9 N h^2 n (n - 1) / 2 = b9 N (t^2 - h t) / 2
    h = 0.01
    exact = 0.5 * b9 * moment * (t ** 2 - (h * t if solver == "Euler" else 0.0))
    assert np.max(np.abs(result["state[5]"] - exact)) < {"Euler": 1e-12, "CVode": 1e-8}[solver]
    assert np.max(np.abs(result["state[6]"] - b9 * moment * t)) < 1e-8
    assert np.max(np.abs(result["state[7]"])) == 0.0        # T = m g: hovering


@pytest.mark.parametrize("noise", [False, True], ids=["clean", "sensor-noise"])
def test_host_rk4_gives_the_co_simulation_trajectory_to_the_bit(me_dir, me_fmu, noise):
    u = plant_inputs()
    params = {"initial_attitude[1]": 0.1, "initial_position[3]": -2.0}
    if noise:
        params.update({"noise_angle": 0.01, "noise_position": 0.02, "noise_period": 0.005,
                       "noise_seed": 3})
    logger = Logger3()
    y_me = run_me_rk4(me_fmu, logger, u, params)
    y_cs = run_fmu3(Extracted3.of(me_dir, "BiplanePlant"), Logger3(), u, H, params)
    assert logger.errors() == []
    assert y_me.shape == y_cs.shape == (N_STEPS + 1, 6 + 12 + 4 + 6)
    applied = y_cs[:, 18:22]
    assert applied[120, 1] == 9.0 and applied[210, 0] == 264.6 and applied[310, 0] == 0.0
    assert np.abs(y_cs[-1, 6:18]).max() > 0.1             # it moved
    meas_noise = y_cs[:, 0] - y_cs[:, 6]
    assert (np.count_nonzero(np.diff(meas_noise)) > 50) == noise
    assert np.array_equal(bits(y_me), bits(y_cs))


def test_derivative_variables_and_refusals(me_dir, me_fmu):
    logger = Logger3()
    host = MEHost(me_fmu, logger)
    fmu = host.fmu
    try:
        host.start({}, plant_inputs()[0])
        x = [0.1 * k for k in range(N_X)]
        dx = host.f(0.0, x)
        ders = [host.vr[f"der(state[{k + 1}])"] for k in range(N_X)]
        assert fmu.getFloat64([host.vr["time"], *ders]) == [0.0, *dx]
        assert fmu.getFloat64([host.vr["state[5]"]]) == [x[4]]
        assert fmu.getNumberOfContinuousStates() == N_X
        with pytest.raises(FMICallException):
            fmu.fmi3DoStep(fmu.component, 0.0, H, True, None, None, None, None)
        assert any("fmi3DoStep refused: the instance was made by fmi3InstantiateModelExchange"
                   in m for m in logger.errors())
        fmu.setFloat64([host.vr["mass"]], [-1.0])
        with pytest.raises(FMICallException):
            fmu.getContinuousStateDerivatives(host.dx, N_X)
        assert any("fmi3GetContinuousStateDerivatives refused" in m and "mass" in m
                   for m in logger.errors())
    finally:
        fmu.freeInstance()
    cs = fmu_path("BiplanePlant", me_dir, fmi=3)
    md = read_model_description(str(cs))
    other = FMU3Model(guid=md.guid, unzipDirectory=extract(str(cs)),
                      modelIdentifier="BiplanePlant", instanceName="cs")
    logger = Logger3()
    with pytest.raises(Exception, match="Failed to instantiate FMU"):   # fmpy's: NULL
        other.instantiate(loggingOn=True, logMessage=logger.callback)
    assert any("not built for Model Exchange" in r.message for r in logger.records)
