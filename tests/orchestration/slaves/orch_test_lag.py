"""Test slave ``OrchTestLag``: a first-order lag stepped exactly (master tests only).

Inputs
    ``u`` [-] (held over each doStep, zero-order hold)
Outputs (at the end of the last step; no direct feedthrough, but for ``coupling_error_x``)
    ``x`` [-]; ``t_end_s`` [s] (the end of the last accepted step as the FMU computed it);
    ``steps`` (Integer: accepted doSteps); ``coupling_error_x`` [-]: the local error of x over
    the last step that holding u implies, given the u set now (direct feedthrough on u; the
    estimate of the master's variable_embedded mode)
Parameters
    ``a_1_s`` [1/s] (> 0), ``b_1_s`` [1/s], ``x0`` [-]; ``discard_above_s`` [s]: a doStep longer
    than this is refused with fmi2Discard and a logged reason (0: never)
Equations
    x' = -a x + b u; over a step h with u held, exactly
    x(t + h) = e^(-a h) x(t) + (b / a) (1 - e^(-a h)) u.
    coupling_error_x: the exact difference between an input ramping linearly from the held u
    to the u now set and the held u, over the last step h:
    (b / a) (u_now - u_held) (1 - (1 - e^(-a h)) / (a h)).

The FMU state (``getFMUstate``/``setFMUstate``) is a copy of every attribute that changes while
stepping (x, the clock, the step counter, the input).  The module name is unique on purpose: all
PythonFMU FMUs of a process share one ``sys.modules``.  Nothing here raises: PythonFMU 0.7.0
mishandles a Python exception in an FMI call (see ``hsv_fmu_support.slave``).
"""
from __future__ import annotations

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class OrchTestLag(Fmi2Slave):
    """x' = -a x + b u, exact zero-order-hold stepping (see the module docstring)."""

    description = "test lag x' = -a x + b u, exact ZOH step; discards steps above discard_above_s"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a_1_s = 1.0
        self.b_1_s = 1.0
        self.x0 = 1.0
        self.discard_above_s = 0.0
        self.u = 0.0
        self.x = 1.0
        self.t_end_s = 0.0
        self.steps = 0
        self.u_held = 0.0
        self.h_last_s = 0.0
        par, fixed = Fmi2Causality.parameter, Fmi2Variability.fixed
        self.register_variable(Real("a_1_s", causality=par, variability=fixed, description="rate a [1/s]"))
        self.register_variable(Real("b_1_s", causality=par, variability=fixed, description="gain b [1/s]"))
        self.register_variable(Real("x0", causality=par, variability=fixed, description="x at the start [-]"))
        self.register_variable(Real("discard_above_s", causality=par, variability=fixed,
                                    description="refuse steps longer than this [s]; 0: never"))
        self.register_variable(Real("u", causality=Fmi2Causality.input, description="input u [-]"))
        self.register_variable(Real("x", causality=Fmi2Causality.output, description="state x [-]"))
        self.register_variable(Real("t_end_s", causality=Fmi2Causality.output,
                                    description="end of the last accepted step [s]"))
        self.register_variable(Integer("steps", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="accepted doSteps"))
        self.register_variable(Real("coupling_error_x", causality=Fmi2Causality.output,
                                    getter=self._coupling_error,
                                    description="local error of x from holding u over the last step"))

    def _coupling_error(self):
        h = self.h_last_s
        if h <= 0.0:
            return 0.0
        ah = self.a_1_s * h
        return (self.b_1_s / self.a_1_s) * (self.u - self.u_held) * (1.0 - (1.0 - math.exp(-ah)) / ah)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.t_end_s = float(start_time)

    def exit_initialization_mode(self):
        self.x = float(self.x0)

    def do_step(self, current_time, step_size):
        if self.discard_above_s > 0.0 and step_size > self.discard_above_s:
            self.log(f"{self.instance_name}: step {step_size!r} s at t={current_time!r} s is longer than"
                     f" discard_above_s={self.discard_above_s!r} s", Fmi2Status.discard)
            return False
        e = math.exp(-self.a_1_s * step_size)
        self.x = e * self.x + (self.b_1_s / self.a_1_s) * (1.0 - e) * self.u
        self.t_end_s = current_time + step_size
        self.steps += 1
        self.u_held = self.u
        self.h_last_s = step_size
        return True

    def _get_fmu_state(self):
        return {"x": self.x, "u": self.u, "t_end_s": self.t_end_s, "steps": self.steps,
                "u_held": self.u_held, "h_last_s": self.h_last_s}

    def _set_fmu_state(self, state):
        self.x = state["x"]
        self.u = state["u"]
        self.t_end_s = state["t_end_s"]
        self.steps = state["steps"]
        self.u_held = state["u_held"]
        self.h_last_s = state["h_last_s"]
