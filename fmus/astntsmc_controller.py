"""ASTNTSMC: adaptive super-twisting non-singular terminal SMC (spec section 4), the
paper's ref. 1 in the STANDARD LITERATURE FORM: the original authors' exact law was
not available.

s = e + (1/beta) sig(ed)^(p/q), ed = x2 - x1d',
U = N x2 + J Psi {x1d'' - beta (q/p) sig(ed)^(2 - p/q) - alpha sig(s)^(1/2) + nu},
nu' = -2 eps alpha sign(s), alpha adapted by the law of K1 (eq. 10).
Gains tuned to the paper's own rows of it, not against the proposed controller:
beta, mu, Km and eps chosen by `tune` so that its MSE and EV match the paper's
Table 2 and 3 rows (astftsmc.paper.ASTNTSMC_TUNED, docs/tuning.md); om1, l1, eta and
alpha(0) = K1(0) are the case's ASTFTSMC ones. Defaults: the paper's Case 2 (before
issue 24 the rule of astftsmc.baselines.astntsmc_beta, kept as
astftsmc.paper.astntsmc_rule_settings). Outputs K1_* = alpha and
K2_* = 2 eps alpha keep the controller port contract.
"""

from astftsmc.baselines import ASTNTSMCGains
from astftsmc.control import AXES
from astftsmc.fmu_controller import ControllerSlave
from astftsmc.paper import CASE2, astntsmc_settings
from astftsmc.step_kernels import ASTNTSMC_LAW
from pythonfmu.default_experiment import DefaultExperiment

_DOCS = dict(beta_phi="terminal surface gain beta for phi", beta_theta="terminal "
             "surface gain beta for theta", beta_psi="terminal surface gain beta for psi",
             p_over_q="terminal exponent p/q, 1 < p/q < 2 (p > q odd)",
             om1="adaptation rate omega1 (eq. 10)", l1="adaptation constant l1 (eq. 10)",
             mu="adaptation boundary-layer width mu (eq. 10)", Km="lower bound Km of "
             "alpha (eq. 10)", eta="rate eta at which alpha grows back above Km",
             eps="epsilon of the super-twisting gain 2 eps alpha")


class ASTNTSMC(ControllerSlave):
    author = "astftsmc-fmi"
    description = ("Adaptive super-twisting non-singular terminal sliding mode attitude "
                   "controller (ASTNTSMC), standard literature form (the original "
                   "authors' exact law was not available)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)
    sliding_variable = "sliding variable s = e + (1/beta) sig(ed)^(p/q)"
    law_id = ASTNTSMC_LAW

    def __init__(self, **kwargs):
        super().__init__(CASE2.J_controller, **kwargs)
        gains, alpha0 = astntsmc_settings(CASE2)
        for name, value in gains._asdict().items():
            self.parameter(name, value, _DOCS[name])
        for ax, value in zip(AXES, alpha0):
            self.parameter(f"alpha_{ax}0", value, f"initial adaptive gain alpha for {ax}")
        for i, ax in enumerate(AXES):
            self.state_output(f"K1_{ax}", 2 * i + 1, f"adaptive gain alpha for {ax}")
        for i, ax in enumerate(AXES):
            self.state_output(f"K2_{ax}", 2 * i + 1, f"super-twisting gain 2 eps alpha "
                              f"for {ax}", transform=lambda alpha, gains:
                              2.0 * gains.eps * alpha)

    def freeze(self):
        return (ASTNTSMCGains(**{n: getattr(self, n) for n in ASTNTSMCGains._fields}),
                (self.Jxx, self.Jyy, self.Jzz))

    def start_state(self, meas):
        return (0.0, self.alpha_phi0, 0.0, self.alpha_theta0, 0.0, self.alpha_psi0)

    def parameter_problems(self):
        g = self.freeze()[0]
        problems = [] if 1.0 < g.p_over_q < 2.0 else [
            f"p_over_q={g.p_over_q!r} must lie in (1, 2)"]
        problems += [f"{n}={v!r} must be positive" for n, v in
                     (("beta_phi", g.beta_phi), ("beta_theta", g.beta_theta),
                      ("beta_psi", g.beta_psi)) if not v > 0.0]
        problems += [f"{n}={v!r} must be a non-negative gain"
                     for n, v in list(g._asdict().items())[4:]
                     + [(f"alpha_{ax}0", getattr(self, f"alpha_{ax}0")) for ax in AXES]
                     if not v >= 0.0]
        return problems
