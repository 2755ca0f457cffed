"""Probe: a test FMU that reports how a master drives it.

Output y = gain x + bias reacts to input x within the instant (direct feedthrough);
the other outputs are states: ``seen`` is x at the last doStep, ``steps`` the number of
doSteps, ``t_end`` and ``h_last`` the end and size of the last step,
``input_changes`` how often x changed value between the last two doSteps. With
``fail_at_step`` = n > 0 the n-th doStep is refused (fmi2Discard) with a logged
message naming the time; with ``exit_at_step`` = n > 0 the host process exits
(status 70) in the n-th doStep, as a crash inside an FMU would end it; with ``nan_at`` = t > 0 the output y is NaN from the step
that reaches t on. ``phase`` is 0 until exitInitializationMode, 1 after it: an output
that changes there, as a host must notice.
"""

import os

from astftsmc.fmu_support import DeclaredSlave
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Integer


class Probe(DeclaredSlave):
    author = "astftsmc-fmi tests"
    description = "Reports how a master drives it"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("gain", 1.0, "y = gain x + bias")
        self.parameter("bias", 0.0, "y = gain x + bias")
        self.parameter("fail_at_step", 0, "refuse this doStep (0: never)", kind=Integer)
        self.parameter("exit_at_step", 0, "end the host process in this doStep (0: "
                       "never)", kind=Integer)
        self.parameter("nan_at", 0.0, "y is NaN once a step reaches this time (0: never)",
                       "s")
        self.declare("x", "input", "probed input", start=0.0, setter=self._set_x)
        self.declare("y", "output", "gain x + bias, same instant", depends_on=("x",),
                     getter=self._y)
        self.declare("seen", "output", "x at the last doStep", getter=lambda: self._seen)
        self.declare("steps", "output", "doSteps so far", getter=lambda: self._steps)
        self.declare("t_end", "output", "end of the last step", "s",
                     getter=lambda: self._t_end)
        self.declare("h_last", "output", "size of the last step", "s",
                     getter=lambda: self._h_last)
        self.declare("input_changes", "output", "changes of x between the last two "
                     "doSteps", getter=lambda: self._last_changes)
        self.declare("phase", "output", "0 before exitInitializationMode, 1 after",
                     getter=lambda: self._phase)
        self.declare("count", "output", "doSteps so far, as an Integer", kind=Integer,
                     getter=lambda: int(self._steps))
        self._seen = self._t_end = self._h_last = 0.0
        self._steps = 0.0
        self._changes = 0
        self._last_changes = 0.0
        self._phase = 0.0

    def exit_initialization_mode(self):
        self._phase = 1.0

    def _y(self):
        if self.nan_at and self._t_end >= self.nan_at - 1e-12:
            return float("nan")
        return self.gain * self.x + self.bias

    def _set_x(self, value):
        if value != self.x:
            self._changes += 1
        self.x = value

    def do_step(self, current_time, step_size):
        self._steps += 1
        if self.exit_at_step and self._steps >= self.exit_at_step:
            os._exit(70)
        if self.fail_at_step and self._steps >= self.fail_at_step:
            self.log(f"{self.instance_name}: refusing doStep {int(self._steps)} at "
                     f"t={current_time:.9g} s as asked", Fmi2Status.error)
            return False
        self._last_changes = float(self._changes)
        self._changes = 0
        self._seen = self.x
        self._t_end = current_time + step_size
        self._h_last = step_size
        return True
