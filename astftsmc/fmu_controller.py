"""What every controller FMU shares: the port contract's inputs and torques, the
continuous-time state integrated with RK4 inside the FMU, and input interpolation.

A subclass names its law (``law_id``, one of astftsmc.step_kernels' laws), declares
its gains and diagnostics and provides ``freeze()`` (the law's gains and J, and for
ASTFTSMC the observer switch: the arguments of step_kernels.law_parameters),
``start_state(meas)`` and ``parameter_problems()``. The step and the outputs are
step_kernels.controller_step / controller_outputs, compiled or Python (parameter
``kernel``). Bundled into each FMU with the equations (see fmus/build.py).
"""

from operator import attrgetter, itemgetter

from .control import AXES
from .fmu_support import DeclaredSlave
from .step_kernels import (EXTRAPOLATE, HOLD, PYTHON, RAMP_FROM_PREVIOUS,
                           law_parameters)
from pythonfmu.variables import Integer

MEASURED = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")
REFERENCE = tuple(f"{ax}_ref" for ax in AXES) + tuple(f"d{ax}_ref" for ax in AXES) \
    + tuple(f"dd{ax}_ref" for ax in AXES)

_READ_INPUTS = attrgetter(*MEASURED, *REFERENCE)


def axis_references(*axes):
    return tuple(f"{d}{ax}_ref" for ax in axes for d in ("", "d", "dd"))


#: Structural dependencies of U = N x2 + J Psi a: u_phi mixes the phi and psi
#: commanded accelerations, u_theta and u_psi the theta and psi ones; N x2 and Psi
#: need every measured angle and rate.
MODEL_BASED_TORQUE_DEPENDENCIES = {
    "phi": MEASURED + axis_references("phi", "psi"),
    "theta": MEASURED + axis_references("theta", "psi"),
    "psi": MEASURED + axis_references("theta", "psi")}


