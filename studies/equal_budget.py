"""Comparison (b) of ``reproduce``: every controller tuned by ``tune`` with the same
budget on the same cost (docs/tuning.md). The gains it found are shipped as the
scenarios' ``[variants.*-tuned]`` tables; this regenerates them::

    python -m studies.equal_budget [--output results/equal-budget] [--workers 2]

writes one study per (scenario, controller) under the output folder and
``variants-<scenario>.toml`` with the tables to paste into ``scenarios/<scenario>.toml``.
"""

import argparse
import sys
from pathlib import Path

#: Trials per controller and the cost, the same for every one: IAE (time integral,
#: mean of the three angles) over the paper's 12 s of Cases 1 and 2 (the Tables'
#: window of the sums), over the whole 30 s of the robustness test (its disturbance
#: steps at 10 s and 20 s).
BUDGET, COST, SEED = 24, "iae", 0
STOP_TIME = {"case1": 12.0, "case2": 12.0, "robustness": 30.0}

#: Each controller's own gains (its surface or loop), over the same decades.
_ASTFTSMC = "lam=1:100:log,q_phi=0.5:50:log,q_theta=0.5:50:log,q_psi=0.5:50:log"
_PID = "Ka_*=0.5:50:log,Kr_*=1:200:log"
#: (scenario, variant tuned (None: the scenario's own controller), parameters)
EQUAL_BUDGET = (
    ("case1", None, _ASTFTSMC),
    ("case1", "ASTNTSMC", "beta_*=1:3000:log,mu=0.0001:0.05:log"),
    ("case1", "CascadedPID", _PID),
    ("case2", None, _ASTFTSMC),
    ("case2", "ASTNTSMC", "beta_*=1:3000:log,mu=0.0001:0.05:log"),
    ("case2", "CascadedPID", _PID),
    ("robustness", None, _ASTFTSMC),
    ("robustness", "ASTSMC", "c_*=0.5:50:log,mu=0.001:0.5:log"),
    ("robustness", "CascadedPID", _PID),
)


def main(argv=None):
    from .tune import TuneError, load_tuning, tune
    from .study import SCENARIOS
    p = argparse.ArgumentParser(prog="python -m studies.equal_budget",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--output", default="results/equal-budget")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--fmu-dir", default=None)
    args = p.parse_args(argv)
    snippets = {}
    for scenario, variant, parameters in EQUAL_BUDGET:
        out = Path(args.output) / f"{scenario}-{variant or 'ASTFTSMC'}"
        try:
            tuning = load_tuning(SCENARIOS / f"{scenario}.toml", "controller", parameters,
                                 COST, args.fmu_dir, variant, STOP_TIME[scenario])
            tune(tuning, out, BUDGET, SEED, args.workers, resume=(out / "study.journal")
                 .exists(), announce=lambda text: print(text, file=sys.stderr))
        except TuneError as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
        snippets.setdefault(scenario, []).append((out / "best.toml").read_text())
    for scenario, texts in snippets.items():
        path = Path(args.output) / f"variants-{scenario}.toml"
        path.write_text(f"# python -m studies.equal_budget (budget {BUDGET}, --cost "
                        f"{COST}, seed {SEED})\n" + "\n".join(texts))
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
