"""A model-exchange FMU (FMI 2.0, and 3.0 through FMPy's FMU3Model) as a component:
the interface of a co-simulation slave (:class:`~orchestrator.slave.Slave`:
variables by name, checked calls, the FMU's messages kept) whose ``do_step``
integrates the FMU's equations from one communication point to the next.

Between two points the FMU's continuous states are integrated by FMPy's SUNDIALS
CVODE (``fmpy.sundials.CVodeSolver``: BDF, dense Newton, root finding on the event
indicators) or by explicit Euler (``solver = "euler"``, sub-steps of ``max_step``),
as ``fmpy.simulate_fmu`` drives an ME FMU:

- time events: the integration stops at the FMU's nextEventTime;
- state events: CVODE's root finding locates the zero crossing of an event
  indicator (Euler: the end of the sub-step where its sign changed);
- step events: fmi2CompletedIntegratorStep after each integration (if the FMU
  needs it) may ask for event mode;
- at each event: fmi2EnterEventMode, fmi2NewDiscreteStates until no new discrete
  states are needed, fmi2EnterContinuousTimeMode, and the solver starts again
  from the states there.

Inputs are held over the step (zero-order hold): the master sets them at the
communication point; if any changed since the last step, the FMU goes through an
event iteration there (a discrete input may change its discrete states) and the
solver starts again (the right-hand side jumped). Outputs are those at the end of
the step. A step with more than :data:`MAX_EVENTS` events (Zeno behaviour: a
bouncing ball's bounces closing in on one instant) stops the run naming the
component and the time; so does a CVODE failure.

Settings (``Component.solver``, :data:`orchestrator.system.SOLVER_SETTINGS`): ``solver`` ("cvode" | "euler"), ``rtol`` (1e-5,
FMPy's default), ``atol`` (default: rtol times each state's nominal, FMPy's),
``max_step`` (default: (stop - start) / 50, FMPy's; Euler: the communication step).
"""

import functools
import math

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model
from fmpy.simulation import ForwardEuler

from .exchange import _Step
from .slave import ERROR, OK, FMUError, Slave, Slave3, _reached_end, model_description
from .system import SOLVER_SETTINGS

#: events within one communication step beyond which the run stops (Zeno)
MAX_EVENTS = 1000


def _close(a, b):
    return math.isclose(a, b, rel_tol=1e-9)       # as fmpy.simulate_fmu compares times


class _NoInput:
    """The input object FMPy's CVodeSolver calls: the master sets the inputs."""

    @staticmethod
    def apply(time, continuous=True, discrete=True, after_event=False):
        pass


@functools.cache
def _cvode_class():
    """FMPy's CVodeSolver with FMU failures inside its callbacks reported (ctypes
    prints and drops an exception raised in a callback: the right-hand side then
    returns -1, CVODE stops, and the failure is raised after it) and ``atol``."""
    from fmpy.sundials import CVodeSolver, CVodeSVtolerances

    class CVode(CVodeSolver):
        def __init__(self, atol=None, **kwargs):
            self.failure = None
            super().__init__(**kwargs)
            if atol is not None:
                self.npabstol[:] = atol
                CVodeSVtolerances(self.cvode_mem, self.reltol, self.abstol)

        def f(self, t, y, ydot, user_data):
            try:
                return super().f(t, y, ydot, user_data)
            except Exception as e:  # noqa: BLE001 - raised again after CVode returns
                self.failure = self.failure or e
                return -1

        def g(self, t, y, gout, user_data):
            try:
                return super().g(t, y, gout, user_data)
            except Exception as e:  # noqa: BLE001
                self.failure = self.failure or e
                return -1
    return CVode


class _Euler(ForwardEuler):
    """FMPy's explicit Euler, with the event indicators read again after an event
    (FMPy's keeps those from before it) and the time of the sub-step's end set
    before they are read."""

    def __init__(self, set_time, **kwargs):
        self.set_time, self.end = set_time, None
        get_z = kwargs["get_z"]

        def indicators(z, n):
            if self.end is not None:
                self.set_time(self.end)
            get_z(z, n)
        kwargs["get_z"] = indicators
        super().__init__(**kwargs)

    def step(self, t, t_next):
        self.end = t_next
        return super().step(t, t_next)

    def reset(self, time):
        self.end = None
        self.get_z(self._pz, self.z.size)


