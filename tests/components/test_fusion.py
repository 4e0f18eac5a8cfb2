"""The RK4 step fused with a block's derivative (``components.fusion.rk4_fused``) gives the
numbers of ``rk4_step`` applied to the same derivative, to the bit, for every block that
gives a ``held_system`` and its variants (wind models, DO off, coupled inertia, the nonlinear
ESO region, the psi wrap); helpers written in and statements hoisted; and what it refuses.
"""
from __future__ import annotations

import ast
import dis
import math

import pytest

from components.catalog import MODELS, block_class
from components.estimator import Estimator, EstimatorParams
from components.fusion import FusionError, _Form, rk4_fused
from components.inlining import inline
from components.plant import Plant, PlantParams
from components.stepping import BlockStepper, rk4_step
from components.wind import MODELS as WIND_MODELS
from components.wind import Wind, WindParams


def wobble(values, scale, phase=0.0):
    return [v + scale * (abs(v) or 1.0) * math.sin(1.7 * i + phase) for i, v in enumerate(values)]


def blocks():
    yield from (block_class(m)() for m in MODELS)
    yield from (Wind(WindParams(model=m)) for m in WIND_MODELS)
    yield Estimator(EstimatorParams(do_enabled=False))
    yield Estimator(EstimatorParams(Ixz=0.3))
    yield Plant(PlantParams(Ixz=0.3))


@pytest.mark.parametrize("block", list(blocks()), ids=lambda b: f"{b.model_name}")
@pytest.mark.parametrize("scale", [0.01, 0.5])      # 0.5: the ESO outside its linear region
def test_fused_step_is_rk4_step_to_the_bit(block, scale):
    st = BlockStepper(block)
    st.set_inputs(wobble(st.u, 0.05))
    st.initialize()
    for k in range(30):
        st.set_inputs(wobble(st.u, 0.01, k))
        st.step(k * 1e-3, 1e-3)
    system = block.held_system(st.u)
    if system is None:
        return
    rhs, args = system
    fused = rk4_fused(rhs, len(st.x))
    assert rk4_fused(rhs, len(st.x)) is fused               # generated once
    x = wobble(st.x, scale, 0.5)
    if isinstance(block, Estimator):
        x[2] = st.u[2] + 3.5                                # the psi error wraps
    folded = rk4_fused(rhs, len(st.x), block.zero_constants)   # what the stepper runs
    for h in (1e-3, 0.02):
        expected = rk4_step(lambda t, x: rhs(t, x, *args), 0.03, x, h)
        assert fused(0.03, x, h, *args) == expected
        assert folded(0.03, x, h, *args) == expected


@pytest.mark.parametrize("block", [Plant(), Estimator(), Plant(PlantParams(Ixz=0.3)),
                                   Estimator(EstimatorParams(Ixz=0.3))],
                         ids=["plant", "estimator", "plant-Ixz", "estimator-Ixz"])
def test_at_ixz_zero_the_products_with_b2_and_b6_are_left_out(block):
    """b2 and b6 are 0 exactly when Ixz is: the stepper's fused step then never reads them."""
    assert block.zero_constants == (frozenset({"b2", "b6"}) if block.p.Ixz == 0.0
                                    else frozenset())
    rhs, _ = block.held_system(BlockStepper(block).u)
    step = rk4_fused(rhs, len(block.initial_state()), block.zero_constants)
    loads = {i.argval for i in dis.get_instructions(step)
             if i.opname.startswith("LOAD_FAST")}
    assert ({"b2", "b6"} & loads) == ({"b2", "b6"} - block.zero_constants)


def rhs_zero_terms(t, x, c):
    a, b = c
    u, v = x
    return (a * v + b * u, b * u * v - a + (b + u))


def test_zero_folding_drops_products_and_keeps_the_other_term_of_sums():
    step = rk4_fused(rhs_zero_terms, 2, frozenset({"b"}))
    plain = rk4_fused(rhs_zero_terms, 2)
    for x in ([0.3, -1.2], [2.0, 0.5]):
        assert step(0.0, x, 0.01, (1.5, 0.0)) == plain(0.0, x, 0.01, (1.5, 0.0))
    with pytest.raises(FusionError, match=r"zero constants \['s'\] are not names"):
        rk4_fused(rhs_with_time, 2, frozenset({"s"}))


def rhs_with_time(t, x, k):
    a, b = x
    s = math.sin(t)
    return (b * s, -k * a + t)


def test_fusion_reads_the_time_of_each_stage():
    fused = rk4_fused(rhs_with_time, 2)
    expected = rk4_step(lambda t, x: rhs_with_time(t, x, 3.0), 0.7, [0.2, -0.1], 0.05)
    assert fused(0.7, [0.2, -0.1], 0.05, 3.0) == expected


def rhs_returns(t, x, k):
    a, b, c, _, _, _ = x
    d = k * a - b
    return (d, d, b, k, math.sin(c) + a, 0.0)


def test_fusion_of_each_form_of_returned_derivative():
    """A local name returned twice (renamed once, read twice), a state returned as it is, a
    parameter, a call (copied, not written into the last update) and a float."""
    x = [0.3, -0.2, 0.9, 0.1, 0.0, 2.0]
    for h in (1e-3, 0.3):
        expected = rk4_step(lambda t, x: rhs_returns(t, x, 1.7), 0.0, x, h)
        assert rk4_fused(rhs_returns, 6)(0.0, x, h, 1.7) == expected


@inline
def spring(a, b, k):
    stiffness, damping = k               # reads no state: once per step
    return b, -stiffness * a - damping * b


def rhs_with_helper(t, x, k):
    a, b = x
    da, db = spring(a, b, k)
    return (da, db + math.sin(t))


def test_fusion_writes_helpers_in_and_hoists_what_the_state_does_not_change():
    fused = rk4_fused(rhs_with_helper, 2)
    for h in (1e-3, 0.2):
        expected = rk4_step(lambda t, x: rhs_with_helper(t, x, (4.0, 0.3)), 0.1, [1.0, -0.5], h)
        assert fused(0.1, [1.0, -0.5], h, (4.0, 0.3)) == expected
    form = _Form(rhs_with_helper, 2)
    assert [ast.dump(s) for s in form.prologue] == [       # the tree: its text differs by version
        ast.dump(ast.parse("_i2_stiffness, _i1_damping = k").body[0])]


def rhs_early_return(t, x):
    a, = x
    if a > 0.0:
        return (a,)
    return (-a,)


def rhs_state_assigned(t, x):
    a, b = x
    a = 2.0 * a
    return (a, b)


def rhs_reserved(t, x):
    _hh = 1.0
    a, = x
    return (_hh * a,)


def rhs_subscript(t, x):
    return (x[0],)


@pytest.mark.parametrize("rhs, n, match", [
    (rhs_early_return, 1, "not allowed"),
    (rhs_state_assigned, 2, "are assigned"),
    (rhs_reserved, 1, "reserved"),
    (rhs_subscript, 1, "read other than"),
    (rhs_with_time, 3, "expected 3"),
])
def test_fusion_refuses_what_it_cannot_fuse(rhs, n, match):
    with pytest.raises(FusionError, match=match):
        rk4_fused(rhs, n)
