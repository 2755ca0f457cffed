"""Runs in one process: does anything grow? (issue: reliability, leaks)

    python bench/leaks.py [--runs 1000] [--stop-time 0.02] [--fresh]

Runs scenarios/case2.toml ``--runs`` times in this process (FMUs from build/fmus),
each over ``--stop-time`` simulated seconds, and prints the resident memory after the
first 10 runs and after all of them, their ratio (the test in tests/test_faults.py
asks for less than 1.10 after 50 runs), the growth per run, how many unpacked FMU
folders exist (each FMU file is unpacked once per process and reused, so this stays
the number of distinct FMUs) and how many instances orchestrator.pool keeps (each
run's instances are reset and reused by the next; ``--fresh``: new instances every
run, Master(reuse=False), which pythonfmu 0.7.0 makes grow by about 1 kB an FMU).
"""

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))     # this checkout's project before an installed one

from orchestrator import pool  # noqa: E402
from orchestrator.api import apply_overrides  # noqa: E402
from orchestrator.master import Master  # noqa: E402
from orchestrator.scenario import load  # noqa: E402
from orchestrator.slave import _extraction_root  # noqa: E402

SCENARIO = REPO / "scenarios" / "case2.toml"


def rss_kib():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs (default 1000)")
    parser.add_argument("--stop-time", type=float, default=0.02,
                        help="simulated seconds per run (default 0.02)")
    parser.add_argument("--fresh", action="store_true",
                        help="new instances every run instead of reset ones")
    args = parser.parse_args(argv)
    system = apply_overrides(load(SCENARIO), stop_time=args.stop_time)
    started = time.perf_counter()
    after_10 = None
    for i in range(args.runs):
        r = Master(system, reuse=not args.fresh).run()
        if r.error:
            raise SystemExit(f"run {i}: {r.error}")
        if i == 9:
            after_10 = rss_kib()
    end = rss_kib()
    folders = len(list(Path(_extraction_root[0].path).iterdir()))
    per_run = (end - after_10) / max(args.runs - 10, 1)
    print(f"{args.runs} runs of {args.stop_time:g} s in {time.perf_counter() - started:.1f} s")
    print(f"RSS after 10 runs {after_10} KiB, after {args.runs} {end} KiB: ratio "
          f"{end / after_10:.3f} (test bound after 50 runs: 1.10), {per_run:.1f} KiB per run")
    print(f"unpacked FMU folders: {folders} (distinct FMUs: "
          f"{len({c.fmu for c in system.components.values()})}); instances kept: "
          f"{pool.idle()}")


if __name__ == "__main__":
    main()
