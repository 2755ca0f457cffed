"""ASTSMC: the paper's adaptive super-twisting SMC without observer (spec section 4).

s = (x2 - x1d') + c e, U = N x2 + J Psi {x1d'' - c (x2 - x1d') - K1 sig(s)^rho1 - w},
w' = K2 sig(s)^rho2, K1' as eq. 10, K2 = 2 rho1 eps K1. The paper gives no c:
c = q (assumed). Defaults: the paper's robustness test. Keeps the controller port
contract, so it swaps for ASTFTSMC with nothing else changed.
"""

from astftsmc.baselines import ASTSMCGains
from astftsmc.control import AXES, super_twisting_gain
from astftsmc.fmu_controller import ControllerSlave
from astftsmc.paper import ASTSMC_ROBUSTNESS, CASE2
from astftsmc.step_kernels import ASTSMC_LAW
from pythonfmu.default_experiment import DefaultExperiment

_DOCS = dict(c_phi="linear surface gain c for phi", c_theta="linear surface gain c "
             "for theta", c_psi="linear surface gain c for psi",
             rho1="super-twisting exponent rho1 in (0.5, 1)", om1="adaptation rate "
             "omega1 (eq. 10)", l1="adaptation constant l1 (eq. 10)", mu="adaptation "
             "boundary-layer width mu (eq. 10)", Km="lower bound Km of K1 (eq. 10)",
             eta="rate eta at which K1 grows back above Km (eq. 10)",
             eps="epsilon of K2 = 2 rho1 eps K1 (eq. 11)")


class ASTSMC(ControllerSlave):
    author = "astftsmc-fmi"
    description = "Adaptive super-twisting sliding mode attitude controller (ASTSMC)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=30.0, step_size=1e-3)
    sliding_variable = "sliding variable s = (x2 - x1d') + c e"
    law_id = ASTSMC_LAW

    def __init__(self, **kwargs):
        super().__init__(CASE2.J_controller, **kwargs)
        gains, K1_0 = ASTSMC_ROBUSTNESS
        for name, value in gains._asdict().items():
            self.parameter(name, value, _DOCS[name])
        for ax, value in zip(AXES, K1_0):
            self.parameter(f"K1_{ax}0", value, f"initial adaptive gain K1 for {ax}")
        for i, ax in enumerate(AXES):
            self.state_output(f"K1_{ax}", 2 * i + 1, f"adaptive gain K1 for {ax}")
        for i, ax in enumerate(AXES):
            self.state_output(f"K2_{ax}", 2 * i + 1, f"super-twisting gain K2 = 2 rho1 "
                              f"eps K1 for {ax}", transform=lambda K1, gains:
                              super_twisting_gain(K1, gains.rho1, gains.eps))

    def freeze(self):
        return (ASTSMCGains(**{n: getattr(self, n) for n in ASTSMCGains._fields}),
                (self.Jxx, self.Jyy, self.Jzz))

    def start_state(self, meas):
        return (0.0, self.K1_phi0, 0.0, self.K1_theta0, 0.0, self.K1_psi0)

    def parameter_problems(self):
        g = self.freeze()[0]
        problems = [] if 0.5 < g.rho1 < 1.0 else [f"rho1={g.rho1!r} must lie in (0.5, 1)"]
        problems += [f"{n}={v!r} must be a non-negative gain"
                     for n, v in list(g._asdict().items())
                     + [(f"K1_{ax}0", getattr(self, f"K1_{ax}0")) for ax in AXES]
                     if n != "rho1" and not v >= 0.0]
        return problems
