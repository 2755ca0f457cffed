"""What the co-simulated observer estimates: Case 2 with the controller parameter
``observer_torque`` "commanded" (default) and "applied", at several communication
steps, against the continuous and the sampled-data monolithic references.

    python -m bench.observer_torque [--steps 0.25 0.5 1 2] [--jobs 2] [--fmu-dir DIR]

prints the README's table (Markdown). Every figure is a maximum over the three axes
(the tracking error: the range over the axes); "after 2 s" skips the observers'
convergence. Columns:

- tracking after 15 s: max |angle - reference| over [15, 20] s;
- |d2_hat - d2|: max and RMS after 2 s, the estimate against the disturbance FMU's d2;
- |d2_hat - lumped|: max and RMS after 2 s against d2 + d2_hold, the lumped matched
  disturbance (d2_hold: the controller's outputs, the held torque's acceleration
  error over each step);
- vs continuous: max |angle - continuous monolithic reference| over the run;
- vs sampled: max |angle - sampled-data reference| (astftsmc.reference_sim.simulate
  with ``sample_time`` = the step, torque held, controller continuous inside): what
  remains is the co-simulation's input interpolation;
- the sampled reference's own |d2_hat - d2| after 2 s and tracking after 15 s.

About 10 minutes of CPU (the pure-Python references take most); ``--jobs`` runs them in
parallel processes.
"""

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
AXES = ("phi", "theta", "psi")
MODES = ("commanded", "applied")


def cosim(step, mode, fmu_dir):
    from orchestrator.api import run
    r = run(ROOT / "scenarios" / "case2.toml", fmu_dir=fmu_dir, step=step,
            values={"controller.observer_torque": mode})
    if r.error is not None:
        raise RuntimeError(f"Case 2 at {step} s, {mode}: {r.error}")
    return r.rows


def reference(step, mode):
    """The monolithic reference: continuous (step None) or sampled at ``step``, rows
    every ``step`` (every 1 ms at most)."""
    from astftsmc.paper import CASE2
    from astftsmc.reference_sim import simulate
    if step is None:
        return simulate(CASE2, step=1e-4, output_interval=1e-3)
    ns = round(step * 1e9)
    n = -(-ns // 100_000)              # RK4 steps of at most 1e-4 s, whole nanoseconds
    while ns % n:
        n += 1
    return simulate(CASE2, step=ns // n * 1e-9, output_interval=step,
                    sample_time=step, observer_torque=mode)


def on_grid(rows, t):
    """(the indices of the times t that ``rows`` has, those rows)."""
    index = np.clip(np.searchsorted(rows["time"], t - 1e-9), 0, len(rows) - 1)
    found = np.abs(rows["time"][index] - t) < 1e-9
    return found, rows[index[found]]


def figures(rows, continuous, sampled):
    t = rows["time"]
    late, end = t >= 2.0 - 1e-9, t >= 15.0 - 1e-9
    col = {n.split(".", 1)[-1]: rows[n] for n in rows.dtype.names}
    on_cont, cont = on_grid(continuous, t)
    on_samp, samp = on_grid(sampled, t)
    assert on_samp.all()
    tracking = [np.max(np.abs(col[a] - col[f"{a}_ref"])[end]) for a in AXES]
    d2_err = [(col[f"d2_hat_{a}"] - col[f"d2_{a}"])[late] for a in AXES]
    lumped_err = [(col[f"d2_hat_{a}"] - col[f"d2_{a}"] - col[f"d2_hold_{a}"])[late]
                  for a in AXES]
    return dict(
        tracking=(min(tracking), max(tracking)),
        d2=max(np.max(np.abs(e)) for e in d2_err),
        d2_rms=max(np.sqrt(np.mean(e ** 2)) for e in d2_err),
        lumped=max(np.max(np.abs(e)) for e in lumped_err),
        lumped_rms=max(np.sqrt(np.mean(e ** 2)) for e in lumped_err),
        continuous=max(np.max(np.abs(col[a][on_cont] - cont[a])) for a in AXES),
        sampled=max(np.max(np.abs(col[a] - samp[a])) for a in AXES),
        sampled_d2=max(np.max(np.abs(samp[f"d2_hat_{a}"] - samp[f"d2_{a}"])[late])
                       for a in AXES),
        sampled_tracking=max(np.max(np.abs(samp[a] - samp[f"{a}_ref"])[end])
                             for a in AXES))


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m bench.observer_torque",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", nargs="+", type=float, default=[0.25, 0.5, 1, 2],
                        help="communication steps in ms (default 0.25 0.5 1 2)")
    parser.add_argument("--jobs", type=int, default=2, help="parallel processes")
    parser.add_argument("--fmu-dir", default=str(ROOT / "build" / "fmus"),
                        help="the built FMUs (python build_fmus.py)")
    args = parser.parse_args(argv)
    steps = [ms * 1e-3 for ms in args.steps]
    runs = [(h, m) for m in MODES for h in steps]
    with ProcessPoolExecutor(args.jobs) as pool:
        continuous = pool.submit(reference, None, None)
        sampled = {k: pool.submit(reference, *k) for k in runs}
        co = {k: pool.submit(cosim, *k, args.fmu_dir) for k in runs}
        continuous = continuous.result()
        table = {k: figures(co[k].result(), continuous, sampled[k].result())
                 for k in runs}
    print("| observer_torque | step (ms) | tracking after 15 s (rad) | \\|d2_hat - d2\\| "
          "after 2 s, max / RMS | \\|d2_hat - lumped\\| after 2 s, max / RMS | angles vs continuous "
          "ref. (rad) | angles vs sampled ref. (rad) | sampled ref.: \\|d2_hat - d2\\| | "
          "sampled ref.: tracking after 15 s (rad) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (h, m) in runs:
        f = table[(h, m)]
        print(f"| {m} | {h * 1e3:g} | {f['tracking'][0]:.1e} .. {f['tracking'][1]:.1e} "
              f"| {f['d2']:.2g} / {f['d2_rms']:.2g} | {f['lumped']:.2g} / {f['lumped_rms']:.2g} "
              f"| {f['continuous']:.2g} | {f['sampled']:.2g} | {f['sampled_d2']:.2g} "
              f"| {f['sampled_tracking']:.1e} |")
    cont_tracking = [np.max(np.abs(continuous[a] - continuous[f"{a}_ref"])
                            [continuous["time"] >= 15.0]) for a in AXES]
    print(f"\ncontinuous reference: tracking after 15 s {min(cont_tracking):.1e} .. "
          f"{max(cont_tracking):.1e} rad, max |d2_hat - d2| after 2 s "
          f"{max(np.max(np.abs(continuous[f'd2_hat_{a}'] - continuous[f'd2_{a}'])[continuous['time'] >= 2.0]) for a in AXES):.2g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
