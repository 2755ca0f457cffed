"""ASTFTSMC: the paper's observer-based controller (eqs. 6-11) as an FMI 2.0 CS FMU.

The finite-time disturbance observer and the adaptive super-twisting law form one
continuous-time block, integrated inside the FMU with fixed-step RK4 at
``internal_step``, inputs held over the communication step. The torques and sliding
variables are algebraic in the inputs (direct feedthrough: they are recomputed from the
inputs set at the current instant); gains and estimates are states.
"""

from astftsmc.control import (AXES, ASTFTSMCGains, astftsmc_law,
                              gain_problems, initial_state, super_twisting_gain)
from astftsmc.fmu_support import DeclaredSlave
from astftsmc.integrate import rk4_step, substeps
from astftsmc.paper import CASE2
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.variables import Boolean, Integer

MEASURED = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")
REFERENCE = tuple(f"{ax}_ref" for ax in AXES) + tuple(f"d{ax}_ref" for ax in AXES) \
    + tuple(f"dd{ax}_ref" for ax in AXES)


#: input_interpolation values
HOLD, RAMP_FROM_PREVIOUS, EXTRAPOLATE = 0, 1, 2


def _axis_refs(*axes):
    return tuple(f"{d}{ax}_ref" for ax in axes for d in ("", "d", "dd"))


#: Structural dependencies (U = N x2 + J Psi a): u_phi mixes the phi and psi
#: commanded accelerations, u_theta and u_psi the theta and psi ones; N x2 and Psi
#: need every measured angle and rate.
TORQUE_DEPENDENCIES = {"phi": MEASURED + _axis_refs("phi", "psi"),
                       "theta": MEASURED + _axis_refs("theta", "psi"),
                       "psi": MEASURED + _axis_refs("theta", "psi")}

_GAIN_DOCS = {
    "lam": "surface gain lambda of the fast terminal term (eq. 7)",
    "a": "surface exponent a: the terminal term is sig(e)^(1/a) (eq. 7), 0 < a < 1",
    "q_phi": "linear surface gain q for phi (eq. 7)",
    "q_theta": "linear surface gain q for theta (eq. 7)",
    "q_psi": "linear surface gain q for psi (eq. 7)",
    "rho1": "super-twisting exponent rho1 in (0.5, 1); rho2 = 2 rho1 - 1 (eqs. 8-9)",
    "om1": "adaptation rate omega1 (eq. 10)",
    "l1": "adaptation constant l1 (eq. 10)",
    "mu": "adaptation boundary-layer width mu on |s| (eq. 10)",
    "Km": "lower bound Km of K1 (eq. 10)",
    "eta": "rate eta at which K1 grows back above Km (eq. 10)",
    "eps": "epsilon of K2 = 2 rho1 eps K1 (eq. 11)",
    "l10": "observer gain lambda_0^1 (eq. 6)",
    "l11": "observer gain lambda_1^1 (eq. 6)",
    "l12": "observer gain lambda_2^1 (eq. 6)",
    "l20": "observer gain lambda_0^2 (eq. 6)",
    "l21": "observer gain lambda_1^2 (eq. 6)",
    "L1": "observer Lipschitz constant L of channel 1 (eq. 6)",
    "L2": "observer Lipschitz constant L of channel 2 (eq. 6)",
}


