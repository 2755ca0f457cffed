"""ASTFTSMC: the paper's observer-based controller (eqs. 6-11) as an FMI 2.0 CS FMU.

The finite-time disturbance observer and the adaptive super-twisting law form one
continuous-time block, integrated inside the FMU with fixed-step RK4 at
``internal_step`` (inputs held, ramped or extrapolated over the communication step:
``input_interpolation``). The torques and sliding variables are algebraic in the
inputs (direct feedthrough: recomputed from the inputs set at the current instant);
gains and estimates are states.

Sampled data: the plant holds the torque output at a communication point over the
step, while the law runs on inside it. ``observer_torque`` chooses what channel 2 of
the observer is told the plant's acceleration is: "commanded" (the paper's law, the
default; d2_hat then estimates the lumped matched disturbance d2 + d2_hold and the
law compensates the hold too) or "applied" (the acceleration of the held torque;
d2_hat estimates d2 alone). The outputs ``d2_hold_*`` are the held torque's
acceleration error over the last step (step mean, controller's model), so a host
that records d2 can form the lumped disturbance d2 + d2_hold that d2_hat follows.
"""

from astftsmc.control import (AXES, OBSERVER_TORQUES, ASTFTSMCGains, gain_problems,
                              initial_state, super_twisting_gain)
from astftsmc.fmu_controller import ControllerSlave
from astftsmc.paper import CASE2
from astftsmc.step_kernels import ASTFTSMC_LAW, D2_HOLD
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.variables import Boolean, String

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


class ASTFTSMC(ControllerSlave):
    author = "astftsmc-fmi"
    description = ("Observer-based adaptive super-twisting non-singular fast terminal "
                   "sliding mode attitude controller (ASTFTSMC), paper eqs. 6-11")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)
    sliding_variable = "sliding variable s (eq. 7)"
    law_id = ASTFTSMC_LAW

    def __init__(self, **kwargs):
        super().__init__(CASE2.J_controller, **kwargs)
        for name, value in CASE2.gains._asdict().items():
            self.parameter(name, value, _GAIN_DOCS[name])
        for ax, value in zip(AXES, CASE2.K1_0):
            self.parameter(f"K1_{ax}0", value, f"initial adaptive gain K1 for {ax}")
        self.parameter("observer_feedback", True, "feed the observer estimates back "
                       "into s and U (false: estimates are computed but unused)",
                       kind=Boolean)
        self.declare("observer_torque", "parameter", 'what channel 2 of the observer '
                     'is told the plant\'s acceleration is while the torque of the '
                     'communication point is held: "commanded" (the law\'s commanded '
                     'acceleration, the paper\'s law: d2_hat estimates d2 + d2_hold '
                     'and the hold is compensated) or "applied" (that of the held '
                     'torque: d2_hat estimates d2 alone)', start="commanded",
                     kind=String)
        for i, ax in enumerate(AXES):
            self.state_output(f"K1_{ax}", 7 * i + 6, f"adaptive gain K1 for {ax} (eq. 10)")
        for i, ax in enumerate(AXES):
            self.state_output(f"K2_{ax}", 7 * i + 6, f"super-twisting gain K2 = 2 rho1 "
                              f"eps K1 for {ax} (eq. 11)", transform=lambda K1, gains:
                              super_twisting_gain(K1, gains.rho1, gains.eps))
        for i, ax in enumerate(AXES):
            self.state_output(f"d1_hat_{ax}", 7 * i + 1, f"estimate of the mismatched "
                              f"disturbance d1 on {ax} (z11, eq. 6)", "rad/s")
        for i, ax in enumerate(AXES):
            self.state_output(f"d2_hat_{ax}", 7 * i + 4, f"estimate of the matched "
                              f"disturbance d2 on {ax} (z21, eq. 6)", "rad/s2")
        for i, ax in enumerate(AXES):
            self.state_output(f"d2_hold_{ax}", D2_HOLD + i, f"acceleration error of the "
                              f"held torque on {ax}, mean over the last communication "
                              f"step (f + g u_held minus what observer channel 2 is "
                              f"told, controller's model; 0 with observer_torque "
                              f"applied): d2_hat estimates d2 + d2_hold", "rad/s2")

    def freeze(self):
        gains = ASTFTSMCGains(**{n: getattr(self, n) for n in ASTFTSMCGains._fields})
        return (gains, (self.Jxx, self.Jyy, self.Jzz), bool(self.observer_feedback),
                self.observer_torque)

    def start_state(self, meas):
        # Spec (assumed): z10 = x1(0), z20 = x2(0) from the measurement at start.
        # and d2_hold = 0: no step held yet
        return initial_state(*meas, self.K1_phi0, self.K1_theta0, self.K1_psi0) \
            + (0.0, 0.0, 0.0)

    def parameter_problems(self):
        gains, J, _, observer_torque = self.freeze()
        problems = gain_problems(gains, *J)
        problems += [f"K1_{ax}0={v!r} must be a non-negative gain"
                     for ax, v in zip(AXES, (self.K1_phi0, self.K1_theta0, self.K1_psi0))
                     if not v >= 0.0]
        if observer_torque not in OBSERVER_TORQUES:
            problems.append(f"observer_torque={observer_torque!r} must be "
                            + " or ".join(map(repr, OBSERVER_TORQUES)))
        return problems
