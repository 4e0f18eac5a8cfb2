"""RK4 and the zero-order-hold stepper (components/stepping.py): order, ZOH, sampling, state."""
from __future__ import annotations

import math
import pickle
from dataclasses import dataclass

import numpy as np
import pytest

from components.block import Block, Signal
from components.catalog import MODELS, block_class
from components.parameters import param, with_overrides
from components.plant import Plant, PlantParams
from components.stepping import BlockStepper, rk4_step


@dataclass(frozen=True)
class DecayParams:
    rate: float = param(1.0, "1/s", "decay rate a of x' = -a x", gt=0.0)
    max_step: float = param(0.1, "s", "internal step", gt=0.0)


class Decay(Block):
    """x' = -a x, y = x."""

    model_name = "Decay"
    Params = DecayParams
    outputs = (Signal("x", 1, "1", "state"),)
    state_names = ("x",)

    def setup(self):
        self.max_step = self.p.max_step
        self.calls = 0

    def initial_state(self):
        return [1.0]

    def derivatives(self, t, x, u):
        self.calls += 1
        return [-self.p.rate * x[0]]

    def output(self, t, x, u):
        return [x[0]]


@dataclass(frozen=True)
class NoParams:
    max_step: float = param(0.01, "s", "internal step", gt=0.0)


class Integrator(Block):
    """x1' = u, x2' = t; y = (x1, x2, u): records the inputs and times its derivatives see."""

    model_name = "Integrator"
    Params = NoParams
    inputs = (Signal("u", 1, "1", "input"),)
    outputs = (Signal("y", 3, "1", "x1, x2, u"),)
    state_names = ("x1", "x2")

    def setup(self):
        self.max_step = self.p.max_step
        self.seen_u: list[float] = []
        self.seen_t: list[float] = []

    def derivatives(self, t, x, u):
        self.seen_u.append(u[0])
        self.seen_t.append(t)
        return [u[0], t]

    def output(self, t, x, u):
        return [x[0], x[1], u[0]]


class Clocked(Block):
    """clock' = 1 and a counter incremented by each sample; records every sample it takes."""

    model_name = "Clocked"
    Params = NoParams
    outputs = (Signal("y", 2, "1", "clock, count"),)
    state_names = ("clock", "count")

    def __init__(self, period, params=None):
        self.sample_period = period
        super().__init__(params)

    def setup(self):
        self.max_step = self.p.max_step
        self.samples: list[tuple[int, float, float]] = []

    def derivatives(self, t, x, u):
        return [1.0, 0.0]

    def output(self, t, x, u):
        return list(x)

    def sample(self, k, t, x):
        self.samples.append((k, t, x[0]))
        return [x[0], x[1] + 1.0]


