"""The life cycle of an instance: the block, its stepper, and the FMI calls that move it.

The calls move the instance through the FMI 2.0 states (:mod:`.states`): ``fmi2SetupExperiment``,
``fmi2EnterInitializationMode``, ``fmi2ExitInitializationMode``, ``fmi2DoStep``, ``fmi2Terminate``.

The Block is built from the parameter values when entering and (if a parameter was set since)
when exiting initialisation mode. Outputs are computed lazily (:func:`refresh_outputs`, when a
getter finds them stale; :func:`.access.get_real` has its common case in line) and always
reflect the current inputs.

``fmi2DoStep`` is on the hot path: the state, step size and time checks are comparisons, and
the inputs' range check (:func:`.plans.range_check`) runs only when a bounded input was written
since the last check (``slave._unchecked``).
"""
from __future__ import annotations

import math
import traceback
from typing import TYPE_CHECKING, Any

from components.parameters import in_range
from components.stepping import BlockStepper

from . import build_mode, errors, interrupts
from .errors import Refused
from .states import (
    ERROR,
    INITIALIZATION,
    INSTANTIATED,
    STEP_COMPLETE,
    STEP_FAILED,
    TERMINATED,
    TIME_TOLERANCE,
)
from .variables import params_from_values

if TYPE_CHECKING:
    from .slave import BlockSlave, HotPath

_INF = math.inf


# -- the block ------------------------------------------------------------------------------------
def param_values(slave: BlockSlave) -> tuple[Any, ...]:
    """The parameter values as set by the host (compared to see whether to rebuild)."""
    return tuple(slave._values[slave._p0:])


def ensure_block(slave: BlockSlave) -> None:
    """(Re)build the Block and its stepper if a parameter or the start time changed."""
    if not slave._needs_build:
        return
    try:
        block = slave.block_class(params_from_values(slave.block_class, slave._specs,
                                                     slave._values))
    except Exception as e:  # ParameterError names the parameter, its value and its range
        slave._needs_build = False
        slave._error = f"{slave._owner}: invalid parameters: {e}"
        slave._stale = True
        return
    stepper = BlockStepper(block, slave._t0)
    stepper.u = [float(x) for x in slave._values[:slave._n_u]]
    slave._stepper = stepper
    slave._unchecked = True
    slave._built_with = param_values(slave)
    slave._error = None
    slave._needs_build = False
    slave._stale = True


def refresh_outputs(slave: BlockSlave) -> None:
    """Recompute all outputs from the stepper with the current inputs."""
    if slave._needs_build:
        ensure_block(slave)        # a parameter set since: outputs reflect it
    if slave._error is not None:
        slave._values[slave._outputs] = [math.nan] * slave._n_y
        slave._stale = False
        return
    st = slave._stepper
    try:
        y = st.block_output(st.t, st.x, st.u) if st.initialized else st.current_outputs()
        sum(y)          # numbers only (a float list as the blocks give is taken as it is)
        slave._values[slave._outputs] = y
    except Exception:
        outputs_failed(slave)
    slave._stale = False


def outputs_failed(slave: BlockSlave) -> None:
    """The block's outputs could not be computed: NaN, and the error state.

    Called while handling the exception; the hot copy of this computation is in
    :func:`.access.get_real`.
    """
    if build_mode.ACTIVE:       # the defaults must give finite start values
        raise                   # the exception being handled
    errors.fail(slave, f"{slave._owner}: cannot compute the outputs at t = "
                       f"{slave._stepper.t!r} s; they are NaN:\n{traceback.format_exc()}")
    slave._values[slave._outputs] = [math.nan] * slave._n_y


def input_problems(slave: BlockSlave) -> str | None:
    """The inputs outside their declared ranges, as one message (None if all are inside)."""
    v = slave._values
    problems = [sig.check(slave._owner, i, v[vr]) for vr, sig, i in slave._bounded
                if not in_range(v[vr], sig.bounds())]
    return "; ".join(p for p in problems if p) if problems else None


# -- FMI life cycle -------------------------------------------------------------------------------
def setup_experiment(slave: BlockSlave, start_time: float, stop_time: float | None = None,
                     tolerance: float | None = None) -> None:
    """fmi2SetupExperiment: take the start time; the stop time and tolerance are only checked."""
    call = "fmi2SetupExperiment"
    try:
        if slave._mode is not INSTANTIATED:
            raise Refused(errors.not_now(slave, call))
        start = float(start_time)
        if not math.isfinite(start):
            raise Refused(f"the start time {start_time!r} s is not finite")
        if stop_time is not None and not (math.isfinite(stop_time) and stop_time >= start):
            raise Refused(f"the stop time {stop_time!r} s is not a finite time at or after "
                          f"the start time {start!r} s")
        if tolerance is not None and not (math.isfinite(tolerance) and tolerance >= 0.0):
            raise Refused(f"the tolerance {tolerance!r} is not a finite number >= 0")
        if start != slave._t0:
            slave._t0 = start
            slave._needs_build = True
    except Refused as e:
        errors.refuse(slave, call, e)
    except KeyboardInterrupt:
        interrupts.again(slave, call, slave.setup_experiment, start_time, stop_time, tolerance)
    except Exception:
        errors.failed(slave, call)
    if interrupts.PENDING:
        interrupts.pass_on(slave, call)


