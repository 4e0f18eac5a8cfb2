"""The native loader's fast path (docs/fmu-loader.md): ``fmi2SetReal`` / ``fmi2GetReal`` /
``fmi2DoStep`` call the slave's Python methods without pythonfmu's C++ layer, and a host sees
exactly what it saw through pythonfmu: the same values, statuses, log messages (by status and
category, with the instance name), status inquiries, refusals, and ``fmi2Reset``.
``BIPLANE_FMU_NO_FAST_PATH=1`` sends every call through pythonfmu again; each test compares the
two."""
from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

from conftest import DEFAULT_LOOP
from test_c_host import run_host

# Runs in a fresh process per mode: drives one FMU through fmpy with a logger that records
# every message, and prints what a host observes, plus whether the slave saw the same
# value-reference list object twice (only the fast path keeps it).
_PROBE = r"""
import json, sys, zipfile
from fmpy import read_model_description
from fmpy.fmi2 import (FMU2Slave, defaultCallbacks, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)

fmu, folder = sys.argv[1:3]
zipfile.ZipFile(fmu).extractall(folder)
md = read_model_description(folder + "/modelDescription.xml")
ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
seen = []

def call(what, f, *args):
    try:
        return {"ok": f(*args)}
    except Exception as e:                  # fmpy raises for any status above Warning
        return {"error": str(e)}

def new_slave():
    return FMU2Slave(guid=md.guid, unzipDirectory=folder,
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")

messages = []

def logger(env, name, status, category, message):
    messages.append([name.decode(), status, category.decode() if category else None,
                     message.decode()])

callbacks = fmi2CallbackFunctions()
callbacks.logger = fmi2CallbackLoggerTYPE(logger)
callbacks.allocateMemory = defaultCallbacks.allocateMemory
callbacks.freeMemory = defaultCallbacks.freeMemory
# a first instance imports the FMU's support package (from its resources); the spy is put into
# the class before the instance that is probed: the loader looks the methods up once, when the
# slave publishes itself
s = new_slave()
s.instantiate(callbacks=callbacks, loggingOn=True)
s.freeInstance()
import biplane_fmu_support.slave as bs
original = bs.BlockSlave.get_real

def spy(self, vrs):
    seen.append(vrs)
    return original(self, vrs)

bs.BlockSlave.get_real = spy
s = new_slave()
s.instantiate(callbacks=callbacks, loggingOn=True)
out = {}
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
for k in range(50):
    if ins:
        s.setReal(ins, [float(x) for x in s.getReal(ins)])
    s.doStep(k * 0.001, 0.001)
values = s.getReal(outs)
assert s.getReal(outs) == values
out["values"] = [repr(v) for v in values]
out["same_list"] = seen[-1] is seen[-2]
out["last_time"] = s.getRealStatus(2)
out["terminated"] = s.getBooleanStatus(3)
out["set_output"] = call("setReal", s.setReal, outs[:1], [1.0])
out["set_nan"] = call("setReal", s.setReal, ins[:1], [float("nan")]) if ins else None
out["get_unknown"] = call("getReal", s.getReal, [100000])
out["step_jump"] = call("doStep", s.doStep, 5.0, 0.001)
out["after_failed_step"] = [s.getRealStatus(2), s.getBooleanStatus(3)]
s.reset()
seen.clear()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
s.doStep(0.0, 0.001)
out["after_reset"] = [repr(v) for v in s.getReal(outs)] + [repr(v) for v in s.getReal(outs)]
out["same_list_after_reset"] = seen[-1] is seen[-2]
out["step_zero"] = call("doStep", s.doStep, 0.001, 0.0)
s.terminate()
s.freeInstance()
# an exception escaping the slave (here from the spy, outside the slave's own try) is fmi2Fatal
# with pythonfmu's message; afterwards every call is refused
def raising(self, vrs):
    raise LookupError("escaped")

bs.BlockSlave.get_real = raising        # before the instance: the loader takes it then
s = new_slave()
s.instantiate(callbacks=callbacks, loggingOn=True)
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
out["fatal"] = call("getReal", s.getReal, outs)
out["after_fatal"] = call("doStep", s.doStep, 0.0, 0.001)
s.freeInstance()
out["messages"] = messages
print(json.dumps(out))
"""


def probe(fmu, folder, env, fast: bool) -> dict:
    env = dict(env)
    if not fast:
        env["BIPLANE_FMU_NO_FAST_PATH"] = "1"
    done = subprocess.run([sys.executable, "-c", _PROBE, str(fmu), str(folder)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_the_fast_path_gives_a_python_host_what_pythonfmu_gives(host_fmus, tmp_path, host_env):
    for model in ("BiplanePlant", "BiplaneEstimator"):
        fast = probe(host_fmus[model], tmp_path / f"{model}-fast", host_env, fast=True)
        slow = probe(host_fmus[model], tmp_path / f"{model}-slow", host_env, fast=False)
        # the fast path was taken (the slave got the kept list), also after fmi2Reset
        assert fast.pop("same_list") and fast.pop("same_list_after_reset"), model
        assert not slow.pop("same_list") and not slow.pop("same_list_after_reset"), model
        assert fast == slow, model
        # and what is compared holds what it should: refusals as fmi2Error with their line
        assert "status 3" in fast["set_output"]["error"]
        assert "status 3" in fast["step_jump"]["error"]
        assert any("fmi2DoStep refused" in m[3] and m[1] == 3 and m[0] == "probe"
                   for m in fast["messages"]), model
        assert fast["last_time"] == 0.05 and fast["terminated"] is False
        assert "status 4" in fast["fatal"]["error"]
        assert ["probe", 4, None, "Fatal py exception encountered: [getReal] "
                "PyObject_CallMethod\nLookupError('escaped')"] in fast["messages"]


def test_the_fast_path_gives_a_c_host_what_pythonfmu_gives(c_host, unzipped, host_env):
    fmus = [unzipped[m] for m in DEFAULT_LOOP]
    slow_env = dict(host_env, BIPLANE_FMU_NO_FAST_PATH="1")
    fast = run_host(c_host, fmus, host_env, stop=0.2)
    slow = run_host(c_host, fmus, slow_env, stop=0.2)
    assert fast.returncode == slow.returncode == 0, fast.stderr[-3000:] + slow.stderr[-3000:]
    assert fast.stdout == slow.stdout and fast.stdout.count("t=0.200000") == len(fmus)
    # a refused fmi2GetReal: the same fmi2Error and the same line on both paths
    too_many = replace(unzipped["BiplanePlant"], n_signals=61)
    fast = run_host(c_host, [too_many], host_env, stop=0.01)
    slow = run_host(c_host, [too_many], slow_env, stop=0.01)
    assert fast.returncode == slow.returncode == 1
    assert "fmi2GetReal refused: no variable has the valueReference 60" in fast.stderr
    assert fast.stderr == slow.stderr and fast.stdout == slow.stdout
