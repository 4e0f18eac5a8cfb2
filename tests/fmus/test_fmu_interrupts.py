"""Ctrl-C never becomes fmi2Fatal: a KeyboardInterrupt inside slave code is kept by
the slave until the call has returned, and the host's Python gets it right after the call.

For real: a process stepping an FMU through fmpy's ctypes functions in a loop gets SIGINT
dozens of times at random moments (most land inside an FMU call); every call returns OK and
every signal reaches the host as a KeyboardInterrupt, with Python's default handler and with a
handler of the host's own that raises. And deterministically: a KeyboardInterrupt raised inside
the slave's code (by a trace function, where no handler can step in) is caught, an interrupted
step is abandoned with fmi2Discard, an interrupted getter is done again, and the host still gets
the KeyboardInterrupt after the call."""
from __future__ import annotations

import ctypes
import json
import random
import signal
import subprocess
import sys
import time

import pytest
from fmpy.fmi2 import fmi2True

from fmu_host import ERROR, OK, slave_status, status_of

H = 1e-3

_HOST = r"""
import ctypes, json, signal, sys, time
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2True
path, duration, own_handler = sys.argv[1], float(sys.argv[2]), sys.argv[3] == "own"
if own_handler:                     # a host with its own handler (installed before the FMU)
    def on_sigint(signum, frame):
        raise KeyboardInterrupt("the host's own handler")
    signal.signal(signal.SIGINT, on_sigint)
md = read_model_description(path)
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
fmu.instantiate(callbacks=fmi2CallbackFunctions(), loggingOn=False)  # no Python logger
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
n_in, n_out = len(ins), len(outs)
in_vr = (ctypes.c_uint * max(1, n_in))(*ins)
out_vr = (ctypes.c_uint * max(1, n_out))(*outs)
u = (ctypes.c_double * max(1, n_in))(*(fmu.getReal(ins) if ins else [0.0]))
y = (ctypes.c_double * max(1, n_out))()
c, dll = fmu.component, fmu.dll
set_real, do_step, get_real = dll.fmi2SetReal, dll.fmi2DoStep, dll.fmi2GetReal
h, t, statuses, interrupts, steps = 1e-3, 0.0, {}, 0, 0
print("ready", flush=True)
end = time.monotonic() + duration


def step():
    # in a function: CPython 3.13 lets a KeyboardInterrupt raised by a signal handler in a
    # tight module-level loop escape the enclosing try (python/cpython#130279)
    global t, steps, end
    s1 = set_real(c, in_vr, n_in, u) if n_in else 0
    t0 = t
    t = t0 + h          # before the call: a KeyboardInterrupt right after it is a done step
    s2 = do_step(c, t0, h, fmi2True)
    s3 = get_real(c, out_vr, n_out, y)
    for s in (s1, s2, s3):
        if s:
            statuses[s] = statuses.get(s, 0) + 1
    steps += 1
    if max(s1, s2, s3) > 1:
        end = 0.0


while time.monotonic() < end:
    try:
        while time.monotonic() < end:
            step()
    except KeyboardInterrupt:
        interrupts += 1
        print("interrupt", interrupts, flush=True)   # the sender waits for this to send again
# the instance is still fine: a few more steps, then the way out
for k in range(10):
    statuses_after = do_step(c, t, h, fmi2True)
    t += h
    if statuses_after:
        statuses["after"] = statuses_after
fmu.terminate()
fmu.freeInstance()
print(json.dumps({"steps": steps, "interrupts": interrupts, "statuses": statuses}), flush=True)
"""