# -- RK4 -------------------------------------------------------------------------------------------
def test_rk4_is_fourth_order_on_exponential_decay():
    def f(t, x):
        return [-x[0]]

    errors = []
    for n in (10, 20, 40, 80):
        h, x = 1.0 / n, [1.0]
        for i in range(n):
            x = rk4_step(f, i * h, x, h)
        errors.append(abs(x[0] - math.exp(-1.0)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert orders == pytest.approx([4.0] * 3, abs=0.1)


def test_rk4_one_step_is_the_taylor_polynomial():
    # for x' = -x one RK4 step multiplies by 1 - h + h^2/2 - h^3/6 + h^4/24
    h = 0.3
    assert rk4_step(lambda t, x: [-x[0]], 0.0, [2.0], h)[0] == pytest.approx(
        2.0 * (1 - h + h ** 2 / 2 - h ** 3 / 6 + h ** 4 / 24), rel=1e-15)


def test_stepper_order_four_through_max_step():
    errors = []
    for max_step in (0.1, 0.05):
        st = BlockStepper(Decay(DecayParams(max_step=max_step)))
        for k in range(4):
            st.step(k * 0.5, 0.5)
        errors.append(abs(st.x[0] - math.exp(-2.0)))
    assert math.log2(errors[0] / errors[1]) == pytest.approx(4.0, abs=0.1)


@pytest.mark.parametrize("h, n_sub", [(1.0, 10), (0.25, 3), (0.1, 1), (0.03, 1), (0.1000000001, 1)])
def test_substeps_are_at_most_max_step_and_evenly_split(h, n_sub):
    block = Decay(DecayParams(max_step=0.1))
    st = BlockStepper(block)
    st.step(0.0, h)
    assert block.calls == 4 * n_sub
    x = [1.0]
    for i in range(n_sub):
        x = rk4_step(lambda t, x: block.derivatives(t, x, []), i * h / n_sub, x, h / n_sub)
    assert st.x == x


def test_substep_count_follows_the_span_from_step_to_step():
    """The stepper keeps the sub-step count of the last span: spans that change (a master's
    variable step, a sample instant splitting a step) get their own count."""
    block = Decay(DecayParams(max_step=0.1))
    st = BlockStepper(block)
    t, x = 0.0, [1.0]
    for h, n_sub in ((0.25, 3), (0.25, 3), (0.05, 1), (1.0, 10), (0.25, 3)):
        block.calls = 0
        st.step(t, h)
        assert block.calls == 4 * n_sub
        sub = ((t + h) - t) / n_sub          # the span as the stepper sees it, split evenly
        for i in range(n_sub):
            x = rk4_step(lambda t, x: block.derivatives(t, x, []), t + i * sub, x, sub)
        t += h
        assert st.x == x


# -- zero-order hold -------------------------------------------------------------------------------
def test_inputs_are_held_over_the_step_and_read_as_they_are():
    block = Integrator()
    st = BlockStepper(block)
    st.set_inputs([2.0])
    st.step(0.0, 0.5)
    assert set(block.seen_u) == {2.0}
    assert st.x[0] == pytest.approx(1.0, abs=1e-15)
    assert st.x[1] == pytest.approx(0.5 * 0.5 ** 2, abs=1e-15)     # RK4 exact on x2' = t
    assert st.t == 0.5
    # outputs are g(t + h, x, u) with the inputs as they are when read (direct feedthrough)
    st.set_inputs([-1.0])
    assert st.outputs() == [st.x[0], st.x[1], -1.0]
    block.seen_u.clear()
    block.seen_t.clear()
    st.step(0.5, 0.5)
    assert set(block.seen_u) == {-1.0}
    assert st.x[0] == pytest.approx(0.5, abs=1e-15)
    # the stage times cover [t, t + h] only
    assert min(block.seen_t) == pytest.approx(0.5) and max(block.seen_t) == pytest.approx(1.0)


def test_set_inputs_of_the_wrong_length_is_refused():
    st = BlockStepper(Plant())
    try:
        st.set_inputs([1.0, 2.0])
    except ValueError:
        return
    pytest.fail("BUG (components/stepping.py BlockStepper.set_inputs): a 2-element input vector "
                f"for the 11-input BiplanePlant is accepted silently (u now has {len(st.u)} "
                "elements; the next step fails with an IndexError far from the cause)")


def test_initialize_sees_the_initial_inputs():
    class FromInput(Integrator):
        def initialize(self, t, x, u):
            return [10.0 * u[0], t]

    st = BlockStepper(FromInput(), start_time=2.0)
    st.set_inputs([0.3])
    st.step(2.0, 0.1)                   # initializes on the first step
    assert st.x[0] == pytest.approx(3.0 + 0.03)
    assert st.x[1] == pytest.approx(2.0 + (2.1 ** 2 - 2.0 ** 2) / 2)


# -- sample instants -------------------------------------------------------------------------------
@pytest.mark.parametrize("h, ts, t0, accumulate", [
    (0.01, 0.003, 0.0, False),      # period not a multiple of the step (nor the reverse)
    (0.01, 0.0025, 0.0, False),     # several samples per step, the last one at its end
    (0.01, 0.02, 0.0, False),       # period a multiple of the step
    (0.01, 0.01, 0.0, False),       # period equal to the step
    (0.01, 0.007, 0.5, False),      # non-zero start time
    (0.01, 0.02, 0.0, True),        # master accumulating t += h (rounding drift)
])
def test_sample_instants_hit_exactly_and_counted(h, ts, t0, accumulate):
    block = Clocked(ts)
    st = BlockStepper(block, start_time=t0)
    n = 100
    t = t0
    for k in range(n):
        tk = t if accumulate else t0 + k * h
        st.step(tk, h)
        t += h
        # every sample up to and including t_end has been taken when the step returns
        assert st.x[1] == math.floor((k + 1) * h / ts + 1e-9) + 1
    expected = math.floor(n * h / ts + 1e-9) + 1             # t0, t0 + ts, ... <= t0 + n h
    assert len(block.samples) == expected
    for i, (k, t_s, clock) in enumerate(block.samples):
        assert k == i
        assert t_s == pytest.approx(t0 + k * ts, abs=1e-12)
        # the integration stopped exactly at the instant: the clock reads the elapsed time
        assert clock == pytest.approx(t_s - t0, abs=1e-12)
    assert st.x[0] == pytest.approx(n * h, abs=1e-12)


def test_sample_at_step_end_survives_a_master_accumulating_time():
    """FMI masters often pass t accumulated by t += h (fmpy's simulate_ssp does): after 20 s of
    1 ms steps that t is ~3e-12 s off t0 + k ts, more than the stepper's tolerance 1e-9 ts."""
    block = Clocked(0.001)
    st = BlockStepper(block)
    t, h, late = 0.0, 0.001, []
    for k in range(20000):
        st.step(t, h)
        t += h
        if st.x[1] != k + 2:              # the sample at the end of this step not yet taken
            late.append(k)
    assert not late, (
        f"BUG (components/stepping.py BlockStepper.step): with t += h from the master, {len(late)} "
        f"of 20000 steps return before the sample instant at their end (first at step {late[0]}, "
        f"t = {(late[0] + 1) * h:.3f} s): the tolerance 1e-9 * sample_period = 1e-12 s is below "
        "the rounding drift of an accumulated time; the sample is then taken at the start of the "
        "next step after a ~1e-12 s sliver, so the outputs at that communication point still hold "
        "the previous sample")


def test_no_sampling_without_a_period():
    block = Clocked(None)
    st = BlockStepper(block)
    for k in range(10):
        st.step(k * 0.1, 0.1)
    assert block.samples == [] and st.x[1] == 0.0


# -- state save / restore --------------------------------------------------------------------------
def noisy_plant() -> Plant:
    return Plant(with_overrides(PlantParams, {"noise_angle": 0.01, "noise_position": 0.05,
                                              "noise_period": 0.003, "noise_seed": 9},
                                "BiplanePlant"))


def run(st: BlockStepper, k0: int, n: int, h: float = 0.01) -> list[list[float]]:
    out = []
    for k in range(k0, k0 + n):
        t = k * h
        st.set_inputs([120.0 + 5.0 * math.sin(t), 0.3 * math.cos(3 * t), -0.2, 0.1,
                       1.0, -2.0, 0.5, 0.01, 0.0, -0.02, 12.0])
        st.step(t, h)
        out.append(st.outputs())
    return out


def test_get_set_state_reproduces_exactly_and_restores_twice():
    st = BlockStepper(noisy_plant())
    run(st, 0, 50)
    saved = st.get_state()
    first = run(st, 50, 80)
    st.set_state(saved)
    second = run(st, 50, 80)
    st.set_state(saved)
    third = run(st, 50, 80)
    assert first == second == third
    # the noise really is in play (the saved generator state matters)
    assert any(o[0] != o[16] for o in first)


def test_saved_state_is_a_snapshot():
    st = BlockStepper(noisy_plant())
    run(st, 0, 20)
    saved = st.get_state()
    reference = run(st, 20, 30)
    st.set_state(saved)
    st.x[0] += 1.0                       # scribbling on the live state ...
    st.u[0] = -5.0
    st.set_state(saved)                  # ... does not touch the snapshot
    assert run(st, 20, 30) == reference


def test_state_restores_into_a_fresh_stepper():
    st = BlockStepper(noisy_plant())
    run(st, 0, 40)
    saved = st.get_state()
    reference = run(st, 40, 40)
    other = BlockStepper(noisy_plant())
    other.set_state(saved)
    assert run(other, 40, 40) == reference


# -- a fused block against rk4_step over its derivatives -------------------------------------------
@pytest.mark.parametrize("h", [0.001, 0.0025, 0.01])    # one RK4 step, and 3 or 10 sub-steps
def test_a_fused_block_steps_as_rk4_step_over_its_derivatives(h):
    """The stepper (the RK4 step fused with the plant's rhs) gives the states of rk4_step over
    the plant's derivatives with the step's inputs, sub-steps evenly split, to the bit."""
    block = Plant(with_overrides(PlantParams, {"max_step": 0.001}, "BiplanePlant"))
    st = BlockStepper(block)
    st.initialize()
    x = list(st.x)
    n_sub = math.ceil(h / 0.001 - 1e-9)
    for k in range(40):
        t = k * h
        run(st, k, 1, h)
        u = list(st.u)
        sub = ((t + h) - t) / n_sub
        for i in range(n_sub):
            x = rk4_step(lambda t, x, u=u: block.derivatives(t, x, u), t + i * sub, x, sub)
        assert st.x == x


def test_a_state_from_before_initialisation_is_initialised_again_by_the_next_step():
    class FromInput(Integrator):
        def initialize(self, t, x, u):
            return [10.0 * u[0], t]

    st = BlockStepper(FromInput(), start_time=2.0)
    st.set_inputs([0.3])
    before = st.get_state()
    st.step(2.0, 0.1)
    first = list(st.x)
    st.step(2.1, 0.1)
    st.set_state(before)
    st.step(2.0, 0.1)                   # initializes again, as the first step did
    assert st.x == first


def wobble(values, scale, phase=0.0):
    return [v + scale * (abs(v) or 1.0) * math.sin(1.7 * i + phase) for i, v in enumerate(values)]


@pytest.mark.parametrize("model", list(MODELS))
def test_a_stepped_block_pickles_and_steps_on_the_same(model):
    """The caches a block keeps between calls (the input terms of the plant and controllers) do not
    stop it from being pickled mid-run, and the copy steps on to the same numbers."""
    st = BlockStepper(block_class(model)())
    st.initialize()
    for k in range(5):
        st.set_inputs(wobble(st.u, 0.01, k))
        st.step(k * 1e-3, 1e-3)
        st.outputs()
    copy = pickle.loads(pickle.dumps(st))
    for k in range(5, 10):
        u = wobble(st.u, 0.01, k)
        for s in (st, copy):
            s.set_inputs(u)
            s.step(k * 1e-3, 1e-3)
        assert copy.outputs() == st.outputs() and copy.x == st.x
