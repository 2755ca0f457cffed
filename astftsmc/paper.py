"""The paper's simulation settings and published results (spec section 5).

Each case is a :class:`ClosedLoopCase`: everything the closed loop needs, in the
paper's terms. Values marked *assumed* in the spec are fields like any other, so a
study can change them. The FMU scenarios and the monolithic reference are both built
from these objects, so the paper's numbers are written down once.
"""

from dataclasses import dataclass, replace
from math import pi

from .baselines import ASTNTSMCGains, ASTSMCGains, astntsmc_beta, pid_gains
from .control import ASTFTSMCGains
from .signals import DisturbanceProfile, Harmonic

#: Table 1: inertia of the quadrotor (kg m^2); only J enters the attitude loop.
J_PAPER = (0.0552, 0.0552, 0.1104)

_NONE = DisturbanceProfile()


@dataclass(frozen=True)
class ClosedLoopCase:
    """One closed-loop experiment: plant, controller, reference and disturbances."""
    name: str
    gains: ASTFTSMCGains
    K1_0: tuple                    # initial adaptive gains (phi, theta, psi)
    x1_0: tuple                    # initial angles (rad)
    references: tuple              # three Harmonic, one per axis
    d1: tuple = (_NONE, _NONE, _NONE)   # mismatched disturbance per axis (rad/s)
    d2: tuple = (_NONE, _NONE, _NONE)   # matched disturbance per axis (rad/s^2)
    x2_0: tuple = (0.0, 0.0, 0.0)  # initial rates (assumed 0)
    J_plant: tuple = J_PAPER
    J_controller: tuple = J_PAPER
    observer_feedback: bool = True
    stop_time: float = 20.0

    def replace(self, **changes):
        return replace(self, **changes)


def _same(profile):
    return (profile, profile, profile)


_CASE_GAINS = ASTFTSMCGains(lam=10.0, a=9.0 / 11.0, q_phi=5.0, q_theta=3.0, q_psi=4.0,
                            rho1=0.8, om1=6.0, l1=2.0, mu=0.05, Km=0.8, eta=0.8,
                            eps=0.1)

#: Case 1: matched disturbance only, small sinusoidal reference.
CASE1 = ClosedLoopCase(
    name="case1",
    gains=_CASE_GAINS,
    K1_0=(3.5, 5.0, 5.5),
    x1_0=(0.0, 0.1, 0.1),
    references=(Harmonic(amplitude=0.1, phase=pi / 2),   # 0.1 cos t
                Harmonic(amplitude=0.1),                 # 0.1 sin t
                Harmonic(amplitude=0.1)),                # 0.1 sin t
    d2=_same(DisturbanceProfile(amplitude=0.01, omega=4.0)),
)

#: Case 2: as Case 1 with d2 = 0.05 cos t and the mismatched d1 = 0.05 sin t.
CASE2 = CASE1.replace(
    name="case2",
    d1=_same(DisturbanceProfile(amplitude=0.05)),
    d2=_same(DisturbanceProfile(amplitude=0.05, phase=pi / 2)),
)

#: Robustness test: large reference, disturbance amplitude stepping 0 -> 0.1 -> 0.5.
ROBUSTNESS = ClosedLoopCase(
    name="robustness",
    gains=ASTFTSMCGains(lam=8.0, a=9.0 / 11.0, q_phi=5.0, q_theta=2.0, q_psi=1.0,
                        rho1=0.8, om1=6.0, l1=2.0, mu=0.05, Km=0.8, eta=0.8, eps=0.1),
    K1_0=(6.0, 8.0, 8.0),
    x1_0=(1.0, 0.5, 1.0),
    references=(Harmonic(amplitude=1.0),                 # sin t
                Harmonic(amplitude=1.0, phase=pi / 2),   # cos t
                Harmonic(amplitude=1.0)),                # sin t
    d2=_same(DisturbanceProfile(amplitude=0.0, schedule=((10.0, 0.1), (20.0, 0.5)))),
    stop_time=30.0,
)

CASES = {c.name: c for c in (CASE1, CASE2, ROBUSTNESS)}

#: Robustness test, ASTSMC: the ASTFTSMC settings with eps = 1, K1(0) = (3, 2, 3) and
#: c = q (assumed: the paper gives no c).
ASTSMC_ROBUSTNESS = (ASTSMCGains(c_phi=5.0, c_theta=2.0, c_psi=1.0, rho1=0.8, om1=6.0,
                                 l1=2.0, mu=0.05, Km=0.8, eta=0.8, eps=1.0),
                     (3.0, 2.0, 3.0))


def astntsmc_rule_settings(case: ClosedLoopCase):
    """The ASTNTSMC gains of the rule used before issue 24 (kept for reference,
    docs/tuning.md): the adaptation of the case's ASTFTSMC (om1, l1, mu, Km, eta, eps,
    K1(0) as alpha(0)), p/q = 5/3 and beta from
    :func:`astftsmc.baselines.astntsmc_beta` (same surface error rate at 0.1 rad).
    It scored 4 to 8 times the paper's ASTNTSMC MSE and EV: its boundary layer
    mu = 0.05 is in units of s, which for the terminal surface is rad, so the
    adaptation let alpha fall to Km with 0.02-0.04 rad of error left."""
    g = case.gains
    betas = [astntsmc_beta(g.lam, g.a, q) for q in (g.q_phi, g.q_theta, g.q_psi)]
    return (ASTNTSMCGains(*betas, p_over_q=5.0 / 3.0, om1=g.om1, l1=g.l1, mu=g.mu,
                          Km=g.Km, eta=g.eta, eps=g.eps), tuple(case.K1_0))