def _signalled_run(fmu_path, handler: str, n_signals: int, duration: float = 4.0) -> dict:
    proc = subprocess.Popen([sys.executable, "-c", _HOST, str(fmu_path), str(duration), handler],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready", proc.communicate()
        rnd = random.Random(7)
        sent = 0
        t_end = time.monotonic() + duration - 0.5
        while sent < n_signals and time.monotonic() < t_end:
            time.sleep(rnd.uniform(0.005, 0.04))
            proc.send_signal(signal.SIGINT)
            sent += 1
            # one signal at a time: the next goes only once the host has had this one, so two
            # signals never coalesce into one (as they would for any program on a busy machine)
            line = proc.stdout.readline()
            if not line.startswith("interrupt"):
                proc.kill()
                _, err = proc.communicate(timeout=60)
                raise AssertionError(f"signal {sent} reached the host as no KeyboardInterrupt "
                                     f"(host printed {line!r}); stderr: {err[-3000:]}")
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err[-3000:]
    assert "Fatal" not in err and "Traceback" not in err, err[-3000:]
    result = json.loads(out.strip().splitlines()[-1])
    result["sent"] = sent
    return result


@pytest.mark.parametrize("model,handler", [("BiplaneWind", "default"), ("BiplanePlant", "own")],
                         ids=["default-handler", "own-handler"])
def test_sigint_into_an_fmu_loop_never_gives_fatal_and_reaches_the_host(extracted, fmu_dir,
                                                                       model, handler):
    extracted(model)                      # the FMU built and extracted
    r = _signalled_run(fmu_dir / f"{model}.fmu", handler, n_signals=60)
    assert r["statuses"] == {}, r                  # every call OK, also after the signals
    assert r["sent"] >= 40 and r["steps"] > 1000
    # each signal is exactly one KeyboardInterrupt in the host
    assert r["interrupts"] == r["sent"], r


# -- a KeyboardInterrupt raised inside the slave's code ------------------------------------------
class RaiseIn:
    """A trace function raising KeyboardInterrupt when the function ``name`` of a module whose
    file name ends in ``file`` is called (once), as a host's signal handler raising inside the
    slave would."""

    def __init__(self, file: str, name: str):
        self.file, self.name, self.fired = file, name, False

    def __call__(self, frame, event, arg):
        if (event == "call" and not self.fired and frame.f_code.co_name == self.name
                and frame.f_code.co_filename.endswith(self.file)):
            self.fired = True
            raise KeyboardInterrupt("raised inside the slave")
        return None


class SigintIn:
    """A trace function raising SIGINT (``signal.raise_signal``: the handler runs at the next
    bytecode, as for a real Ctrl-C) when the function ``name`` of a module whose file name ends
    in ``file`` is called (once)."""

    def __init__(self, file: str, name: str):
        self.file, self.name, self.fired = file, name, False

    def __call__(self, frame, event, arg):
        if (event == "call" and not self.fired and frame.f_code.co_name == self.name
                and frame.f_code.co_filename.endswith(self.file)):
            sys.settrace(None)
            self.fired = True
            signal.raise_signal(signal.SIGINT)
        return None


def _started(ex, logger, name):
    fmu = ex.instantiate(name, logger)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def _interrupt_records(logger, name):
    return [r for r in logger.records if r.instance == name and r.category == "biplaneInterrupt"]


@pytest.fixture
def plant(extracted):
    return extracted("BiplanePlant")


def test_an_interrupted_step_is_abandoned_with_discard_and_the_host_gets_the_interrupt(
        plant, logger):
    fmu = _started(plant, logger, "step")
    c, do_step = fmu.component, fmu.dll.fmi2DoStep
    tracer = RaiseIn("stepping.py", "step")
    status = None
    try:
        fmu.doStep(0.0, H)
        sys.settrace(tracer)
        try:
            status = do_step(c, H, H, fmi2True)
        except KeyboardInterrupt:
            got = True                              # raised after the call had returned
        else:
            got = False
        finally:
            sys.settrace(None)
        assert tracer.fired and got and status is None
        [note] = _interrupt_records(logger, "step")
        assert note.status == OK and "fmi2DoStep: a KeyboardInterrupt (Ctrl-C) arrived during "\
            "the call" in note.message and "passed on to the host" in note.message
        # the step was abandoned: the instance is in stepFailed (not in error), FMI's rules
        assert slave_status(fmu) == OK
        line_count = len(logger.errors("step"))
        assert status_of(fmu.doStep, H, H) == ERROR
        assert "fmi2DoStep refused: called after an interrupted fmi2DoStep (the state may be " \
            "half-advanced)" in logger.errors("step")[line_count]
        fmu.getReal([plant.vr["meas[1]"]])          # getters and terminate are allowed
        fmu.terminate()
    finally:
        sys.settrace(None)
        fmu.freeInstance()


def test_after_an_interrupted_step_a_state_saved_before_is_restored(plant, logger):
    fmu = _started(plant, logger, "restore")
    try:
        fmu.doStep(0.0, H)
        saved = fmu.getFMUstate()
        sys.settrace(RaiseIn("stepping.py", "step"))
        try:
            fmu.dll.fmi2DoStep(fmu.component, H, H, fmi2True)
        except KeyboardInterrupt:
            pass
        finally:
            sys.settrace(None)
        fmu.setFMUstate(saved)
        fmu.doStep(H, H)
        fmu.freeFMUstate(saved)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    assert logger.errors("restore") == []


@pytest.mark.parametrize("call,file,function", [
    ("fmi2GetReal", "plant.py", "output"),               # the outputs computed after a step
    ("fmi2SetReal", "access.py", "check_vrs"),           # a new list of value references
    ("fmi2GetInteger", "access.py", "check_vrs"),        # an Integer parameter
    ("fmi2GetFMUstate", "stepping.py", "get_state"),
])
def test_an_interrupted_idempotent_call_is_done_again(plant, logger, call, file, function):
    fmu = _started(plant, logger, call)
    c, dll = fmu.component, fmu.dll
    outs = [plant.vr[n] for n in plant.names("output")]
    y = (ctypes.c_double * len(outs))()
    out_vr = (ctypes.c_uint * len(outs))(*outs)
    mass_vr = (ctypes.c_uint * 1)(plant.vr["mass"])
    mass = (ctypes.c_double * 1)(15.0)
    seed_vr = (ctypes.c_uint * 1)(plant.vr["noise_seed"])
    answer = (ctypes.c_int * 1)(-1)
    state = ctypes.c_void_p()
    try:
        fmu.doStep(0.0, H)
        tracer = RaiseIn(file, function)
        sys.settrace(tracer)
        try:
            if call == "fmi2GetReal":
                dll.fmi2GetReal(c, out_vr, len(outs), y)
            elif call == "fmi2SetReal":
                dll.fmi2SetReal(c, mass_vr, 1, mass)
            elif call == "fmi2GetInteger":
                dll.fmi2GetInteger(c, seed_vr, 1, answer)
            else:
                dll.fmi2GetFMUstate(c, ctypes.byref(state))
        except KeyboardInterrupt:
            got = True
        else:
            got = False
        finally:
            sys.settrace(None)
        assert tracer.fired and got, call
        assert len(_interrupt_records(logger, call)) == 1
        # the call did its work: the same result as without the interrupt
        if call == "fmi2GetReal":
            assert list(y) == fmu.getReal(outs)
        elif call == "fmi2SetReal":
            assert fmu.getReal([plant.vr["mass"]]) == [15.0]
        elif call == "fmi2GetInteger":
            assert answer[0] == fmu.getInteger([plant.vr["noise_seed"]])[0] == 1
        else:
            assert state.value
            fmu.setFMUstate(state)
            fmu.freeFMUstate(state)
        fmu.doStep(H, H)                            # and the instance goes on
        fmu.terminate()
    finally:
        sys.settrace(None)
        fmu.freeInstance()
    assert logger.errors(call) == []


def test_the_wrapped_handler_is_the_hosts_outside_fmu_calls(plant, logger):
    """After an instantiation the SIGINT handler waits while a slave call runs; outside FMU
    calls it is the host's (here Python's default: KeyboardInterrupt)."""
    fmu = _started(plant, logger, "handler")
    try:
        handler = signal.getsignal(signal.SIGINT)
        assert getattr(handler, "biplane_defers", None) is signal.default_int_handler
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
            for _ in range(10):                     # the handler runs at the next bytecode
                pass
    finally:
        fmu.freeInstance()


def test_a_sigint_during_a_call_is_held_until_the_call_has_returned(plant, logger):
    """``signal.raise_signal`` inside the slave (from a trace function) runs the handler inside
    the slave: it only notes the signal; the host gets the KeyboardInterrupt after the call, whose
    status is OK (the step is done)."""
    fmu = _started(plant, logger, "held")
    c, do_step = fmu.component, fmu.dll.fmi2DoStep
    try:
        sys.settrace(SigintIn("stepping.py", "step"))
        try:
            do_step(c, 0.0, H, fmi2True)
        except KeyboardInterrupt:
            got = True
        else:
            got = False
        finally:
            sys.settrace(None)
        assert got
        assert slave_status(fmu) == OK
        fmu.doStep(H, H)                            # the interrupted step was done
        fmu.terminate()
    finally:
        fmu.freeInstance()
    assert logger.errors("held") == [] and len(_interrupt_records(logger, "held")) == 1


@pytest.mark.parametrize("file,function", [("status.py", "fmu_guid"), ("binding.py", "calls")])
def test_a_sigint_during_the_instantiation_reaches_the_host_after_it(plant, logger, file,
                                                                     function):
    """A SIGINT while the slave checks the host's GUID (``fmu_guid``: held by the slave, passed
    on) or while the binding hands the slave's calls to the binary (``calls``, after the GUID
    check) reaches the host right after ``fmi2Instantiate``, and the instance works."""
    first = _started(plant, logger, "first")      # the deferring handler is installed now
    first.freeInstance()
    tracer = SigintIn(file, function)
    fmu = None
    try:
        sys.settrace(tracer)
        try:
            fmu = plant.instantiate("handshake", logger)
            for _ in range(10):                     # a handler runs at the next bytecode
                pass
        except KeyboardInterrupt:
            got = True
        else:
            got = False
        finally:
            sys.settrace(None)
        assert tracer.fired and got
        if fmu is None:     # the interrupt came before fmpy kept the instance: make another
            fmu = plant.instantiate("handshake-2", logger)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, H)
        fmu.terminate()
    finally:
        sys.settrace(None)
        if fmu is not None:
            fmu.freeInstance()
    assert logger.errors("handshake") == []