class ModelExchange(Slave):
    """An instantiated FMI 2.0 model-exchange FMU, stepped as a co-simulation slave."""

    FMU_CLASS, INTERFACE = FMU2Model, "modelExchange"
    #: the event iteration's FMI function, and FMPy's method for it
    DISCRETE_STATES = ("fmi2NewDiscreteStates", "newDiscreteStates")

    def __init__(self, path, instance_name=None, settings=None):
        super().__init__(path, instance_name)
        self.settings = {**SOLVER_SETTINGS, **(settings or {})}
        md = self.model_description
        self.nx = md.numberOfContinuousStates
        self.nz = md.numberOfEventIndicators
        self.needs_completed_step = bool(md.modelExchange.needsCompletedIntegratorStep)
        inputs = [v.name for v in md.modelVariables if v.causality == "input"
                  and v.type in self.CALLS and v.type != "String"]
        self._read_inputs = self.accessor(inputs)[0] if inputs else None
        self._solver = None
        self.start_time = self.stop_time = None
        #: how many events it handled (time, state, step and input events)
        self.events = 0

    def setup(self, start_time=0.0, stop_time=None):
        super().setup(start_time, stop_time)
        self.start_time, self.stop_time = start_time, stop_time

    def exit_initialization(self):
        """Exit initialization mode, settle the discrete states (event iteration, as
        after any event) and enter continuous-time mode."""
        super().exit_initialization()
        self._next_event = None
        self._update_discrete_states(self.start_time)
        self._call(f"{self.PREFIX}EnterContinuousTimeMode",
                   self._fmu.enterContinuousTimeMode)
        self._solver = self._inputs = None      # made at the first step

    # -- the solver ---------------------------------------------------------------

    def _make_solver(self, time):
        fmu, s = self._fmu, self.settings
        get_dx = (fmu.getContinuousStateDerivatives if self.fmi_version == 3
                  else fmu.getDerivatives)
        common = dict(nx=self.nx, nz=self.nz, get_x=fmu.getContinuousStates,
                      set_x=fmu.setContinuousStates, get_dx=get_dx,
                      get_z=fmu.getEventIndicators, input=_NoInput())
        if s["solver"] == "euler":
            return _Euler(set_time=fmu.setTime, **common)
        span = (self.stop_time - self.start_time) if self.stop_time is not None else math.inf
        max_step = s["max_step"] or span / 50.0
        return _cvode_class()(atol=s["atol"], get_nominals=fmu.getNominalsOfContinuousStates,
                              set_time=fmu.setTime, startTime=time, maxStep=max_step,
                              relativeTolerance=s["rtol"], **common)

    def _integrate(self, t, target):
        """One integration from t towards target: (state event, time reached)."""
        solver = self._solver
        if isinstance(solver, _Euler):
            h = self.settings["max_step"]
            end = target if h is None else min(target, t + h)
            if h is not None and _close(end, target):
                end = target
            self._fmu.setTime(t)
            found, _, reached = solver.step(t, end)
            return bool(found), reached
        try:
            found, _, reached = solver.step(t, target)
        except RuntimeError as e:
            failure = solver.failure
            if isinstance(failure, FMUError):
                raise failure from None
            if isinstance(failure, FMICallException):
                self.check(failure.status, str(failure).split(" ")[0] or "an FMI call")
            if failure is None and solver.error_info is not None:
                code, function, _, text = solver.error_info   # FMPy's message muddles them
                failure = f"CVODE's {function} failed (code {code}): {text}"
            raise FMUError(self.name, "CVode", t, ERROR,
                           self.messages + [(ERROR, str(failure or e))]) from None
        return bool(found), reached

    # -- a communication step -------------------------------------------------------

    def do_step(self, time, step):
        """Integrate from ``time`` to ``time + step`` with the inputs held, handling
        every time, state and step event on the way."""
        self.time, end = time, time + step
        if self._solver is None:
            self._solver = self._make_solver(time)
            self._inputs = self._current_inputs()
        elif self._inputs_changed():
            self._event(time, time, end)
        t, events = time, 0
        while t < end and not _close(t, end):
            target, timed = end, False
            if self._next_event is not None and (self._next_event < end or
                                                  _close(self._next_event, end)):
                target, timed = self._next_event, True
            if _close(target, end):
                target = end
            state_event, t = self._integrate(t, target)
            self._call(f"{self.PREFIX}SetTime", self._fmu.setTime, t)
            step_event = self._completed_step(t, time, end)
            timed = timed and (_close(t, target) or t >= target)
            if state_event or timed or step_event:
                events += 1
                if events > MAX_EVENTS:
                    raise FMUError(self.name, "do_step", t, ERROR, self.messages + [(
                        ERROR, f"more than {MAX_EVENTS} events between t={time:.9g} s and "
                        f"t={end:.9g} s (Zeno behaviour?): the run stops at t={t:.9g} s")])
                self._event(t, time, end)
        self.time = end

    def _completed_step(self, t, start, end):
        """fmi2CompletedIntegratorStep (if the FMU needs it): whether it asks for event
        mode; a request to terminate ends the run there."""
        if not self.needs_completed_step:
            return False
        call = f"{self.PREFIX}CompletedIntegratorStep"
        enter, terminate = self._call(call, self._fmu.completedIntegratorStep)
        if terminate:
            self._terminate_request(call, t, start, end)
        return enter

    def _event(self, t, start, end):
        """Event mode at t: the discrete states settled, then continuous time again
        and the solver restarted from the states there."""
        self.time = t
        self._call(f"{self.PREFIX}EnterEventMode", self._fmu.enterEventMode)
        self._update_discrete_states(t, start, end)
        self._call(f"{self.PREFIX}EnterContinuousTimeMode",
                   self._fmu.enterContinuousTimeMode)
        self._solver.reset(t)
        self._inputs = self._current_inputs()
        self.events += 1

    def _update_discrete_states(self, t, start=None, end=None):
        """fmi2NewDiscreteStates (fmi3UpdateDiscreteStates) until no new discrete
        states are needed; keeps the next time event; a request to terminate ends
        the run at t."""
        call, update = self.DISCRETE_STATES
        for _ in range(MAX_EVENTS):
            needed, terminate, _, _, defined, next_time = self._call(
                call, getattr(self._fmu, update))
            if terminate:
                self._terminate_request(call, t, start, end)
            if not needed:
                self._next_event = next_time if defined else None
                return
        raise FMUError(self.name, call, t, ERROR, self.messages + [(
            ERROR, f"the event iteration did not settle in {MAX_EVENTS} iterations")])

    def _terminate_request(self, call, t, start, end):
        messages, self.messages = self.messages, []
        e = FMUError(self.name, call, start if start is not None else t, OK, messages)
        e.terminate_request, e.reached = True, t
        e.completed = _reached_end(t, start, end)
        raise e

    def _current_inputs(self):
        return None if self._read_inputs is None else list(self._read_inputs())

    def _inputs_changed(self):
        return self._read_inputs is not None and self._current_inputs() != self._inputs

    def reset(self):
        self._solver = None
        self.events = 0
        return super().reset()

    def free(self):
        self._solver = None          # CVodeFree before the instance goes
        super().free()