class ControllerSlave(DeclaredSlave):
    """Subclasses set ``torque_dependencies`` and ``sliding_variable`` (a description,
    or None for no s_* outputs), call ``super().__init__`` first, then declare their
    parameters and diagnostics with :meth:`state_output`."""

    torque_dependencies = MODEL_BASED_TORQUE_DEPENDENCIES
    sliding_variable = "sliding variable s"
    law_id = None                 # set by subclasses: step_kernels.ASTFTSMC_LAW ...

    def __init__(self, J, **kwargs):
        super().__init__(**kwargs)
        self._state = None        # None until initialization ends
        self._frozen = None       # the parameters, fixed at the end of initialization
        self._params = None       # ... and flat, as the kernels take them
        self._cache = None        # the output vector for the current inputs and state
        self._last_inputs = None  # (time, inputs) of the previous communication point
        self._torque_out = None   # u of the last output evaluation since the last step
        self._start_time = 0.0
        self._state_outputs = []  # (state index, transform or None), output order
        self._read_states = None  # x -> the state outputs, once initialization ends
        for name, value in zip(("Jxx", "Jyy", "Jzz"), J):
            self.parameter(name, value, f"the controller's model of {name} (may differ "
                           "from the plant's)", "kg.m2")
        self.parameter("internal_step", 1e-4, "longest RK4 step of the controller "
                       "states inside a communication step", "s")
        self.parameter("input_interpolation", HOLD, "inputs inside a communication "
                       "step: 0 held (FMI default); 1 ramp from the previous "
                       "communication point's inputs to the current ones (host sets "
                       "the inputs of the step's end, e.g. Gauss-Seidel after the "
                       "plant); 2 extrapolate the last two communication points' "
                       "inputs (host sets the inputs of the step's start, e.g. Jacobi)",
                       kind=Integer)
        self.declare_kernel()
        for name in MEASURED:
            self.declare(name, "input", f"measured {name}",
                         "rad" if name in AXES else "rad/s", start=0.0, invalidates=True)
        for name, unit in zip(REFERENCE, ("rad",) * 3 + ("rad/s",) * 3 + ("rad/s2",) * 3):
            self.declare(name, "input", f"reference {name}", unit, start=0.0,
                         invalidates=True)
        for i, ax in enumerate(AXES):
            self.declare(f"u_{ax}", "output", f"control torque about the {ax} body axis",
                         "N.m", depends_on=self.torque_dependencies[ax], vector_index=i)
        if self.sliding_variable:
            for i, ax in enumerate(AXES):
                self.declare(f"s_{ax}", "output", f"{self.sliding_variable} for {ax}",
                             "rad/s", depends_on=(ax, f"d{ax}", f"{ax}_ref", f"d{ax}_ref"),
                             vector_index=3 + i)

    # -- for subclasses ------------------------------------------------------------

    def state_output(self, name, index, description, unit=None, transform=None):
        """An output that is component ``index`` of the state, or
        ``transform(value, gains)`` of it (gains: the law's, ``freeze()[0]``)."""
        position = (6 if self.sliding_variable else 3) + len(self._state_outputs)
        self._state_outputs.append((index, transform))
        self.declare(name, "output", description, unit, vector_index=position)

    def start_state(self, meas):
        raise NotImplementedError

    def parameter_problems(self):
        return []

    def freeze(self):
        """The parameters the law uses, read once when initialization ends."""
        return None

    @property
    def frozen(self):
        return self._frozen if self._frozen is not None else self.freeze()

    # -- machinery -------------------------------------------------------------------

    def _states_reader(self, gains):
        """x -> the state outputs in declaration order, ``gains`` bound into their
        transforms: one itemgetter, then the few entries transformed (a generator
        over every output cost 2 us of the controller's 48 us step)."""
        indices = [i for i, _ in self._state_outputs]
        if len(indices) > 1:
            pick = itemgetter(*indices)
        else:                       # itemgetter of one index gives the value alone
            def pick(x):
                return tuple(x[i] for i in indices)
        transformed = [(k, t) for k, (_, t) in enumerate(self._state_outputs)
                       if t is not None]

        def read(x):
            values = list(pick(x))
            for k, transform in transformed:
                values[k] = transform(values[k], gains)
            return tuple(values)
        return read

    def inputs_changed(self):
        self._cache = None

    def _inputs(self):
        return _READ_INPUTS(self)

    def _x(self):
        if self._state is None:
            return self.start_state(self._inputs()[:6])
        return self._state

    def output_vector(self):
        """u, then s (if the law has one), then the state outputs in declaration
        order, from one kernel call; cached until an input or the state changes.
        Before initialization ends: from the parameters and start state as they are,
        with the Python kernels (no kernel is chosen yet)."""
        if self._cache is not None and self._state is not None:
            return self._cache
        if self._state is None:
            kernels, params = PYTHON, law_parameters(self.law_id, *self.freeze())
        else:
            kernels, params = self.kernels, self._params
        x = self._x()
        u, s = kernels.controller_outputs(self.law_id, params, x, self._inputs())
        read = self._read_states or self._states_reader(self.freeze()[0])
        states = read(x)
        self._cache = u + s + states if self.sliding_variable else u + states
        if self._state is not None:
            self._torque_out = u
        return self._cache

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._start_time = start_time

    def exit_initialization_mode(self):
        problems = list(self.parameter_problems())
        for name in ("Jxx", "Jyy", "Jzz"):
            if not getattr(self, name) > 0.0:
                problems.append(f"{name}={getattr(self, name)!r} must be a positive "
                                "inertia")
        if not self.internal_step > 0.0:
            problems.append(f"internal_step={self.internal_step!r} must be positive")
        if self.input_interpolation not in (HOLD, RAMP_FROM_PREVIOUS, EXTRAPOLATE):
            problems.append(f"input_interpolation={self.input_interpolation!r} must be "
                            "0, 1 or 2")
        problems += self.kernel_problems()
        if problems:
            self.refuse(problems)
        self._frozen = self.freeze()
        self._params = law_parameters(self.law_id, *self._frozen)
        self._read_states = self._states_reader(self._frozen[0])
        self._state = self._x()
        self._cache = None
        self._last_inputs = (self._start_time, self._inputs())
        self.choose_kernels()

    def do_step(self, current_time, step_size):
        # The torque held over the step is the one last output, evaluated from the
        # inputs as they were then: a Gauss-Seidel host may set the inputs of the
        # step's end (the plant stepped first) before it calls fmi2DoStep. Never
        # evaluated since the last step: the kernel takes u(state, current inputs).
        current = self._inputs()
        t_last, last = self._last_inputs
        self._state = self.kernels.controller_step(
            self.law_id, self._params, self._state, last, current,
            self.input_interpolation, current_time, t_last, step_size,
            self.internal_step, self._torque_out)
        self._cache = None
        self._torque_out = None
        self._last_inputs = (current_time, current)
        return True