def enter_initialization_mode(slave: BlockSlave) -> None:
    """fmi2EnterInitializationMode: make the block, from the parameters set so far."""
    call = "fmi2EnterInitializationMode"
    try:
        if slave._mode is not INSTANTIATED:
            raise Refused(errors.not_now(slave, call))
        ensure_block(slave)
        if slave._error is not None:
            errors.fail(slave, slave._error)
        else:
            slave._mode = INITIALIZATION
    except Refused as e:
        errors.refuse(slave, call, e)
    except KeyboardInterrupt:
        if slave._mode is INSTANTIATED:
            interrupts.again(slave, call, slave.enter_initialization_mode)
        else:
            interrupts.after_the_work(slave)
    except Exception:
        errors.failed(slave, call)
    if interrupts.PENDING:
        interrupts.pass_on(slave, call)


def exit_initialization_mode(slave: BlockSlave) -> None:
    """fmi2ExitInitializationMode: check the inputs, initialise the block and its stepper."""
    call = "fmi2ExitInitializationMode"
    try:
        if slave._mode is not INITIALIZATION:
            raise Refused(errors.not_now(slave, call))
        ensure_block(slave)
        problem = slave._error or input_problems(slave)
        if problem is None:
            try:
                slave._stepper.initialize()
            except Exception:
                problem = (f"{slave._owner}: initialisation failed:\n"
                           f"{traceback.format_exc()}")
        if problem is not None:
            errors.fail(slave, problem)
        else:
            slave._mode = STEP_COMPLETE
        slave._stale = True
    except Refused as e:
        errors.refuse(slave, call, e)
    except KeyboardInterrupt:
        if slave._mode is INITIALIZATION:
            slave._needs_build = True        # start again from a fresh block
            interrupts.again(slave, call, slave.exit_initialization_mode)
        else:
            interrupts.after_the_work(slave)
    except Exception:
        errors.failed(slave, call)
    if interrupts.PENDING:
        interrupts.pass_on(slave, call)


def do_step(hot: HotPath, current_time: float, step_size: float) -> bool:
    """fmi2DoStep (:meth:`.slave.HotPath.do_step`; ``slave.do_step`` calls it)."""
    try:
        if hot.mode is not STEP_COMPLETE:
            raise Refused(errors.not_now(slave_of(hot), "fmi2DoStep"))
        st = hot.stepper
        if not 0.0 < step_size < _INF:
            raise Refused(f"the step size {step_size!r} s is not positive and finite")
        t = st.t
        if current_time != t and not (abs(current_time - t)
                                      <= TIME_TOLERANCE * max(abs(t), step_size)):
            raise Refused(f"the step starts at t = {current_time!r} s, but the instance "
                          f"is at t = {t!r} s (the end of the last step, the start "
                          f"time, or the time of the restored FMU state); this FMU "
                          f"steps on from where it is, it cannot jump in time")
        if hot.unchecked:          # a bounded input was written since the last check
            inputs_ok = hot.inputs_ok
            problem = None if inputs_ok(st.u) else input_problems(slave_of(hot))
            if problem is not None:
                return _step_refused(slave_of(hot), current_time, problem)
            hot.unchecked = False
        st.step(current_time, step_size)
        hot.stale = True
        ok = True
    except Refused as e:
        ok = errors.refuse(slave_of(hot), "fmi2DoStep", e)
    except KeyboardInterrupt:
        slave = slave_of(hot)
        if not slave._loader:
            raise
        interrupts.note()
        slave._mode = STEP_FAILED
        slave._cause = (f"{slave._owner}: the step from t = {current_time!r} s was "
                        f"interrupted by KeyboardInterrupt")
        slave._stale = True
        ok = False
    except Exception:
        ok = errors.failed(slave_of(hot), f"step at t = {current_time!r} s, h = {step_size!r} s")
    if interrupts.PENDING:
        interrupts.pass_on(slave_of(hot), "fmi2DoStep")
    return ok


def slave_of(hot: HotPath) -> BlockSlave:
    """The slave of ``hot`` (which holds it weakly; a call runs on a live slave)."""
    slave = hot.slave()
    assert slave is not None, "the slave is gone"
    return slave


def _step_refused(slave: BlockSlave, current_time: float, problem: str) -> bool:
    ok = errors.fail(slave, f"{problem} (step from t = {current_time!r} s)")
    if interrupts.PENDING:
        interrupts.pass_on(slave, "fmi2DoStep")
    return ok


def terminate(slave: BlockSlave) -> None:
    """fmi2Terminate: end the instance's simulation (allowed once)."""
    call = "fmi2Terminate"
    try:
        if slave._terminated:
            raise Refused("the instance is already terminated; fmi2Terminate is allowed once")
        slave._terminated = True
        if slave._mode != ERROR:
            slave._mode = TERMINATED
    except Refused as e:
        errors.refuse(slave, call, e)
    except KeyboardInterrupt:
        if slave._terminated:
            interrupts.after_the_work(slave)
        else:
            interrupts.again(slave, call, slave.terminate)
    if interrupts.PENDING:
        interrupts.pass_on(slave, call)