class ASTFTSMC(DeclaredSlave):
    author = "astftsmc-fmi"
    description = ("Observer-based adaptive super-twisting non-singular fast terminal "
                   "sliding mode attitude controller (ASTFTSMC), paper eqs. 6-11")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in CASE2.gains._asdict().items():
            self.parameter(name, value, _GAIN_DOCS[name])
        for ax, value in zip(AXES, CASE2.K1_0):
            self.parameter(f"K1_{ax}0", value, f"initial adaptive gain K1 for {ax}")
        for name, value in zip(("Jxx", "Jyy", "Jzz"), CASE2.J_controller):
            self.parameter(name, value, f"the controller's model of {name} (may differ "
                           "from the plant's)", "kg.m2")
        self.parameter("observer_feedback", True, "feed the observer estimates back "
                       "into s and U (false: estimates are computed but unused)",
                       kind=Boolean)
        self.parameter("internal_step", 1e-4, "longest RK4 step of the observer and "
                       "controller states inside a communication step", "s")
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
                         "N.m", depends_on=TORQUE_DEPENDENCIES[ax],
                         getter=lambda i=i: self._outputs()[0][i])
        for i, ax in enumerate(AXES):
            self.declare(f"s_{ax}", "output", f"sliding variable s for {ax} (eq. 7)",
                         "rad/s", depends_on=(ax, f"d{ax}", f"{ax}_ref", f"d{ax}_ref"),
                         getter=lambda i=i: self._outputs()[1][i])
        for i, ax in enumerate(AXES):
            self.declare(f"K1_{ax}", "output", f"adaptive gain K1 for {ax} (eq. 10)",
                         getter=lambda i=i: self._x()[7 * i + 6])
        for i, ax in enumerate(AXES):
            self.declare(f"K2_{ax}", "output", f"super-twisting gain K2 = 2 rho1 eps K1 "
                         f"for {ax} (eq. 11)",
                         getter=lambda i=i: super_twisting_gain(self._x()[7 * i + 6],
                                                                self.rho1, self.eps))
        for i, ax in enumerate(AXES):
            self.declare(f"d1_hat_{ax}", "output", f"estimate of the mismatched "
                         f"disturbance d1 on {ax} (z11, eq. 6)", "rad/s",
                         getter=lambda i=i: self._x()[7 * i + 1])
        for i, ax in enumerate(AXES):
            self.declare(f"d2_hat_{ax}", "output", f"estimate of the matched "
                         f"disturbance d2 on {ax} (z21, eq. 6)", "rad/s2",
                         getter=lambda i=i: self._x()[7 * i + 4])
        self._state = None     # None until initialization ends
        self._gains = None
        self._cache = None     # (u, s) for the current inputs and state
        self._last_inputs = None  # (time, inputs) of the previous communication point
        self._start_time = 0.0

    def _input_setter(self, name):
        def set_input(value):
            setattr(self, name, value)
            self._cache = None
        return set_input

    def _measured(self):
        return tuple(getattr(self, n) for n in MEASURED)

    def _reference(self):
        return tuple(getattr(self, n) for n in REFERENCE)

    def _current_gains(self):
        return ASTFTSMCGains(**{n: getattr(self, n) for n in ASTFTSMCGains._fields})

    def _x(self):
        if self._state is None:
            # Spec (assumed): z10 = x1(0), z20 = x2(0) from the measurement at start.
            return initial_state(*self._measured(), self.K1_phi0, self.K1_theta0,
                                 self.K1_psi0)
        return self._state

    def _law(self, x):
        g = self._gains or self._current_gains()
        return astftsmc_law(*self._measured(), self._reference(), x, g,
                            self.Jxx, self.Jyy, self.Jzz, bool(self.observer_feedback))

    def _outputs(self):
        if self._cache is None or self._state is None:
            u, s, _ = self._law(self._x())
            self._cache = (u, s)
        return self._cache

    def exit_initialization_mode(self):
        problems = gain_problems(self._current_gains(), self.Jxx, self.Jyy, self.Jzz)
        problems += [f"K1_{ax}0={v!r} must be a non-negative gain"
                     for ax, v in zip(AXES, (self.K1_phi0, self.K1_theta0, self.K1_psi0))
                     if not v >= 0.0]
        if not self.internal_step > 0.0:
            problems.append(f"internal_step={self.internal_step!r} must be positive")
        if self.input_interpolation not in (HOLD, RAMP_FROM_PREVIOUS, EXTRAPOLATE):
            problems.append(f"input_interpolation={self.input_interpolation!r} must be "
                            "0, 1 or 2")
        if problems:
            self.refuse(problems)
        self._gains = self._current_gains()
        self._state = self._x()
        self._cache = None
        self._last_inputs = (self._start_time, self._measured() + self._reference())

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._start_time = start_time

    def _input_ramp(self, t, step):
        """(inputs at t, their slope) over the step, by ``input_interpolation``.

        Held inputs make the observer chase a staircase: its sig()^(2/3) and sqrt
        terms react to the jump at every communication point, and v11 (fed back into
        U) converges only like step^(5/9). A ramp keeps the measurement consistent
        with the observer's model x1' = x2 + d1 to second order.
        """
        current = self._measured() + self._reference()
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
        g, J = self._gains, (self.Jxx, self.Jyy, self.Jzz)
        feedback = bool(self.observer_feedback)
        held = not any(slope)

        def rates(tau, x):
            v = start if held else tuple(a + tau * b for a, b in zip(start, slope))
            return astftsmc_law(*v[:6], v[6:], x, g, *J, feedback)[2]

        x = self._state
        for k in range(n):
            x = rk4_step(rates, k * h, x, h)   # tau: time since the step's start
        self._state = x
        self._cache = None
        self._last_inputs = (current_time, self._measured() + self._reference())
        return True