class ModelExchange3(ModelExchange, Slave3):
    """An instantiated FMI 3.0 model-exchange FMU (FMPy's FMU3Model), stepped as
    :class:`ModelExchange` steps an FMI 2.0 one: Float64, Int32, Boolean and String
    variables (Slave3's), no clocks."""

    FMU3_CLASS, INSTANTIATE = "FMU3Model", "fmi3InstantiateModelExchange"
    DISCRETE_STATES = ("fmi3UpdateDiscreteStates", "updateDiscreteStates")


def component(comp):
    """The model-exchange slave of a :class:`~orchestrator.system.Component`, by its
    FMU's FMI version."""
    fmi3 = (model_description(comp.fmu).fmiVersion or "").startswith("3.")
    return (ModelExchange3 if fmi3 else ModelExchange)(comp.fmu, comp.name, comp.solver)


class StepME(_Step):
    """The master's step of a model-exchange component: :meth:`ModelExchange.do_step`
    from t_(k+1-m) over m base steps. Its integration runs in Python (no C
    operation): a system with a model-exchange component runs the Python loop."""

    def __init__(self, slave, multiple, grid):
        self.slave, self.m, self.grid = slave, multiple, grid

    def run(self, k):
        t = self.grid.time(k + 1 - self.m)
        self.slave.do_step(t, self.grid.time(k + 1) - t)

    def c_op(self, keep):
        return None
