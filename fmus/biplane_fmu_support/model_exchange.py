"""FMI 3.0 Model Exchange over the slave: the host integrates the block with its own solver.

A Model Exchange FMU (``biplane-cosim build --fmi 3`` writes ``BiplanePlant_me.fmu``) is the
same slave as the co-simulation one (:class:`.slave.BlockSlave`): the same variables, parameters,
set-up, initialisation, getters, setters and FMU states, through the same callables
(:data:`.binding.CALLS`). The FMI 3.0 front end of the binary (``fmus/native/biplane_fmu3.c``)
adds the Model Exchange calls, each one of the callables of :class:`ModelExchange`
(:data:`CALLS`, in that order), made for the instance at ``fmi3InstantiateModelExchange`` by
:func:`attach`:

==================================  =============================================================
FMI 3.0                             here
==================================  =============================================================
fmi3SetTime                         :meth:`ModelExchange.set_time`: the stepper's time
fmi3SetContinuousStates             :meth:`ModelExchange.set_states`: the stepper's state
fmi3GetContinuousStates             :meth:`ModelExchange.get_states`
fmi3GetContinuousStateDerivatives   :meth:`ModelExchange.derivatives`: the block's
                                    ``derivatives(t, x, u)`` at the time, state and inputs set
fmi3GetNominalsOfContinuousStates   :meth:`ModelExchange.nominals` (1.0 each)
fmi3GetNumberOfContinuousStates     :meth:`ModelExchange.n_states`
fmi3EnterEventMode, ...             :meth:`ModelExchange.enter_event_mode`,
fmi3EnterContinuousTimeMode         :meth:`ModelExchange.enter_continuous_time_mode`
fmi3UpdateDiscreteStates            :meth:`ModelExchange.update_discrete_states`: the block's
                                    sample instants as time events
fmi3GetFloat64 of ``time`` or a     :meth:`ModelExchange.get_real`
derivative ``der(state[i])``
==================================  =============================================================

The derivative is the block's own (``components``: for the plant ``Plant.derivatives``, eq. 1
with the actuator saturation inside), so a host's RK4 over it makes the operations of
:func:`components.rk4.rk4_step`, which is what the co-simulation FMU's step makes. The outputs
are the block's ``output(t, x, u)`` at the time and state the host set. Sample instants (the
plant's held sensor noise, when its standard deviations are not 0) are time events: the next
one is ``nextEventTime`` of ``fmi3UpdateDiscreteStates``, which draws the noise when the host is
at it, as the co-simulation stepper does at the same instant. The model has no event
indicators and needs no ``fmi3CompletedIntegratorStep``.

The model description (:func:`model_description`) is the FMI 3.0 co-simulation one with
``<ModelExchange>`` in place of ``<CoSimulation>``, a variable ``der(<state output>)`` per
continuous state (after ``time``; its ``derivative`` attribute names the state's output) and
``ModelStructure`` with ``ContinuousStateDerivative`` and the derivatives as initial unknowns.
"""
from __future__ import annotations

import json
import math
import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING, Any
from xml.etree import ElementTree
from xml.etree.ElementTree import Element, SubElement

from . import errors, interrupts, lifecycle
from .errors import Refused
from .stamp import STAMP_NAME
from .states import ERROR, INITIALIZATION, STEP_COMPLETE
from .status import resources_dir

if TYPE_CHECKING:
    from .slave import BlockSlave

#: The calls, in the order the binary indexes the callables :func:`attach` returns.
CALLS = ("set_time", "set_states", "get_states", "derivatives", "nominals", "n_states",
         "enter_event_mode", "enter_continuous_time_mode", "update_discrete_states", "get_real")
#: The models built as Model Exchange FMUs too, and the output signal of their states.
STATE_SIGNAL = {"BiplanePlant": "state"}
#: The value of the stamp key ``interface`` of a Model Exchange FMU (its token is its own).
INTERFACE = "ModelExchange"
#: Attributes of ``CoSimulation`` that ``ModelExchange`` keeps.
KEPT = ("modelIdentifier", "needsExecutionTool", "canBeInstantiatedOnlyOncePerProcess",
        "canGetAndSetFMUState", "canSerializeFMUState")
EVENT, CONTINUOUS = "eventMode", "continuousTimeMode"