#: ASTNTSMC's beta, mu, Km and eps per case, tuned by `tune` to the paper's own
#: Table 2 and 3 rows of it (cost studies.paper_costs: max |ln(ours / paper)| over
#: MSE and EV, 48 trials, seed 0; the commands are in docs/tuning.md); the rest is
#: the rule's (:func:`astntsmc_rule_settings`). Measured ours / paper: Case 1 MSE
#: 0.928, EV 1.094 (cost 0.0897); Case 2 MSE 0.992, EV 0.992 (cost 0.0080); the rule
#: scored MSE 5.12, EV 3.99 (Case 1) and MSE 7.79, EV 7.88 (Case 2).
ASTNTSMC_TUNED = {
    "case1": dict(beta_phi=10.502987006204938, beta_theta=1.2522146313875242,
                  beta_psi=2.9522660066589146, mu=0.013109579441555282,
                  Km=0.5460121651977388, eps=0.5933154579622407),
    "case2": dict(beta_phi=29.80233777786256, beta_theta=14.893086673700084,
                  beta_psi=12.08135841842034, mu=0.0009670755270054537,
                  Km=0.05663418901969513, eps=0.7514941208617097),
}


def astntsmc_settings(case: ClosedLoopCase):
    """ASTNTSMC gains and alpha(0) for a case: the rule's
    (:func:`astntsmc_rule_settings`) with the gains tuned to the paper's row of it
    (:data:`ASTNTSMC_TUNED`) where the paper has one (Cases 1 and 2)."""
    gains, alpha0 = astntsmc_rule_settings(case)
    return gains._replace(**ASTNTSMC_TUNED.get(case.name, {})), alpha0


def pid_settings(case: ClosedLoopCase):
    """The cascaded PID's gains for a case (:func:`astftsmc.baselines.pid_gains`)."""
    g = case.gains
    return pid_gains(g.q_phi, g.q_theta, g.q_psi)

#: Tables 2 and 3: mean over the three angles. The paper's ISE and IAE are sums over
#: about 12,000 logged samples (ISE/MSE ~ 12,000), not time integrals (spec section
#: 5): ISE_sum and IAE_sum in our names (studies.metrics.DEFINITIONS).
PAPER_TABLES = {
    ("case1", "ASTNTSMC"): dict(MSE=1.715e-4, EV=1.429e-4, ISE_sum=2.054, IAE_sum=58.281),
    ("case1", "ASTFTSMC"): dict(MSE=1.408e-4, EV=1.372e-4, ISE_sum=1.685, IAE_sum=30.494),
    ("case2", "ASTNTSMC"): dict(MSE=3.180e-4, EV=3.082e-4, ISE_sum=3.811, IAE_sum=141.665),
    ("case2", "ASTFTSMC"): dict(MSE=9.980e-5, EV=9.778e-5, ISE_sum=1.193, IAE_sum=20.258),
}


def fmu_parameters(case: ClosedLoopCase) -> dict:
    """The case as parameter values of this project's four FMUs, by component role:
    {"plant": {...}, "controller": {...}, "disturbance": {...}, "reference": {...}}.

    The scenario files under ``scenarios/`` state these values; a test checks that
    they do, so the paper's numbers have one source here."""
    axes = ("phi", "theta", "psi")
    plant = dict(zip(("Jxx", "Jyy", "Jzz"), case.J_plant))
    plant.update({f"{ax}0": v for ax, v in zip(axes, case.x1_0)})
    plant.update({f"d{ax}0": v for ax, v in zip(axes, case.x2_0)})
    controller = dict(case.gains._asdict())
    controller.update(zip(("Jxx", "Jyy", "Jzz"), case.J_controller))
    controller.update({f"K1_{ax}0": v for ax, v in zip(axes, case.K1_0)})
    controller["observer_feedback"] = case.observer_feedback
    reference = {f"{ax}_{f}": getattr(h, f) for ax, h in zip(axes, case.references)
                 for f in Harmonic._fields}
    disturbance = {}
    for kind, profiles in (("d1", case.d1), ("d2", case.d2)):
        for ax, p in zip(axes, profiles):
            out = f"{kind}_{ax}"
            fields = ["offset", "amplitude", "omega", "phase", "step_time",
                      "step_height", "noise_std"]
            if p.noise_std:     # seed and sample time matter only with noise
                fields += ["noise_sample_time", "noise_seed"]
            for f in fields:
                disturbance[f"{out}_{f}"] = getattr(p, f)
            disturbance[f"{out}_schedule_n"] = len(p.schedule)
            for k, (t_k, a_k) in enumerate(p.schedule, start=1):
                disturbance[f"{out}_schedule_t{k}"] = t_k
                disturbance[f"{out}_schedule_A{k}"] = a_k
    return dict(plant=plant, controller=controller, reference=reference,
                disturbance=disturbance)
