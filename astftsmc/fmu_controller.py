"""What every controller FMU shares: the port contract's inputs and torques, the
continuous-time state integrated with RK4 inside the FMU, and input interpolation.

A subclass declares its gains and diagnostics and provides ``law(meas, ref, x)``
returning ((u_phi, u_theta, u_psi), (s_phi, s_theta, s_psi), state derivative),
``start_state(meas)`` and ``parameter_problems()``. Bundled into each FMU with the
equations (see fmus/build.py).
"""

from .control import AXES
from .fmu_support import DeclaredSlave
from .integrate import rk4_step, substeps
from pythonfmu.variables import Integer

MEASURED = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")
REFERENCE = tuple(f"{ax}_ref" for ax in AXES) + tuple(f"d{ax}_ref" for ax in AXES) \
    + tuple(f"dd{ax}_ref" for ax in AXES)

#: input_interpolation values
HOLD, RAMP_FROM_PREVIOUS, EXTRAPOLATE = 0, 1, 2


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

    def __init__(self, J, **kwargs):
        super().__init__(**kwargs)
        self._state = None        # None until initialization ends
        self._frozen = None       # the parameters, fixed at the end of initialization
        self._cache = None        # (u, s) for the current inputs and state
        self._last_inputs = None  # (time, inputs) of the previous communication point
        self._start_time = 0.0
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
        for name in MEASURED:
            self.declare(name, "input", f"measured {name}",
                         "rad" if name in AXES else "rad/s", start=0.0,
                         setter=self._input_setter(name))
        for name, unit in zip(REFERENCE, ("rad",) * 3 + ("rad/s",) * 3 + ("rad/s2",) * 3):
            self.declare(name, "input", f"reference {name}", unit, start=0.0,
                         setter=self._input_setter(name))
        for i, ax in enumerate(AXES):
            self.declare(f"u_{ax}", "output", f"control torque about the {ax} body axis",
                         "N.m", depends_on=self.torque_dependencies[ax],
                         getter=lambda i=i: self._outputs()[0][i])
        if self.sliding_variable:
            for i, ax in enumerate(AXES):
                self.declare(f"s_{ax}", "output", f"{self.sliding_variable} for {ax}",
                             "rad/s", depends_on=(ax, f"d{ax}", f"{ax}_ref", f"d{ax}_ref"),
                             getter=lambda i=i: self._outputs()[1][i])

    # -- for subclasses ------------------------------------------------------------

    def state_output(self, name, index, description, unit=None, transform=None):
        """An output that is component ``index`` of the state (optionally mapped)."""
        if transform is None:
            getter = lambda: self._x()[index]  # noqa: E731
        else:
            getter = lambda: transform(self._x()[index])  # noqa: E731
        self.declare(name, "output", description, unit, getter=getter)

    def law(self, meas, ref, x):
        raise NotImplementedError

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

    def _input_setter(self, name):
        def set_input(value):
            setattr(self, name, value)
            self._cache = None
        return set_input

    def _inputs(self):
        return tuple(getattr(self, n) for n in MEASURED + REFERENCE)

    def _x(self):
        if self._state is None:
            return self.start_state(self._inputs()[:6])
        return self._state

    def _outputs(self):
        if self._cache is None or self._state is None:
            v = self._inputs()
            u, s, _ = self.law(v[:6], v[6:], self._x())
            self._cache = (u, s)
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
        if problems:
            self.refuse(problems)
        self._frozen = self.freeze()
        self._state = self._x()
        self._cache = None
        self._last_inputs = (self._start_time, self._inputs())

    def _input_ramp(self, t, step):
        """(inputs at t, their slope) over the step, by ``input_interpolation``.

        Held inputs make a high-order sliding-mode observer chase a staircase: its
        fractional powers react to the jump at every communication point. A ramp keeps
        the measurement consistent with x1' = x2 + d1 to second order.
        """
        current = self._inputs()
        t_last, last = self._last_inputs
        mode = self.input_interpolation
        if mode == RAMP_FROM_PREVIOUS:
            return last, tuple((c - p) / step for p, c in zip(last, current))
        if mode == EXTRAPOLATE and t > t_last:
            return current, tuple((c - p) / (t - t_last) for p, c in zip(last, current))
        return current, (0.0,) * len(current)

    def do_step(self, current_time, step_size):
        n = substeps(step_size, self.internal_step)
        h = step_size / n
        start, slope = self._input_ramp(current_time, step_size)
        held = not any(slope)
        law = self.law

        def rates(tau, x):
            v = start if held else tuple(a + tau * b for a, b in zip(start, slope))
            return law(v[:6], v[6:], x)[2]

        x = self._state
        for k in range(n):
            x = rk4_step(rates, k * h, x, h)   # tau: time since the step's start
        self._state = x
        self._cache = None
        self._last_inputs = (current_time, self._inputs())
        return True
