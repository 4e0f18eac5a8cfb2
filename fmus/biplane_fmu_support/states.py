"""The FMI 2.0 co-simulation states of an instance and how a refusal names them.

See FMI 2.0, section 4.2.4.

The instance is in one of *instantiated*, *initializationMode*, *stepComplete*, *stepFailed*,
*terminated* or *error*; the slave compares its mode with these strings by identity (``is``),
so a mode always is one of the module's own strings (a restored state is mapped back to them).
"""
from __future__ import annotations

INSTANTIATED = "instantiated"
INITIALIZATION = "initializationMode"
STEP_COMPLETE = "stepComplete"
STEP_FAILED = "stepFailed"
TERMINATED = "terminated"
ERROR = "error"
STATES = (INSTANTIATED, INITIALIZATION, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR)
#: Where the setters are allowed (inputs and parameters; parameters not in *stepComplete*).
SETTABLE = frozenset((INSTANTIATED, INITIALIZATION, STEP_COMPLETE))

#: How a refusal says where the instance is.
WHERE = {INSTANTIATED: "before fmi2EnterInitializationMode",
         INITIALIZATION: "in initialisation mode",
         STEP_COMPLETE: "after initialisation",
         STEP_FAILED: "after an interrupted fmi2DoStep (the state may be half-advanced)",
         TERMINATED: "after fmi2Terminate"}
#: ... and when the call would have been allowed.
WHEN = {"fmi2SetupExperiment": "only between fmi2Instantiate and fmi2EnterInitializationMode",
        "fmi2EnterInitializationMode": "only once, after fmi2Instantiate or fmi2Reset",
        "fmi2ExitInitializationMode": "only after fmi2EnterInitializationMode",
        "fmi2DoStep": "only after fmi2ExitInitializationMode and while the steps succeed",
        "fmi2SetReal": "before fmi2ExitInitializationMode, and for inputs while stepping",
        "fmi2SetInteger": "before fmi2ExitInitializationMode",
        "fmi2SetBoolean": "before fmi2ExitInitializationMode",
        "fmi2SetString": "before fmi2ExitInitializationMode",
        "fmi2GetReal": "from fmi2EnterInitializationMode on",
        "fmi2GetInteger": "from fmi2EnterInitializationMode on",
        "fmi2GetBoolean": "from fmi2EnterInitializationMode on",
        "fmi2GetString": "from fmi2EnterInitializationMode on",
        "fmi2Terminate": "once"}

#: Relative tolerance on a step's currentCommunicationPoint (masters that accumulate t += h
#: drift by ~1e-12 s per 1000 s at 1 ms; a time jump is at least a step).
TIME_TOLERANCE = 1e-9
