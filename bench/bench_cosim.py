"""Co-simulation cost against the monolithic reference, measured in one process.

    python bench/bench_cosim.py [--stop-time 2]

Prints wall times and their ratios: the Gauss-Seidel and Jacobi co-simulation of
Case 2 at 1 ms (four pythonfmu FMUs, RK4 at 1e-4 inside plant and controller) and the
monolithic RK4 reference at 1e-4 (the baseline, same equations as one ODE).
"""

import argparse
import time
from pathlib import Path

from astftsmc.paper import CASE2
from astftsmc.reference_sim import simulate
from orchestrator.api import run

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "case2.toml"


def timed(f):
    start = time.perf_counter()
    f()
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=2.0)
    args = parser.parse_args()
    T = args.stop_time
    baseline = timed(lambda: simulate(CASE2, stop_time=T))
    gs = timed(lambda: run(SCENARIO, stop_time=T))
    jacobi = timed(lambda: run(SCENARIO, stop_time=T, algorithm="jacobi",
                               values={"controller.input_interpolation": 2}))
    print(f"Case 2, {T:g} s simulated")
    print(f"  monolithic reference (baseline) {baseline:7.2f} s   1.00")
    print(f"  co-simulation, Gauss-Seidel     {gs:7.2f} s   {gs / baseline:5.2f}")
    print(f"  co-simulation, Jacobi           {jacobi:7.2f} s   {jacobi / baseline:5.2f}")


if __name__ == "__main__":
    main()