class ModelExchange:
    """The Model Exchange calls of one slave (module documentation).

    Parameters
    ----------
    slave : BlockSlave
        The instance made by :func:`.binding.instantiate_fmi3`.
    """

    def __init__(self, slave: BlockSlave):
        self.slave = slave
        self.mode = EVENT              # after fmi3ExitInitializationMode
        n = len(slave.block_class.state_names)
        self.n = n
        self.time_vr = len(slave._specs)

    # -- the guard of every call --------------------------------------------------------------
    def _run(self, call: str, work: Callable[[], Any], default: Any,
             modes: tuple[str, ...] = (STEP_COMPLETE,)) -> Any:
        slave = self.slave
        try:
            if slave._mode not in modes:
                raise Refused(self._not_now(call))
            result = work()
        except Refused as e:
            errors.refuse(slave, call, e)
            result = default
        except KeyboardInterrupt:
            interrupts.note()
            result = default
        except Exception:
            errors.fail(slave, f"{slave._owner}: {call} failed at t = {self._t()!r} s:\n"
                               f"{traceback.format_exc()}")
            result = default
        if interrupts.PENDING:
            interrupts.pass_on(slave, call)
        return result

    def _not_now(self, call: str) -> str:
        if self.slave._mode == ERROR:
            return errors.not_now(self.slave, call)
        return (f"called in the state '{self.slave._mode}'; {call} is allowed after "
                f"fmi3ExitInitializationMode, until fmi3Terminate")

    def _t(self) -> float:
        return float(self.slave._stepper.t)

    # -- the calls ----------------------------------------------------------------------------
    def set_time(self, t: float) -> None:
        """fmi3SetTime: the time of the next derivatives and outputs."""
        def work() -> None:
            if not math.isfinite(t):
                raise Refused(f"the time {t!r} s is not finite")
            self.slave._stepper.t = float(t)
            self.slave._stale = True
        self._run("fmi3SetTime", work, None)

    def set_states(self, x: list[float]) -> None:
        """fmi3SetContinuousStates: the block's state (as many values as states, finite)."""
        def work() -> None:
            if len(x) != self.n:
                raise Refused(f"{len(x)} values for the {self.n} continuous states")
            if not all(math.isfinite(v) for v in x):
                raise Refused(f"a state value is not finite: {list(x)!r}")
            self.slave._stepper.x = [float(v) for v in x]
            self.slave._stale = True
        self._run("fmi3SetContinuousStates", work, None)

    def get_states(self) -> list[float]:
        """fmi3GetContinuousStates: the block's state."""
        return self._run("fmi3GetContinuousStates", lambda: list(self.slave._stepper.x),
                         [math.nan] * self.n, (INITIALIZATION, STEP_COMPLETE))

    def derivatives(self) -> list[float]:
        """fmi3GetContinuousStateDerivatives: the block's x' at the time, state and inputs set.

        The inputs are checked against their declared ranges first (the message names the
        input, its value and its range), as before a co-simulation step.
        """
        def work() -> list[float]:
            slave = self.slave
            st = slave._stepper
            if slave._unchecked:
                problem = None if slave._inputs_ok(st.u) else lifecycle.input_problems(slave)
                if problem is not None:
                    raise Refused(f"{problem} (at t = {st.t!r} s)")
                slave._unchecked = False
            return [float(v) for v in st.block.derivatives(st.t, st.x, st.u)]
        return self._run("fmi3GetContinuousStateDerivatives", work, [math.nan] * self.n,
                         (INITIALIZATION, STEP_COMPLETE))

    def nominals(self) -> list[float]:
        """fmi3GetNominalsOfContinuousStates: 1.0 for each state (angles, rates, metres)."""
        return [1.0] * self.n

    def n_states(self) -> int:
        """fmi3GetNumberOfContinuousStates: the block's state count."""
        return self.n

    def enter_event_mode(self) -> None:
        """fmi3EnterEventMode."""
        self._run("fmi3EnterEventMode", lambda: setattr(self, "mode", EVENT), None)

    def enter_continuous_time_mode(self) -> None:
        """fmi3EnterContinuousTimeMode."""
        self._run("fmi3EnterContinuousTimeMode", lambda: setattr(self, "mode", CONTINUOUS),
                  None)

    def update_discrete_states(self) -> tuple[bool, float]:
        """fmi3UpdateDiscreteStates: the sample instants reached, and the next one.

        ``(the continuous states changed, the next event time)``; the time is NaN when the block
        has no sample instants. A sample instant within the stepper's tolerance of the time is
        taken, as the co-simulation stepper takes one at the end of a step.
        """
        def work() -> tuple[bool, float]:
            if self.mode != EVENT:
                raise Refused("called in continuous-time mode; fmi3UpdateDiscreteStates is "
                              "allowed in event mode")
            st = self.slave._stepper
            ts = st.block.sample_period
            if ts is None:
                return False, math.nan
            before = list(st.x)
            while st.t0 + st.k_next * ts <= st.t + 1e-6 * ts:
                st.x = list(st.block.sample(st.k_next, st.t, st.x))
                st.k_next += 1
                self.slave._stale = True
            return st.x != before, st.t0 + st.k_next * ts
        return self._run("fmi3UpdateDiscreteStates", work, (False, math.nan))

    def get_real(self, vrs: list[int]) -> list[float]:
        """fmi3GetFloat64 of a list naming ``time`` or a derivative: one value at a time."""
        values: list[float] = []
        derivatives: list[float] | None = None
        for vr in vrs:
            if vr == self.time_vr:
                values.append(self._t())
            elif self.time_vr < vr <= self.time_vr + self.n:
                if derivatives is None:
                    derivatives = self.derivatives()
                values.append(derivatives[vr - self.time_vr - 1])
            else:
                values.extend(self.slave.get_real([vr]))
        return values


