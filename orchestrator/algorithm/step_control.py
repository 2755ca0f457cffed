"""Error-controlled communication steps (``[experiment] step_control = { tolerance,
min_step, max_step }``): step doubling with FMU-state rollback, as PyFMI's
``error_controlled`` master does it.

From a point t with step h: every FMU's state is saved (fmi2GetFMUstate) with the
bus; one macro step of h is taken (every component steps, Jacobi or Gauss-Seidel as
the fixed-step algorithm steps, then the exchange), the connected outputs noted;
the states and the bus are restored (fmi2SetFMUstate); two macro steps of h/2 are
taken. The error is the largest |y_half - y_full| / (tolerance max(1, |y_half|))
over the connected Real outputs: at most 1, the step is accepted (the FMUs keep the
two half steps' state, the more accurate one) and its row recorded at t + h; above
1, it is rejected (the states restored: it leaves no trace) and retried smaller. The
next step is h min(2, max(0.2, 0.9 / sqrt(error))) (the local error of a macro step
with inputs held is O(h^2)), within [min_step, max_step] and ending at the stop
time. A step already at min_step is accepted whatever its error, and counted
(``forced``).

Rows are recorded at every accepted point only (no fixed output grid). What is
refused, by name: a component that does not declare canGetAndSetFMUstate or
canHandleVariableCommunicationStepSize, an FMI 3.0 component, a step multiple
other than 1, input tables, algebraic loops solved, and ``[recording] interval``.
The Python loop runs it.
"""

import math

import numpy as np

from ..errors import MasterError

#: the steps listed in full in the report, the first ones: [t, h, error, accepted]
LISTED = 10000


def refuse(master):
    """MasterError for a system step control does not run, naming what."""
    system = master.system
    where = f"{system.source}: [experiment] step_control"
    for name, slave in master.slaves.items():
        cs = slave.model_description.coSimulation
        fmu = system.components[name].fmu
        if slave.fmi_version != 2:
            raise MasterError(f"{where}: {name} ({fmu.name}) is an FMI 3.0 FMU; step "
                              "control runs FMI 2.0 ones")
        for flag in ("canGetAndSetFMUstate", "canHandleVariableCommunicationStepSize"):
            if not getattr(cs, flag, False):
                raise MasterError(f"{where}: {name} ({fmu.name}) does not declare "
                                  f"{flag}; step control saves, restores and varies "
                                  "every FMU's step")
        if system.components[name].step_multiple != 1:
            raise MasterError(f"{where}: {name} has step_multiple "
                              f"{system.components[name].step_multiple}; step control "
                              "steps every component together")
    if system.inputs:
        raise MasterError(f"{where}: input tables ({system.inputs[0].component}) are "
                          "not interpolated at variable steps; refused")
    if master.loops:
        raise MasterError(f"{where}: with algebraic loops solved "
                          f"({master.loops[0].text}); refused")
    if system.record_interval != 1:
        raise MasterError(f"{where}: rows are recorded at every accepted step; "
                          f"[recording] interval = {system.record_interval} refused")


class StepControl:
    """Step doubling of a planned Master (a mixin of it, as FixedStep is)."""

    def _macro_step(self, t, h):
        """Every component steps from t over h, then the whole exchange."""
        exp = self.system.experiment
        gauss_seidel = exp.algorithm == "gauss-seidel"
        names = self.order if gauss_seidel else list(self.system.components)
        for name in names:
            if gauss_seidel:
                for _, op in self.all_input_ops[name]:
                    op.run(None)
            self.slaves[name].do_step(t, h)
            if gauss_seidel:
                for _, op in self.all_output_ops[name]:
                    op.run(None)
        self._walk()

    def _save(self):
        states = {n: s._call("fmi2GetFMUstate", s._fmu.getFMUstate)
                  for n, s in self.slaves.items()}
        return states, {k: v.copy() for k, v in self.bus.arrays.items()}

    def _restore(self, saved):
        states, arrays = saved
        for n, s in self.slaves.items():
            s._call("fmi2SetFMUstate", s._fmu.setFMUstate, states[n])
        for k, v in arrays.items():
            self.bus.arrays[k][:] = v

    def _free(self, saved):
        for n, s in self.slaves.items():
            s._call("fmi2FreeFMUstate", s._fmu.freeFMUstate, saved[0][n])

    def _loop_controlled(self):
        """The step-doubling loop from the start row to the stop time."""
        self.loop_used = "step control"
        exp, control = self.system.experiment, self.system.experiment.step_control
        refuse(self)
        connected, real = self._connected_slots(), self.bus.arrays["Real"]
        t, h = exp.start_time, min(max(exp.step, control.min_step), control.max_step)
        self.step_report = report = {"tolerance": control.tolerance, "accepted": 0,
                                     "rejected": 0, "forced": 0, "min_step": None,
                                     "max_step": None, "steps": []}
        if self.pacer is not None:
            self.pacer.start()
        while t < exp.stop_time:
            if self.stop_requested:
                raise MasterError(f"{self.stop_requested} at t={t:.9g} s")
            h = self._last_step(t, h)
            error = self._try_step(t, h, connected, real)
            accepted = error <= 1.0 or h <= control.min_step
            report["accepted" if accepted else "rejected"] += 1
            if len(report["steps"]) < LISTED:
                report["steps"].append([t, h, error, accepted])
            if accepted:
                report["forced"] += error > 1.0
                t = exp.stop_time if t + h >= exp.stop_time else t + h
                self._accepted(t, h, report)
            h *= min(2.0, max(0.2, 0.9 / math.sqrt(max(error, 1e-12))))
            h = min(max(h, control.min_step), control.max_step)

    def _connected_slots(self):
        """The Real bus slots of the connected outputs: what the error compares."""
        slots = {self.slot[(c.source, c.source_variable)]
                 for c in self.system.connections}
        return np.array(sorted(i for kind, i in slots if kind == "Real"), dtype=np.intp)

    def _last_step(self, t, h):
        """h, or what is left to the stop time (the whole of it when within 1e-3
        of h, so that no sliver of a step is left)."""
        left = self.system.experiment.stop_time - t
        return left if h >= left * (1 - 1e-3) else h

    def _try_step(self, t, h, connected, real):
        """The error of one step against two half steps; the FMUs are left after
        the two half steps if it is at most 1, else back at t."""
        saved = self._save()
        try:
            self._macro_step(t, h)
            full = real[connected].copy()
            self._restore(saved)
            self._macro_step(t, h / 2)
            self._macro_step(t + h / 2, h / 2)
            half = real[connected]
            tolerance = self.system.experiment.step_control.tolerance
            error = float(np.max(np.abs(half - full) / (
                tolerance * np.maximum(1.0, np.abs(half))), initial=0.0))
            if not math.isfinite(error):
                error = math.inf        # rejected, and the step cut by 5
            if not error <= 1.0 and h > self.system.experiment.step_control.min_step:
                self._restore(saved)
            return error
        finally:
            self._free(saved)

    def _accepted(self, t, h, report):
        self.time = t
        for slave in self.slaves.values():
            slave.time = t
        self._refuse_non_finite()
        self.recorder.sample(t)
        low, high = report["min_step"], report["max_step"]
        report["min_step"] = h if low is None else min(low, h)
        report["max_step"] = h if high is None else max(high, h)
        if self.pacer is not None:
            self.pacer.pace(t, self._stopping)
