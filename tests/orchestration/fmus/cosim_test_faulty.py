"""Test FMU: y = t, failing at a given time (mode 1: do_step returns False after logging an
error, mode 2: raises, mode 3: the output becomes NaN); ``terminate_signal`` > 0: fmi2Terminate
sends that signal to its own process (a signal during the master's clean-up, deterministic)."""
import math
import os

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class CosimFaulty(Fmi2Slave):
    """Output y = time; fails once the step reaching ``fail_time`` is taken."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.fail_time = 1.0
        self.mode = 0
        self.y = 0.0
        self.u = 0.0
        self.register_variable(Real("fail_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.terminate_signal = 0
        self.register_variable(Integer("terminate_signal", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))

    def terminate(self):
        if self.terminate_signal > 0:
            os.kill(os.getpid(), self.terminate_signal)

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        if t >= self.fail_time - 1e-12:
            if self.mode == 1:
                self.log(f"CosimFaulty: step to t = {t:.3f} s refused (100% broken)",
                         Fmi2Status.error)
                return False
            if self.mode == 2:
                raise RuntimeError(f"CosimFaulty exploded at t = {t}")
            if self.mode == 3:
                self.y = math.nan
                return True
        self.y = t
        return True