def attach(slave: BlockSlave) -> tuple[Callable[..., Any], ...] | str:
    """The callables of :data:`CALLS` for ``slave``, or why it has no Model Exchange.

    Called by ``fmi3InstantiateModelExchange`` after the slave is made (and again after
    ``fmi3Reset``). Only an FMU built for Model Exchange offers it (its stamp says so).
    """
    stamp = _stamp(slave)
    if stamp.get("interface") != INTERFACE:
        return (f"{slave._owner}: fmi3InstantiateModelExchange refused: this FMU is not built "
                f"for Model Exchange (its model description has no <ModelExchange>); "
                f"the Model Exchange FMUs are {', '.join(f'{m}_me.fmu' for m in STATE_SIGNAL)}")
    me = ModelExchange(slave)
    return tuple(getattr(me, name) for name in CALLS)


def _stamp(slave: BlockSlave) -> dict[str, Any]:
    res = resources_dir(slave.resources)
    try:
        return dict(json.loads((res / STAMP_NAME).read_text(encoding="utf-8"))) if res else {}
    except (OSError, ValueError):
        return {}


def model_description(fmi3_xml: bytes, state_signal: str) -> bytes:
    """The FMI 3.0 Model Exchange model description made from the co-simulation one.

    Parameters
    ----------
    fmi3_xml : bytes
        The FMI 3.0 co-simulation model description (:func:`.fmi3.model_description`).
    state_signal : str
        The output signal holding the continuous states in order (``"state"``:
        ``state[1]`` .. ``state[n]``).

    Returns
    -------
    bytes
        The model description: ``<ModelExchange>``, the variables and a ``der(...)`` per state,
        and ``ModelStructure`` with outputs, derivatives and initial unknowns.
    """
    root = ElementTree.fromstring(fmi3_xml)
    cs = root.find("CoSimulation")
    assert cs is not None, "not a co-simulation model description"
    position = list(root).index(cs)
    root.remove(cs)
    root.insert(position, Element("ModelExchange", {k: cs.get(k, "") for k in KEPT
                                                    if cs.get(k) is not None}))
    variables = root.find("ModelVariables")
    assert variables is not None
    states = [v for v in variables if v.get("name", "").startswith(f"{state_signal}[")]
    time_vr = int(next(v for v in variables if v.get("causality") == "independent")
                  .get("valueReference", "0"))
    derivative_vrs = []
    for k, state in enumerate(states):
        vr = str(time_vr + 1 + k)
        derivative_vrs.append(vr)
        attrib = {"name": f"der({state.get('name')})", "valueReference": vr,
                  "description": f"derivative of {state.get('name')}",
                  "causality": "local", "variability": "continuous", "initial": "calculated",
                  "derivative": state.get("valueReference", "")}
        unit = _rate(state.get("unit", ""), {u.get("name") for u in root.iter("Unit")})
        if unit:
            attrib["unit"] = unit
        SubElement(variables, "Float64", attrib)
    _me_structure(root, [s.get("valueReference", "") for s in states], derivative_vrs)
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _rate(unit: str, known: set[str | None]) -> str:
    """The unit of a derivative of a quantity in ``unit`` (``rad`` -> ``rad/s``)."""
    if not unit:
        return ""
    rate = f"{unit}2" if unit.endswith("/s") else f"{unit}/s"
    return rate if rate in known else ""


def _me_structure(root: Element, state_vrs: list[str], derivative_vrs: list[str]) -> None:
    """``ModelStructure`` for Model Exchange.

    The outputs that the co-simulation description lists with no dependency (the state and
    the measurements) depend on the states in Model Exchange: their dependency list is dropped
    (all knowns), except for a state's own output.
    """
    structure = root.find("ModelStructure")
    assert structure is not None
    outputs = structure.findall("Output")
    initial = structure.findall("InitialUnknown")
    for element in outputs + initial:
        structure.remove(element)
    for output in outputs:
        if output.get("valueReference") not in state_vrs and output.get("dependencies") == "":
            del output.attrib["dependencies"]
        structure.append(output)
    for vr in derivative_vrs:
        SubElement(structure, "ContinuousStateDerivative", {"valueReference": vr})
    for element in initial:
        structure.append(element)
    for vr in derivative_vrs:
        SubElement(structure, "InitialUnknown", {"valueReference": vr})
    order = {vr: k for k, vr in enumerate(v.get("valueReference") for v in
                                          root.findall("ModelVariables/*"))}
    unknowns = [e for e in structure if e.tag == "InitialUnknown"]
    for element in unknowns:
        structure.remove(element)
    for element in sorted(unknowns, key=lambda e: order[e.get("valueReference")]):
        structure.append(element)


interrupts.register_slave_file(__file__)
