"""The benchmark suite (issue 8, item 4): every speed and memory figure, one command.

    python bench/run.py [--only A,C,...] [--quick] [--json PATH] [--skip-d1]

Prints one row per figure (id, what, value, unit, target, PASS/FAIL) under a header
with the machine and the git commit, and writes the same as JSON (default
``results/bench/bench.json``). Every figure is a rate or a ratio measured side by side
in this run; nothing is asserted. ``--quick`` shortens every run (Case 2 over 2 s,
2000 chain steps, one repeat) and skips D, so a check takes well under a minute.

A  Case 2 through the orchestrator, real-time factor = simulated s / wall s.
   warm: in this process, after a short Case 2 run that loads every module and FMU
   once, ``orchestrator.api.run(scenarios/case2.toml)`` (FMUs from build/fmus), timed
   around the call (loading, initialization, stepping and recording included).
   cold: a fresh ``python -m orchestrator run scenarios/case2.toml --output-file
   <tmp>``, wall time from spawn to exit: interpreter start, imports, FMU loading,
   the run, metrics and the CSV written.
B  the FMUs' String parameter ``kernel`` ("compiled", the default, or "python").
   (i) the warm Case 2 run with every component's kernel = "python", wall time over
   the compiled run's; (ii) per FMU step: the plant and the controller FMU alone,
   each driven in a tight loop of fmi2SetReal(inputs), fmi2DoStep, fmi2GetReal
   (outputs) through the C functions the master binds, time per step with each
   kernel and python / compiled (target: at least 30); B.floor is the same loop on
   an FMU with an empty step. FMUs without a ``kernel`` variable give n/a with the
   reason.
C  master cost per communication step on a chain source -> gain -> gain -> gain
   (y = sin t, then y = k u, direct feedthrough) of four native C FMUs
   (bench/fmus/chain.c) and of four trivial pythonfmu FMUs (bench/fmus/*.py), 1 ms x
   20000 steps, every tool on the same exported SSP (orchestrator.ssp.export):
   - ours: orchestrator.api.run of the System in Gauss-Seidel, Jacobi, and Jacobi
     with feedthrough = false (libcosim's exchange); recording every output each step.
     "loop" per step = the time between the first progress callback (after step k0:
     1, or 100 if the master reports every 100 steps) and the last (after step n),
     over n - k0 (loading, initialization and the first k0 steps excluded); "total"
     per step = RunResult.wall_time / n (loading included).
   - libcosim: CosimExecution.from_ssp_file (timed apart: loading), step(1) (timed
     apart: initialization and step 1), then step(n - 1) timed: "loop" per step. A
     buffered time-series observer records every output of every slave at every step,
     as our recorder does.
   - FMPy's SSP runner: fmpy.ssp.simulation.simulate_ssp with step_size = 1 ms; it
     cannot separate loading, so its per step is wall / rows returned (it records one
     row per step of every connector, inputs and parameters included).
   Ratios: ours "loop" / libcosim "loop" (target <= 1.0) and ours "total" / FMPy's
   total (target <= 0.5), each of our three modes. Nothing is subtracted. A 200-step
   run of ours first pays the one-off imports of the chain's FMUs for every tool (they
   share this process); then each tool runs ``repeats`` times interleaved, and the
   fastest repeat counts (the machine is shared; the JSON keeps every repeat).
D  ``studies.study.reproduce(tmp, workers=2)`` wall time, both comparisons (19 runs;
   target < 60 s, issue 24; 20 s for the 10 runs of comparison (a) before) and its
   speed-up over ``workers=1`` (target >= 1.8); ``--skip-d1`` skips the 1-worker run.
T  the tune command (studies.tune.tune): trials per second on the toy of
   scenarios/examples/tune_toy.toml (2 s at 10 ms per trial, TPE on 2 parameters),
   40 trials (16 with --quick) with ``workers=1`` (in this process) and on a local
   Dask cluster of 2 worker processes, in one run; the rate over the trials after the
   first is told (cluster start and imports excluded); T.speedup = 2 workers / 1.
M  a campaign (studies.campaign.run_campaign) of 200 runs of the robustness scenario
   over 0.1 s simulated each (initial phi0 drawn per run; 40 runs with --quick) with
   ``workers=1`` (what ``--workers 1`` does: the runs in this process) and on a local
   Dask cluster of 2 worker processes (a task carries a batch of runs). Throughput =
   runs per wall second from the arrival of the first rows (the first batch) to the
   last row, over the runs after the first batch (cluster start excluded; the whole
   call's wall time is in the JSON); M.speedup = 2-worker throughput / 1-worker
   (target >= 1.8). Scheduling overhead per run = workers x that span / those runs -
   the mean of the runs' own wall time (each measured on its worker around load, run
   and metrics; without each worker's first run, which also loads the FMUs), over that
   mean (target <= 5 %), for 1 worker (M.overhead) and for 2.
E  peak resident memory (ru_maxrss from os.wait4) of A's cold subprocess against the
   size of what it recorded (rows x columns x 8 bytes of the result CSV, read back):
   peak / (3 x data + 200 MB), target <= 1.
R  streaming recording: peak resident memory (ru_maxrss from os.wait4) of a fresh
   ``python -m orchestrator run scenarios/case2.toml --stop-time T --output-file
   <tmp>`` for T = 60, 600 and 6000 s (60 001 to 6 000 001 rows; 6000 s is skipped
   by ``--quick``): each below 160 MB, and the longest run's peak over the 60 s
   run's (target <= 1.1: memory does not grow with the run's length). The rows read
   back from the CSV are counted (n/a if any is missing). Wall times in the JSON.
N  Case 2 with the native FMUs (fmus/native.py, built here into the run's temporary
   folder with ``build_all(..., native_dir=..., fmi3_dir=...)``): warm real-time factor
   through our master (``orchestrator.api.run`` with that FMU folder, after a short
   warm-up run; target >= 40), the same with their FMI 3.0 builds (N.fmi3, and
   N.fmi3_ratio = its real-time factor over N.ours'; the fastest of ``repeats`` runs
   of each, interleaved), and through libcosim on the native SSP (``ssp.export`` of the same
   System; CosimExecution.from_ssp_file, then step(n) timed; every output recorded by
   a buffered time-series observer), reported beside ours (no target).
R  many runs in one process (orchestrator.pool): Case 2 over 0.05 s run 2000 times
   through the Master (as studies.campaign.execute does), instances reused: the RSS
   after 100, 1000 and 2000 runs, its growth from run 100 to 2000 (target < 5 MB) and
   per run; before them, 300 runs on fresh instances (Master(reuse=False)): growth
   per run from run 100 to 300; runs per second of both, and their ratio. Then the campaign
   of M (1 worker, in this process) with pool.policy "none" and with the default
   ("known"): throughput of each and their ratio. --quick: 400 reused and 150 fresh
   runs, 40 campaign runs.
X  model-exchange FMUs (tests/me_fmus.py's C FMUs, built here): BouncingBall over
   2.5 s (before its Zeno point) with a row every 1 ms, VanDerPol over 20 s with a
   row every 10 ms, each by ``orchestrator.api.run`` (kind = "me", CVODE, rtol 1e-6)
   and by FMPy's ``simulate_fmu`` (ModelExchange, CVODE, rtol 1e-6, the same output
   interval, record_events=False: the same rows), interleaved, after a warm-up run of
   each; wall time of each whole call (loading included), fastest of at least 3, and
   ours / FMPy's (no target).
K  error-controlled steps (orchestrator/algorithm/step_control.py) against the fixed
   grid at equal error, on the test suite's two masses with a spring and a damper
   split over two C FMUs (tests/test_step_control.py, tests/fmus/c/masses.c), 10 s,
   Jacobi: for each tolerance 1e-3 .. 1e-8 (to 1e-6 with --quick) the controlled
   run's global error against the analytic solution, its accepted and rejected
   steps and wall time; then the fixed grid with the same error (the fixed error is
   first order in h: the step scaled from a 1000-step probe, rounded to whole
   nanoseconds, run and its error reported), and the ratios controlled / fixed of
   steps and of wall time (no target: the controlled run takes 3 macro steps and a
   state save and restore per accepted step).
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
CASE2 = REPO / "scenarios" / "case2.toml"
CIRCLE = REPO / "scenarios" / "vehicle" / "circle.toml"
DEFAULT_JSON = REPO / "results" / "bench" / "bench.json"
FIGURES = "ABCDEKMNRSTVX"
RSS_RUNS = (100, 1000, 2000)       # R: RSS read after this many runs
MB = 1024 * 1024
PYTHON_KERNELS = {f"{c}.kernel": "python"
                  for c in ("plant", "controller", "disturbance", "reference")}


# -- rows and settings -----------------------------------------------------------------

@dataclass
class Row:
    id: str
    what: str
    value: float | None            # None: not measured (note says why)
    unit: str
    target: tuple | None = None    # (">=" | "<=" | "<", threshold) or None: no target
    note: str = ""

    @property
    def status(self):
        if self.value is None:
            return "n/a"
        if self.target is None:
            return "-"
        op, bound = self.target
        ok = {">=": self.value >= bound, "<=": self.value <= bound,
              "<": self.value < bound}[op]
        return "PASS" if ok else "FAIL"

    def as_dict(self):
        return {**asdict(self), "status": self.status,
                "target": None if self.target is None else " ".join(map(str, self.target))}


@dataclass
class Settings:
    quick: bool
    stop_time: float          # Case 2 horizon for A, B (i) and E
    warmup_time: float        # the warm-up run before A warm
    chain_steps: int          # C
    fmu_steps: int            # B (ii)
    repeats: int              # C, B (ii) and N: fastest of this many
    skip_d1: bool
    tmp: Path = None
    cache: dict = field(default_factory=dict)     # results shared between figures
    details: dict = field(default_factory=dict)   # everything measured, for the JSON

    @classmethod
    def of(cls, args, tmp):
        if args.quick:
            return cls(True, 2.0, 0.5, 2000, 500, 1, args.skip_d1, tmp)
        return cls(False, 20.0, 2.0, 20000, 5000, 3, args.skip_d1, tmp)


def timed(f, *args, **kwargs):
    """(wall seconds, result) of one call."""
    start = time.perf_counter()
    result = f(*args, **kwargs)
    return time.perf_counter() - start, result


def log(message):
    """Progress on stderr (the table goes to stdout)."""
    print(f"  {message}", file=sys.stderr, flush=True)


def na(id_, what, unit, reason, target=None):
    return Row(id_, what, None, unit, target, reason)


# -- machine ---------------------------------------------------------------------------

def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def git_commit():
    def git(*args):
        try:
            return subprocess.run(["git", *args], cwd=REPO, capture_output=True,
                                  text=True).stdout.strip()
        except OSError:             # no git on this machine
            return ""
    commit = git("rev-parse", "HEAD") or "unknown"
    dirty = git("status", "--porcelain", "--untracked-files=no")
    return commit + (" (uncommitted changes)" if dirty else "")


def machine():
    return {"cpu": cpu_model(), "cores": os.cpu_count(),
            "python": platform.python_version(), "platform": platform.platform(),
            "load_average_at_start": [round(x, 2) for x in os.getloadavg()]}


# -- A: Case 2 real-time factor, warm and cold -------------------------------------------

def warm_case2(s: Settings, values=None):
    """Wall time of one Case 2 run in this process (after a warm-up), or raise."""
    from orchestrator.api import run
    if "warmed" not in s.cache:
        run(CASE2, stop_time=s.warmup_time)
        s.cache["warmed"] = True
    wall, result = timed(run, CASE2, stop_time=s.stop_time, values=values)
    if result.error is not None:
        raise RuntimeError(f"Case 2 stopped early: {result.error}")
    log(f"Case 2 in this process{' (python kernels)' if values else ''}: {wall:.1f} s")
    return wall, result


#: Runs argv[3:] with stdout to argv[1] and stderr to argv[2], and prints its wall
#: time, exit status and ru_maxrss. Linux keeps a process's peak RSS across exec, and
#: a child forked from this benchmark would start with the benchmark's (167 MB after
#: figure R, against 126 MB of the run itself): forked from this small process, the
#: run's peak is its own.
_PEAK_OF = """
import os, subprocess, sys, time
with open(sys.argv[1], "w") as so, open(sys.argv[2], "w") as se:
    start = time.perf_counter()
    proc = subprocess.Popen(sys.argv[3:], stdout=so, stderr=se)
    _, status, usage = os.wait4(proc.pid, 0)
    print(time.perf_counter() - start, os.waitstatus_to_exitcode(status), usage.ru_maxrss)
"""


def fresh_case2(out, stop_time):
    """``python -m orchestrator run`` of Case 2 over ``stop_time`` in a fresh
    process writing ``out``: (wall s, peak RSS in bytes, the command), or raise."""
    out.parent.mkdir(parents=True, exist_ok=True)
    command = [sys.executable, "-m", "orchestrator", "run", str(CASE2), "--output-file",
               str(out), "--stop-time", repr(stop_time)]
    measured = subprocess.run([sys.executable, "-c", _PEAK_OF, out.parent / "stdout.txt",
                               out.parent / "stderr.txt", *command], cwd=REPO,
                              capture_output=True, text=True, check=True)
    wall, code, maxrss = measured.stdout.split()
    wall, maxrss = float(wall), int(maxrss)
    if int(code) != 0:
        raise RuntimeError(f"{' '.join(command[1:4])} exited {code}: "
                           + (out.parent / "stderr.txt").read_text().strip()[-300:])
    log(f"Case 2 over {stop_time:g} s in a fresh process: {wall:.1f} s, peak RSS "
        f"{maxrss / 1024:.0f} MB")
    return wall, maxrss * 1024, command


def cold_case2(s: Settings):
    """A fresh ``python -m orchestrator run`` of Case 2: wall time, peak RSS (bytes)
    and the recorded result's size (bytes); cached, E reads the same run."""
    if "cold" in s.cache:
        return s.cache["cold"]
    from fmpy.util import read_csv
    out = s.tmp / "cold" / "case2.csv"
    wall, peak, command = fresh_case2(out, s.stop_time)
    rows = read_csv(str(out))
    cold = {"wall_s": wall, "peak_rss_bytes": peak,
            "rows": len(rows), "columns": len(rows.dtype.names),
            "data_bytes": len(rows) * len(rows.dtype.names) * 8,
            "command": " ".join(command)}
    s.cache["cold"] = cold
    return cold


def figure_a(s: Settings):
    rows = []
    what = f"Case 2 ({s.stop_time:g} s), real-time factor"
    try:
        wall, result = warm_case2(s)
        s.cache["compiled_wall"] = wall
        s.details["A_warm"] = {"wall_s": wall, "rows": len(result.rows),
                               "warmup_stop_time_s": s.warmup_time}
        rows.append(Row("A.warm", f"{what}, warm", s.stop_time / wall, "x", (">=", 20)))
    except Exception as e:  # noqa: BLE001 - a figure that fails is reported, not raised
        rows.append(na("A.warm", f"{what}, warm", "x", f"{type(e).__name__}: {e}",
                       (">=", 20)))
    try:
        cold = cold_case2(s)
        s.details["A_cold"] = cold
        rows.append(Row("A.cold", f"{what}, cold (fresh process)",
                        s.stop_time / cold["wall_s"], "x", (">=", 10)))
    except Exception as e:  # noqa: BLE001
        rows.append(na("A.cold", f"{what}, cold (fresh process)", "x",
                       f"{type(e).__name__}: {e}", (">=", 10)))
    return rows


# -- B: compiled kernels against the Python kernels ------------------------------------

class NoKernel(Exception):
    """The FMU has no ``kernel`` parameter."""


def _inputs(n_inputs, steps, h):
    """Distinct small inputs per step, computed before timing."""
    import math
    return [[0.01 * (i + 1) * math.sin(k * h + i) for i in range(n_inputs)]
            for k in range(steps)]


def fmu_step_time(fmu_path, kernel, steps, unzip_dir, h=1e-3):
    """Seconds per fmi2SetReal(inputs) / fmi2DoStep / fmi2GetReal(outputs) of one FMU
    alone, called as the master calls them: the C functions the master binds
    (orchestrator.master._unchecked: through ``PyDLL`` for a pythonfmu FMU, no
    argument conversion) with value-reference and value arrays made once. Through
    FMPy's checked wrappers a step costs about 6 us more, to both kernels alike.
    ``kernel`` None: an FMU without one."""
    import ctypes

    from orchestrator.master import _unchecked
    from orchestrator.slave import Slave
    slave = Slave(fmu_path, instance_name=f"bench_{kernel}", unzip_dir=unzip_dir)
    try:
        variables = slave.model_description.modelVariables
        if kernel is not None and "kernel" not in slave.variables:
            raise NoKernel(f"{Path(fmu_path).name} has no variable 'kernel'")
        ins = [v.valueReference for v in variables
               if v.causality == "input" and v.type == "Real"]
        outs = [v.valueReference for v in variables
                if v.causality == "output" and v.type == "Real"]
        n_in, n_out = len(ins), len(outs)
        in_refs, out_refs = (ctypes.c_uint * n_in)(*ins), (ctypes.c_uint * n_out)(*outs)
        values = [(ctypes.c_double * n_in)(*row) for row in _inputs(n_in, steps, h)]
        out_values = (ctypes.c_double * n_out)()
        times = [ctypes.c_double(k * h) for k in range(steps)]
        slave.initialize(0.0, values=None if kernel is None else {"kernel": kernel})
        c, h_, n_in_, n_out_ = (ctypes.c_void_p(slave.component), ctypes.c_double(h),
                                ctypes.c_size_t(n_in), ctypes.c_size_t(n_out))
        set_real, do_step, get_real = (_unchecked(slave, f"fmi2{name}")
                                       for name in ("SetReal", "DoStep", "GetReal"))
        status = 0
        start = time.perf_counter()
        for k in range(steps):
            if n_in:
                status |= set_real(c, in_refs, n_in_, values[k])
            status |= do_step(c, times[k], h_, 1)
            status |= get_real(c, out_refs, n_out_, out_values)
        wall = time.perf_counter() - start
        if status:
            raise RuntimeError(f"{Path(fmu_path).name}: a call returned status {status}")
    finally:
        slave.free()
    return wall / steps


def figure_b(s: Settings):
    from orchestrator.scenario import DEFAULT_FMU_DIR
    rows = []
    what = f"Case 2 ({s.stop_time:g} s) wall, python / compiled kernels"
    try:
        compiled = s.cache.get("compiled_wall") or warm_case2(s)[0]
        python, _ = warm_case2(s, values=PYTHON_KERNELS)
        s.details["B_case2"] = {"compiled_wall_s": compiled, "python_wall_s": python}
        rows.append(Row("B.case2", what, python / compiled, "x"))
    except Exception as e:  # noqa: BLE001
        rows.append(na("B.case2", what, "x", f"{type(e).__name__}: {e}"))
    for key, model in (("plant", "QuadrotorAttitude"), ("controller", "ASTFTSMC")):
        fmu = DEFAULT_FMU_DIR / f"{model}.fmu"
        label = f"{key} FMU ({model}) per step"
        try:
            times = {"compiled": [], "python": []}
            for r in range(s.repeats):
                for kernel in times:
                    times[kernel].append(fmu_step_time(
                        fmu, kernel, s.fmu_steps, s.tmp / f"B_{key}_{kernel}_{r}"))
            best = {k: min(v) for k, v in times.items()}
            s.details[f"B_{key}"] = {"steps": s.fmu_steps, "seconds_per_step": times}
            rows += [Row(f"B.{key}.compiled", f"{label}, compiled kernel",
                         best["compiled"] * 1e6, "us"),
                     Row(f"B.{key}.python", f"{label}, python kernel",
                         best["python"] * 1e6, "us"),
                     Row(f"B.{key}.ratio", f"{label}, python / compiled",
                         best["python"] / best["compiled"], "x", (">=", 30))]
        except Exception as e:  # noqa: BLE001
            rows.append(na(f"B.{key}.ratio", f"{label}, python / compiled", "x",
                           f"{type(e).__name__}: {e}", (">=", 30)))
    rows += _pythonfmu_floor(s)
    return rows


def _pythonfmu_floor(s: Settings):
    """What a pythonfmu FMU step costs with no work in it (bench/fmus/chain_gain.py,
    one input, one output): the part of B's per-step times no kernel can remove, so
    python / floor bounds the ratio a zero-cost kernel would reach."""
    what = "pythonfmu FMU per step, empty step (the floor of B's ratios)"
    try:
        gain = chain_fmus(s, "pythonfmu")["gain"]
        floor = min(fmu_step_time(gain, None, s.fmu_steps, s.tmp / f"B_floor_{r}")
                    for r in range(s.repeats))
    except Exception as e:  # noqa: BLE001
        return [na("B.floor", what, "us", f"{type(e).__name__}: {e}")]
    s.details["B_floor"] = {"seconds_per_step": floor}
    rows = [Row("B.floor", what, floor * 1e6, "us")]
    for key in ("plant", "controller"):
        times = s.details.get(f"B_{key}", {}).get("seconds_per_step")
        if times:
            rows.append(Row(f"B.{key}.bound", f"{key}: python / floor, the most a "
                            "kernel of zero cost could reach", min(times["python"]) / floor,
                            "x"))
    return rows


# -- C: master cost per step on the chains ---------------------------------------------

OUR_MODES = (("gs", "Gauss-Seidel", "gauss-seidel", True),
             ("jac", "Jacobi", "jacobi", True),
             ("jac-noft", "Jacobi, feedthrough=false", "jacobi", False))


def ours_per_step(system):
    """(loop s/step, total s/step) of our master on ``system``."""
    from orchestrator.api import run
    n = round((system.experiment.stop_time - system.experiment.start_time)
              / system.experiment.step)
    marks = []                  # (k, time) of the first and the latest progress call

    def progress(k, total):
        mark = (k, time.perf_counter())
        if marks:
            marks[1:] = [mark]
        else:
            marks.append(mark)
    result = run(system, progress=progress)
    if result.error is not None or len(result.rows) != n + 1:
        raise RuntimeError(f"our master: {result.error or f'{len(result.rows)} rows'}")
    if len(marks) < 2 or marks[-1][0] != n:
        raise RuntimeError(f"our master: progress was called at {[k for k, _ in marks]}")
    (k0, t0), (k1, t1) = marks
    return (t1 - t0) / (k1 - k0), result.wall_time / n


def libcosim_per_step(ssp_path, steps, step_ns=1_000_000):
    """libcosim on the SSP: (loop s/step, load s, init + first step s), every output
    recorded at every step by a buffered time-series observer."""
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    load, ex = timed(CosimExecution.from_ssp_file, str(ssp_path), step_size=step_ns)
    observer = CosimObserver.create_time_series(buffer_size=steps + 1)
    ex.add_observer(observer)
    for info in ex.slave_infos():
        for v in ex.slave_variables(info.index):
            if v.causality == CosimVariableCausality.OUTPUT.value:
                observer.start_time_series(info.index, v.reference, CosimVariableType.REAL)
    first, ok1 = timed(ex.step, 1)
    loop, ok = timed(ex.step, steps - 1)
    if not (ok1 and ok):
        raise RuntimeError("libcosim: a step failed")
    return loop / (steps - 1), load, first


def fmpy_ssp_per_step(ssp_path, steps, step=1e-3):
    """FMPy's SSP runner: wall / rows (loading included; it cannot be separated)."""
    from fmpy.ssp.simulation import simulate_ssp
    wall, rows = timed(simulate_ssp, str(ssp_path), stop_time=steps * step, step_size=step)
    return wall / len(rows), len(rows)


def measure_chain(s: Settings, kind, fmus):
    """Every tool on one chain, ``repeats`` times interleaved: {tool: [s/step ...]}."""
    from chains import chain_system
    from orchestrator import ssp
    n = s.chain_steps
    systems = {mode: chain_system(fmus, f"{kind}_chain", n, algorithm=alg, feedthrough=ft)
               for mode, _, alg, ft in OUR_MODES}
    ssp_path = ssp.export(systems["gs"], s.tmp / f"{kind}_chain.ssp")
    m = {"ssp": str(ssp_path), "steps": n, "libcosim_load_s": [], "libcosim_first_s": [],
         "fmpy_rows": None, **{f"ours_{mode}_{w}": [] for mode, *_ in OUR_MODES
                               for w in ("loop", "total")},
         "libcosim_loop": [], "fmpy_total": []}
    ours_per_step(chain_system(fmus, f"{kind}_warmup", 200))   # one-off imports
    for _ in range(s.repeats):
        for mode, *_ in OUR_MODES:
            loop, total = ours_per_step(systems[mode])
            m[f"ours_{mode}_loop"].append(loop)
            m[f"ours_{mode}_total"].append(total)
        loop, load, first = libcosim_per_step(ssp_path, n)
        m["libcosim_loop"].append(loop)
        m["libcosim_load_s"].append(load)
        m["libcosim_first_s"].append(first)
        total, m["fmpy_rows"] = fmpy_ssp_per_step(ssp_path, n)
        m["fmpy_total"].append(total)
        log(f"{kind} chain, repeat {len(m['fmpy_total'])}: ours GS "
            f"{m['ours_gs_loop'][-1] * 1e6:.0f} us, libcosim {loop * 1e6:.0f} us, "
            f"FMPy SSP {total * 1e6:.0f} us per step")
    return m


def chain_rows(kind, label, m):
    best = {k: min(v) * 1e6 for k, v in m.items() if isinstance(v, list)
            and k not in ("libcosim_load_s", "libcosim_first_s")}
    p = f"C.{kind}"
    rows = [Row(f"{p}.libcosim", f"{label}: libcosim per step (loop)",
                best["libcosim_loop"], "us"),
            Row(f"{p}.fmpy", f"{label}: FMPy SSP runner per step (total)",
                best["fmpy_total"], "us")]
    for mode, name, *_ in OUR_MODES:
        rows += [Row(f"{p}.{mode}", f"{label}: ours {name} per step (loop)",
                     best[f"ours_{mode}_loop"], "us"),
                 Row(f"{p}.{mode}/lc", f"{label}: ours {name} / libcosim (loop)",
                     best[f"ours_{mode}_loop"] / best["libcosim_loop"], "x", ("<=", 1.0)),
                 Row(f"{p}.{mode}/fmpy", f"{label}: ours {name} / FMPy SSP (total)",
                     best[f"ours_{mode}_total"] / best["fmpy_total"], "x", ("<=", 0.5))]
    return rows


def chain_fmus(s: Settings, builder):
    """bench/chains.py's FMUs of ``builder`` ("native" or "pythonfmu"), built once per
    benchmark run (B's floor and C both use the pythonfmu ones)."""
    from chains import build_in_subprocess
    key = f"chain_{builder}"
    if key not in s.cache:
        s.cache[key] = build_in_subprocess(builder, s.tmp / f"{builder}_chain_fmus")
    return s.cache[key]


def figure_c(s: Settings):
    rows = []
    for kind, label, builder in (("c", "native chain", "native"),
                                 ("py", "pythonfmu chain", "pythonfmu")):
        try:
            fmus = chain_fmus(s, builder)
            m = measure_chain(s, kind, fmus)
            s.details[f"C_{kind}"] = m
            rows += chain_rows(kind, label, m)
        except Exception as e:  # noqa: BLE001
            rows.append(na(f"C.{kind}", f"{label}: master cost per step", "us",
                           f"{type(e).__name__}: {e}"))
    return rows


# -- K: step control against the fixed grid at equal error ----------------------------

def figure_k(s: Settings):
    sys.path.insert(0, str(REPO / "tests"))
    import test_step_control as masses
    from orchestrator.master import Master
    from orchestrator.system import StepControl
    from typed_fmus import C_SOURCES, compile_library, pack
    out = s.tmp / "masses"
    out.mkdir(exist_ok=True)
    fmu = pack(out / "Mass.fmu", masses.model_description(),
               compile_library(C_SOURCES / "masses.c", out, "Mass"), "Mass")

    def timed_run(system):
        started = time.perf_counter()
        r = Master(system).run()
        return r, time.perf_counter() - started

    probe, _ = timed_run(masses.pair(fmu, step=masses.STOP / 1000))
    probe_error = masses.error(probe.rows)
    rows, details = [], []
    for tolerance in (1e-3, 1e-4, 1e-5, 1e-6) + (() if s.quick else (1e-7, 1e-8)):
        r, wall = timed_run(masses.pair(fmu, StepControl(tolerance, 1e-9, 1.0)))
        error = masses.error(r.rows)
        n = masses.fixed_grid_steps(1000 * probe_error / error)
        fixed, fixed_wall = timed_run(masses.pair(fmu, step=masses.STOP / n))
        d = dict(tolerance=tolerance, error=error, accepted=r.step_control["accepted"],
                 rejected=r.step_control["rejected"], wall_s=wall, fixed_steps=n,
                 fixed_error=masses.error(fixed.rows), fixed_wall_s=fixed_wall)
        details.append(d)
        note = (f"error {error:.2e} in {d['accepted']} steps ({d['rejected']} rejected, "
                f"{wall:.2f} s); fixed {n} steps, error {d['fixed_error']:.2e}, "
                f"{fixed_wall:.2f} s")
        rows += [Row(f"K.{tolerance:g}.steps", f"step control tol {tolerance:g}: steps / "
                     "fixed grid's at equal error", d["accepted"] / n, "x", note=note),
                 Row(f"K.{tolerance:g}.wall", f"step control tol {tolerance:g}: wall / "
                     "fixed grid's at equal error", wall / fixed_wall, "x")]
    s.details["K"] = details
    return rows


# -- D: reproduce on 2 workers and on 1 --------------------------------------------------

def figure_d(s: Settings):
    from studies.study import reproduce
    rows = []
    walls = {}
    for workers in (2, 1):
        if workers == 1 and s.skip_d1:
            break
        try:
            wall, result = timed(reproduce, s.tmp / f"reproduce_w{workers}",
                                 workers=workers)
            walls[workers] = {"wall_s": wall, "campaign_wall_s": result["wall_time"]}
            log(f"reproduce on {workers} worker(s): {wall:.1f} s")
        except Exception as e:  # noqa: BLE001
            walls[workers] = {"error": f"{type(e).__name__}: {e}"}
    s.details["D"] = walls
    w2, w1 = walls.get(2, {}), walls.get(1, {})
    what2 = "reproduce wall time, 2 workers"
    rows.append(Row("D.w2", what2, w2["wall_s"], "s", ("<", 60)) if "wall_s" in w2
                else na("D.w2", what2, "s", w2.get("error", "not run"), ("<", 60)))
    if "wall_s" in w1:
        rows.append(Row("D.w1", "reproduce wall time, 1 worker", w1["wall_s"], "s"))
    what = "reproduce speed-up, 2 workers / 1"
    if "wall_s" in w1 and "wall_s" in w2:
        rows.append(Row("D.speedup", what, w1["wall_s"] / w2["wall_s"], "x", (">=", 1.8)))
    else:
        rows.append(na("D.speedup", what, "x", "skipped (--skip-d1)" if s.skip_d1
                       else w1.get("error", w2.get("error", "not run")), (">=", 1.8)))
    return rows


# -- T: tune trials per second, 1 and 2 workers ----------------------------------------

def tune_rate(s: Settings, workers, trials):
    """Trials per wall second from the first trial told to the last, and the whole
    call's wall time."""
    from studies.tune import load_tuning, tune
    tuning = load_tuning(REPO / "scenarios" / "examples" / "tune_toy.toml", "plant",
                         "phi0=-0.2:0.2,dphi0=-0.2:0.2", "mse")
    told = []
    wall, _ = timed(tune, tuning, s.tmp / f"tune_w{workers}", trials, workers=workers,
                    progress=lambda study, row: told.append(time.perf_counter()),
                    announce=lambda text: None)
    return {"trials_per_s": (len(told) - 1) / (told[-1] - told[0]), "wall_s": wall,
            "trials": len(told)}


def figure_t(s: Settings):
    trials = 16 if s.quick else 40
    rates, rows = {}, []
    for workers in (1, 2):
        try:
            rates[workers] = tune_rate(s, workers, trials)
            log(f"tune on {workers} worker(s): {rates[workers]['trials_per_s']:.2f} "
                f"trials/s")
        except Exception as e:  # noqa: BLE001
            rates[workers] = {"error": f"{type(e).__name__}: {e}"}
    s.details["T"] = rates
    for workers in (1, 2):
        what = f"tune trials per second, {workers} worker{'s' * (workers > 1)}"
        r = rates[workers]
        rows.append(Row(f"T.w{workers}", what, r["trials_per_s"], "1/s")
                    if "trials_per_s" in r else na(f"T.w{workers}", what, "1/s", r["error"]))
    if all("trials_per_s" in rates[w] for w in (1, 2)):
        rows.append(Row("T.speedup", "tune trials per second, 2 workers / 1",
                        rates[2]["trials_per_s"] / rates[1]["trials_per_s"], "x"))
    return rows


# -- E: peak memory of A against the recorded data --------------------------------------

def figure_e(s: Settings):
    try:
        cold = cold_case2(s)
    except Exception as e:  # noqa: BLE001
        return [na("E.ratio", "A cold: peak RSS / (3 x data + 200 MB)", "x",
                   f"{type(e).__name__}: {e}", ("<=", 1.0))]
    s.details["E"] = cold
    peak, data = cold["peak_rss_bytes"], cold["data_bytes"]
    return [Row("E.peak", "A cold: peak RSS", peak / MB, "MB"),
            Row("E.data", f"A cold: recorded data ({cold['rows']} rows x "
                          f"{cold['columns']} columns x 8 B)", data / MB, "MB"),
            Row("E.ratio", "A cold: peak RSS / (3 x data + 200 MB)",
                peak / (3 * data + 200 * MB), "x", ("<=", 1.0))]


# -- R: peak memory against the run's length (streaming recording) ----------------------

RUN_LENGTHS = (60.0, 600.0, 6000.0)      # s of Case 2; --quick: without the last


def _rows_in(path):
    """The data rows of a result CSV, counted without holding them."""
    with open(path, "rb") as f:
        return sum(block.count(b"\n") for block in iter(lambda: f.read(1 << 20), b"")) - 1


def figure_s(s: Settings):
    rows, peaks = [], {}
    lengths = RUN_LENGTHS[:-1] if s.quick else RUN_LENGTHS
    for stop_time in lengths:
        id_, what = f"S.{stop_time:g}", f"Case 2 over {stop_time:g} s (fresh process), peak RSS"
        out = s.tmp / "r" / f"case2-{stop_time:g}.csv"
        try:
            wall, peak, _ = fresh_case2(out, stop_time)
            n = _rows_in(out)
            expected = round(stop_time * 1000) + 1
            out.unlink()
            if n != expected:
                raise RuntimeError(f"{n} rows in the CSV, not {expected}")
        except Exception as e:  # noqa: BLE001
            rows.append(na(id_, what, "MB", f"{type(e).__name__}: {e}", ("<", 160)))
            continue
        peaks[stop_time] = peak
        s.details.setdefault("S", {})[f"{stop_time:g}"] = {
            "wall_s": wall, "peak_rss_bytes": peak, "rows": n}
        rows.append(Row(id_, what, peak / MB, "MB", ("<", 160)))
    what = f"peak RSS of the longest run / of the {lengths[0]:g} s run"
    if len(peaks) >= 2 and lengths[0] in peaks:
        longest = max(peaks)
        rows.append(Row("S.ratio", f"{what} ({longest:g} s)",
                        peaks[longest] / peaks[lengths[0]], "x", ("<=", 1.1)))
    else:
        rows.append(na("S.ratio", what, "x", "fewer than two runs measured", ("<=", 1.1)))
    return rows


# -- M: campaign throughput on 1 and 2 local workers -------------------------------------

CAMPAIGN = """
scenario = "{scenario}"
metrics = ["MSE", "IAE_int", "peak"]
samples = {samples}
seed = 1
[experiment]
stop_time = 0.1
[random]
plant.phi0 = {{ uniform = [-0.5, 0.5] }}
"""


def campaign_throughput(s: Settings, workers, runs, tag=""):
    import numpy as np

    from studies.campaign import load_campaign, run_campaign
    path = s.tmp / "campaign_m.toml"
    path.write_text(CAMPAIGN.format(scenario=REPO / "scenarios" / "robustness.toml",
                                    samples=runs))
    finished = []
    started = time.perf_counter()
    table, ran = run_campaign(load_campaign(path), s.tmp / f"campaign_w{workers}{tag}",
                              workers=workers, progress=lambda row: finished.append(
                                  time.perf_counter()), announce=lambda text: None)
    wall = time.perf_counter() - started
    statuses = set(table["status"].to_pylist())
    if ran != runs or statuses != {"ok"}:
        raise RuntimeError(f"{ran} of {runs} runs, statuses {sorted(statuses)}")
    # Rows come back a batch of runs at a time (studies.campaign.batch_size): the rate
    # is taken from the first batch's arrival to the last row, over the runs after it.
    first = sum(1 for t in finished if t - finished[0] < 1e-3)
    span = finished[-1] - finished[0]
    # the runs' own time: the mean, without each worker's first run (it also unpacks
    # and loads the FMUs); what a worker spends between runs is the overhead
    wall_times = table["wall_time"].to_numpy()
    first_of_worker = {}
    for i, worker in enumerate(table["worker"].to_pylist()):
        first_of_worker.setdefault(worker, i)
    later = np.delete(wall_times, list(first_of_worker.values()))
    run_time = float(np.mean(later))
    slot = workers * span / (runs - first)
    return {"workers": workers, "runs": runs, "wall_s": wall, "span_s": span,
            "first_arrival_rows": first, "throughput": (runs - first) / span,
            "mean_run_s": run_time, "median_run_s": float(np.median(later)),
            "overhead": (slot - run_time) / run_time}


def figure_m(s: Settings):
    runs = 40 if s.quick else 200
    m = {}
    for workers in (1, 2):
        try:
            m[workers] = campaign_throughput(s, workers, runs)
            log(f"campaign of {runs} runs on {workers} worker(s): "
                f"{m[workers]['throughput']:.2f} runs/s, overhead "
                f"{100 * m[workers]['overhead']:.1f} %")
        except Exception as e:  # noqa: BLE001
            m[workers] = {"error": f"{type(e).__name__}: {e}"}
    s.details["M"] = m
    rows = []
    for w in (1, 2):
        what = f"campaign throughput, {w} worker{'s' if w > 1 else ''} ({runs} runs)"
        rows.append(Row(f"M.w{w}", what, m[w]["throughput"], "run/s")
                    if "throughput" in m[w] else na(f"M.w{w}", what, "run/s",
                                                    m[w]["error"]))
    what = "campaign speed-up, 2 workers / 1"
    rows.append(Row("M.speedup", what, m[2]["throughput"] / m[1]["throughput"], "x",
                    (">=", 1.8)) if "throughput" in m[1] and "throughput" in m[2]
                else na("M.speedup", what, "x", "a campaign failed", (">=", 1.8)))
    if "mean_run_s" in m[1] and "mean_run_s" in m[2]:
        rows.append(Row("M.contention", "mean run time, 2 workers / 1 (about 1 when "
                        "each worker has a core)", m[2]["mean_run_s"]
                        / m[1]["mean_run_s"], "x"))
    for w, id_ in ((1, "M.overhead"), (2, "M.overhead2")):
        what = f"scheduling overhead per run / run time, {w} worker{'s' if w > 1 else ''}"
        rows.append(Row(id_, what, 100 * m[w]["overhead"], "%", ("<=", 5))
                    if "overhead" in m[w] else na(id_, what, "%", m[w]["error"], ("<=", 5)))
    return rows


# -- R: memory and rate over many runs in one process, instances reused or not -------

def rss_mb():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:")) / 1024


def runs_in_process(checkpoints, reuse, stop_time=0.05):
    """({n: RSS in MB after n runs} for n in ``checkpoints``, runs per second) of
    Case 2 over ``stop_time`` run again and again in this process through the
    Master, as studies.campaign.execute runs it; ``reuse``: instances from
    orchestrator.pool (the default) or fresh ones."""
    from orchestrator import pool
    from orchestrator.api import apply_overrides
    from orchestrator.master import Master
    from orchestrator.scenario import load
    system = apply_overrides(load(CASE2), stop_time=stop_time)
    pool.clear()
    rss, started = {}, time.perf_counter()
    for i in range(1, max(checkpoints) + 1):
        result = Master(system, reuse=reuse).run()
        if result.error is not None:
            raise RuntimeError(f"run {i}: {result.error}")
        if i in checkpoints:
            rss[i] = rss_mb()
    return rss, max(checkpoints) / (time.perf_counter() - started)


def _rss_rows(s: Settings):
    rows = []
    # fresh instances first: what they keep stays kept, where the heap that the
    # reused runs leave free when the pool is cleared would absorb their growth
    fresh, fresh_rate = runs_in_process((50, 150) if s.quick else (100, 300), reuse=False)
    reused, rate = runs_in_process((50, 100, 200, 400) if s.quick
                                   else RSS_RUNS, reuse=True)
    first, last = min(k for k in reused if k >= 100), max(reused)
    s.details["R_rss"] = {"reused_mb": reused, "fresh_mb": fresh, "reused_runs_per_s":
                          rate, "fresh_runs_per_s": fresh_rate}
    for n, mb in reused.items():
        if n >= 100:
            rows.append(Row(f"R.rss{n}", f"RSS after {n} Case 2 runs (0.05 s), reused "
                                         "instances", mb, "MB"))
    rows.append(Row("R.growth", f"RSS growth from run {first} to {last}, reused",
                    reused[last] - reused[first], "MB", ("<", 5)))
    rows.append(Row("R.per_run", "RSS growth per run after run 100, reused",
                    1024 * (reused[last] - reused[first]) / (last - first), "kB"))
    a, b = sorted(fresh)
    rows.append(Row("R.fresh_per_run", f"RSS growth per run (runs {a} to {b}), fresh "
                                       "instances", 1024 * (fresh[b] - fresh[a]) / (b - a),
                    "kB"))
    rows.append(Row("R.rate", "Case 2 (0.05 s) runs per second in one process, reused",
                    rate, "run/s"))
    rows.append(Row("R.rate_fresh", "the same, fresh instances", fresh_rate, "run/s"))
    rows.append(Row("R.speedup", "runs per second, reused / fresh", rate / fresh_rate, "x"))
    return rows


def _campaign_rows(s: Settings):
    from orchestrator import pool
    runs, m = (40 if s.quick else 200), {}
    try:
        for policy in ("none", "known"):
            pool.policy = policy
            m[policy] = campaign_throughput(s, 1, runs, tag=f"-{policy}")
    finally:
        pool.policy = "known"
    s.details["R_campaign"] = m
    what = f"campaign throughput, 1 worker ({runs} runs)"
    return [Row("R.campaign_fresh", f"{what}, fresh instances", m["none"]["throughput"],
                "run/s"),
            Row("R.campaign", f"{what}, reused instances", m["known"]["throughput"],
                "run/s"),
            Row("R.campaign_speedup", "campaign throughput, reused / fresh",
                m["known"]["throughput"] / m["none"]["throughput"], "x")]


def figure_r(s: Settings):
    rows = []
    for part, ids in ((_rss_rows, "R.growth"), (_campaign_rows, "R.campaign")):
        try:
            rows += part(s)
        except Exception as e:  # noqa: BLE001
            rows.append(na(ids, part.__name__.strip("_").replace("_", " "), "-",
                           f"{type(e).__name__}: {e}"))
    return rows


# -- N: native FMUs ------------------------------------------------------------------------

def native_fmus(s: Settings, fmi_version=2):
    """The native FMUs (FMI ``fmi_version``, 2 or 3) built once into the run's
    temporary folder, both versions in one pass."""
    if "native_dir" not in s.cache:
        from fmus.build import build_all
        from fmus.native import NATIVE_MODELS
        out = s.tmp / "native"
        build_all(s.tmp / "native-twins", models=tuple(NATIVE_MODELS), native_dir=out,
                  fmi3_dir=s.tmp / "fmi3")
        s.cache["native_dir"] = out
        s.cache["fmi3_dir"] = s.tmp / "fmi3"
    return s.cache["native_dir" if fmi_version == 2 else "fmi3_dir"]


def _native_walls(s: Settings):
    """{fmi_version: fastest warm wall time of Case 2 with the native FMUs of that
    version} over ``repeats`` runs of each, interleaved (the machine is shared: both
    see the same load), after a warm-up run of each; a version that fails maps to
    its exception."""
    from orchestrator.api import run
    walls = {}
    for version in (2, 3):
        try:
            run(CASE2, fmu_dir=native_fmus(s, version), stop_time=s.warmup_time)
            walls[version] = []
        except Exception as e:  # noqa: BLE001
            walls[version] = e
    for _ in range(s.repeats):
        for version in (2, 3):
            if isinstance(walls[version], Exception):
                continue
            wall, result = timed(run, CASE2, fmu_dir=native_fmus(s, version),
                                 stop_time=s.stop_time)
            if result.error is not None:
                walls[version] = RuntimeError(f"Case 2 stopped early: {result.error}")
                continue
            walls[version].append(wall)
            log(f"Case 2 with native FMI {version}.0 FMUs in this process: {wall:.2f} s")
    return {v: w if isinstance(w, Exception) else min(w) for v, w in walls.items()}


def figure_n(s: Settings):
    rows = []
    what = f"Case 2 ({s.stop_time:g} s) with native FMUs, real-time factor"
    try:
        walls = _native_walls(s)
    except Exception as e:  # noqa: BLE001  (the build)
        walls = {2: e, 3: e}
    for version, id_, target in ((2, "N.ours", (">=", 40)), (3, "N.fmi3", None)):
        label = f"{what}, our master, warm" + (", FMI 3.0 builds" if version == 3 else "")
        if isinstance(walls[version], Exception):
            e = walls[version]
            rows.append(na(id_, label, "x", f"{type(e).__name__}: {e}", target))
        else:
            s.details[id_.replace(".", "_")] = {"wall_s": walls[version]}
            rows.append(Row(id_, label, s.stop_time / walls[version], "x", target))
    if not any(isinstance(w, Exception) for w in walls.values()):
        rows.append(Row("N.fmi3_ratio", "N.fmi3 / N.ours (FMI 3.0 over FMI 2.0 builds, "
                                        "fastest of each, interleaved)",
                        walls[2] / walls[3], "x"))
    try:
        from orchestrator import scenario, ssp
        native = native_fmus(s)
        path = ssp.export(scenario.load(CASE2, native), s.tmp / "case2-native.ssp")
        steps = int(round(s.stop_time / 1e-3))
        per_step, load, first = libcosim_per_step(path, steps)
        wall = load + first + per_step * (steps - 1)
        s.details["N_libcosim"] = {"loop_s_per_step": per_step, "load_s": load,
                                   "init_and_first_step_s": first, "wall_s": wall}
        rows.append(Row("N.libcosim", f"{what}, libcosim on the native SSP (loading "
                                      "included)", s.stop_time / wall, "x"))
    except Exception as e:  # noqa: BLE001
        rows.append(na("N.libcosim", f"{what}, libcosim on the native SSP", "x",
                       f"{type(e).__name__}: {e}"))
    return rows


# -- X: model-exchange FMUs, ours against FMPy's simulate_fmu ------------------------------

#: (label, model, stop time, communication step / FMPy's output interval, start values)
ME_CASES = (("ball", "BouncingBall", 2.5, 1e-3, {}),   # 2.5 s: before the Zeno point
            ("vdp", "VanDerPol", 20.0, 1e-2, {}))


def me_fmus(s: Settings):
    """tests/me_fmus.py's model-exchange C FMUs, built once per benchmark run."""
    if "me_fmus" not in s.cache:
        tests = str(REPO / "tests")
        if tests not in sys.path:
            sys.path.insert(0, tests)
        from me_fmus import build_me_fmus
        out = s.tmp / "me_fmus"
        out.mkdir()
        s.cache["me_fmus"] = build_me_fmus(out)
    return s.cache["me_fmus"]


def _me_pair(fmu, stop, step, values, rtol=1e-6):
    """(ours, FMPy's): two calls running the ME FMU over ``stop`` s with CVODE at
    ``rtol``, a row every ``step`` (FMPy: record_events=False, as our rows)."""
    from fmpy import simulate_fmu
    from orchestrator.api import run
    from orchestrator.system import Component, Experiment, System
    system = System(name="me", source="<bench>", connections=[],
                    components={"m": Component("m", fmu, dict(values), kind="me",
                                               solver={"rtol": rtol})},
                    experiment=Experiment(stop_time=stop, step=step))

    def ours():
        result = run(system)
        if result.error is not None:
            raise RuntimeError(f"our run stopped early: {result.error}")
        return len(result.rows)

    def theirs():
        return len(simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=stop,
                                output_interval=step, relative_tolerance=rtol,
                                start_values=dict(values), record_events=False))
    return ours, theirs


def figure_x(s: Settings):
    """Each ME FMU run by ours and by FMPy's simulate_fmu (CVODE, rtol 1e-6, the
    same rows), interleaved ``repeats`` times after one warm-up run of each; the
    fastest repeat of each counts, wall time of the whole call (loading included)."""
    rows = []
    for label, model, stop, step, values in ME_CASES:
        what = f"ME {model} over {stop:g} s, a row every {step:g} s"
        try:
            ours, theirs = _me_pair(me_fmus(s)[model], stop, step, values)
            if ours() != theirs():
                raise RuntimeError("ours and FMPy's give different numbers of rows")
            walls = {"ours": [], "fmpy": []}
            for _ in range(max(s.repeats, 3)):
                walls["ours"].append(timed(ours)[0])
                walls["fmpy"].append(timed(theirs)[0])
            best = {k: min(v) for k, v in walls.items()}
            s.details[f"X_{label}"] = walls
            rows += [Row(f"X.{label}.ours", f"{what}: ours", best["ours"], "s"),
                     Row(f"X.{label}.fmpy", f"{what}: FMPy simulate_fmu", best["fmpy"],
                         "s"),
                     Row(f"X.{label}.ratio", f"{what}: ours / FMPy",
                         best["ours"] / best["fmpy"], "x")]
        except Exception as e:  # noqa: BLE001
            rows.append(na(f"X.{label}.ratio", f"{what}: ours / FMPy", "x",
                           f"{type(e).__name__}: {e}"))
    return rows


# -- V: the whole quadrotor --------------------------------------------------------------

def vehicle_native_dir(s: Settings):
    """A folder of every FMU the circle and its variants name: the native twin of
    each that has one (the whole stack: Trajectory, PositionLoop, ASTFTSMC, Mixer,
    Multirotor), the pythonfmu build of the others (the variants' third-party FMUs,
    which the scenario loads but the base run does not use). (the folder, the
    stack's native ones)"""
    from fmus.build import DEFAULT_OUTPUT
    native = native_fmus(s)
    out = s.tmp / "vehicle-native"
    out.mkdir(exist_ok=True)
    for fmu in Path(DEFAULT_OUTPUT).resolve().glob("*.fmu"):
        twin = native / fmu.name
        (out / fmu.name).symlink_to(twin if twin.exists() else fmu)
    stack = ("Trajectory", "PositionLoop", "ASTFTSMC", "Mixer", "Multirotor")
    return out, [name for name in stack if (native / f"{name}.fmu").exists()]


def rotorpy_circle(stop_time, step=1e-3):
    """Wall time of rotorpy.simulate with its SE3Control on its Hummingbird over the
    circle.toml trajectory (start on it), at the same step."""
    os.environ.setdefault("SCIPY_ARRAY_API", "1")
    import numpy as np
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.estimators.nullestimator import NullEstimator
    from rotorpy.sensors.external_mocap import MotionCapture
    from rotorpy.sensors.imu import Imu
    from rotorpy.simulate import simulate
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.wind.default_winds import NoWind
    from rotorpy.world import World
    start = {"x": np.array([1.0, 0, 1]), "v": np.array([0, 2 * np.pi * 0.2, 0]),
             "q": np.array([0, 0, 0, 1.0]), "w": np.zeros(3), "wind": np.zeros(3),
             "rotor_speeds": np.full(4, 469.2042233735731)}
    traj = ThreeDCircularTraj(center=np.array([0, 0, 1.0]), radius=np.array([1.0, 1, 0]),
                              freq=np.array([0.2, 0.2, 0]))
    wall, _ = timed(simulate, World.empty((-3, 3, -3, 3, -3, 3)), start,
                    Multirotor(quad_params, initial_state=start), SE3Control(quad_params),
                    traj, NoWind(), Imu(sampling_rate=1 / step),
                    MotionCapture(sampling_rate=1 / step), NullEstimator(), stop_time,
                    step, 0.25, False, terminate=False)
    return wall


def _circle_rtf(fmu_dir, stop_time, warmup):
    """(wall s, this process's CPU s) of the circle, after a warm-up run. The CPU
    time is what the run costs on a core of its own: on the shared machine the wall
    time also counts the other processes' turns."""
    from orchestrator.api import run
    run(CIRCLE, fmu_dir=fmu_dir, stop_time=warmup)
    cpu = time.process_time()
    wall, result = timed(run, CIRCLE, fmu_dir=fmu_dir, stop_time=stop_time)
    cpu = time.process_time() - cpu
    if result.error is not None:
        raise RuntimeError(f"circle stopped early: {result.error}")
    return wall, cpu


def figure_v(s: Settings):
    """The circle (20 s; --quick 2 s): real-time factor with the pythonfmu FMUs and
    with the native twins that exist, and RotorPy's own simulate (SE3 on its
    Hummingbird, the same trajectory and step) in the same run, as a ratio."""
    stop = 20.0 if not s.quick else 2.0
    what = f"circle ({stop:g} s) of the whole quadrotor, real-time factor"
    rows, walls, cpus = [], {}, {}
    try:
        from fmus.build import DEFAULT_OUTPUT
        walls["py"], cpus["py"] = _circle_rtf(DEFAULT_OUTPUT, stop, s.warmup_time)
        rows.append(Row("V.pythonfmu", f"{what}, pythonfmu FMUs, warm",
                        stop / walls["py"], "x", (">=", 8)))
        rows.append(Row("V.pythonfmu.cpu", f"{what} over this process's CPU time, "
                        "pythonfmu FMUs", stop / cpus["py"], "x"))
    except Exception as e:  # noqa: BLE001
        rows.append(na("V.pythonfmu", f"{what}, pythonfmu FMUs", "x",
                       f"{type(e).__name__}: {e}", (">=", 8)))
    try:
        folder, chosen = vehicle_native_dir(s)
        walls["native"], cpus["native"] = _circle_rtf(folder, stop, s.warmup_time)
        which = "every FMU native" if len(chosen) == 5 else \
            f"native {', '.join(chosen)} (the others pythonfmu)"
        rows.append(Row("V.native", f"{what}, {which}, warm", stop / walls["native"], "x",
                        (">=", 30)))
        rows.append(Row("V.native.cpu", f"{what} over this process's CPU time, native",
                        stop / cpus["native"], "x"))
    except Exception as e:  # noqa: BLE001
        rows.append(na("V.native", f"{what}, native twins", "x",
                       f"{type(e).__name__}: {e}", (">=", 30)))
    try:
        walls["rotorpy"] = rotorpy_circle(stop)
        rows.append(Row("V.rotorpy", f"{what}, rotorpy.simulate (SE3, its Hummingbird, "
                        "RK45 per step)", stop / walls["rotorpy"], "x"))
        for key, label in (("py", "pythonfmu"), ("native", "native")):
            if key in walls:
                rows.append(Row(f"V.ratio.{label}", f"rotorpy.simulate wall over ours "
                                f"({label})", walls["rotorpy"] / walls[key], "x"))
    except Exception as e:  # noqa: BLE001
        rows.append(na("V.rotorpy", f"{what}, rotorpy.simulate", "x",
                       f"{type(e).__name__}: {e}"))
    s.details["V"] = {"stop_time_s": stop, "walls_s": walls, "cpu_s": cpus}
    return rows


# -- table and main --------------------------------------------------------------------

def fmt(value):
    if value is None:
        return "n/a"
    return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"


def print_table(header, rows, out=sys.stdout):
    for line in header:
        print(line, file=out)
    widths = (max([len(r.id) for r in rows] + [2]), max([len(r.what) for r in rows] + [4]))
    print(f"{'id':{widths[0]}}  {'what':{widths[1]}}  {'value':>8}  {'unit':5} "
          f"{'target':9} status", file=out)
    for r in rows:
        target = "-" if r.target is None else f"{r.target[0]} {r.target[1]:g}"
        print(f"{r.id:{widths[0]}}  {r.what:{widths[1]}}  {fmt(r.value):>8}  {r.unit:5} "
              f"{target:9} {r.status}", file=out)
    notes = [r for r in rows if r.note]
    if notes:
        print("notes:", file=out)
        for r in notes:
            print(f"  {r.id}: {r.note}", file=out)


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default=FIGURES,
                        help="figures to run, e.g. A,C (default: all of A,B,C,D,E,K,M,N,R,S,T,V,X)")
    parser.add_argument("--quick", action="store_true",
                        help="short runs, one repeat, D skipped unless --only names it")
    parser.add_argument("--json", type=Path, default=DEFAULT_JSON,
                        help=f"where to write the results (default: {DEFAULT_JSON})")
    parser.add_argument("--skip-d1", action="store_true",
                        help="D: skip the 1-worker reproduce (no speed-up figure)")
    args = parser.parse_args(argv)
    only = [f.strip().upper() for f in args.only.replace(",", " ").split()]
    only = [c for f in only for c in f]
    bad = [f for f in only if f not in FIGURES]
    if bad:
        parser.error(f"--only: unknown figure(s) {', '.join(bad)} (figures: A-E, K, M, N, R, S, T, V, X)")
    args.figures = [f for f in FIGURES if f in only]
    if args.quick and args.only == FIGURES:
        args.figures.remove("D")
    return args


def main(argv=None):
    args = parse_args(argv)
    for path in (str(REPO), str(HERE)):        # the project, then bench/chains.py
        if path not in sys.path:
            sys.path.insert(0, path)
    figures = {"A": figure_a, "B": figure_b, "C": figure_c, "D": figure_d, "E": figure_e,
               "K": figure_k, "M": figure_m, "N": figure_n, "R": figure_r, "S": figure_s,
               "T": figure_t, "V": figure_v, "X": figure_x}
    info = {"machine": machine(), "commit": git_commit(), "quick": args.quick,
            "figures_run": args.figures}
    m = info["machine"]
    header = [f"bench/run.py{' --quick' if args.quick else ''}: figures "
              f"{', '.join(args.figures)}",
              f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, load "
              f"{' '.join(map(str, m['load_average_at_start']))} at start",
              f"commit:  {info['commit']}"]
    rows = []
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="astftsmc_bench_") as tmp:
        s = Settings.of(args, Path(tmp))
        info["settings"] = {k: v for k, v in asdict(s).items()
                            if k not in ("tmp", "cache", "details")}
        for f in args.figures:
            print(f"[{time.perf_counter() - started:6.1f} s] figure {f} ...",
                  file=sys.stderr, flush=True)
            rows += figures[f](s)
    info["wall_s"] = time.perf_counter() - started
    header.append(f"wall:    {info['wall_s']:.0f} s for the whole suite")
    print_table(header, rows)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({**info, "rows": [r.as_dict() for r in rows],
                                     "details": s.details}, indent=2, default=str))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    # this checkout's project before an installed one (the import below comes first)
    sys.path.insert(0, str(REPO))
    # pythonfmu's binaries can abort the interpreter's teardown once all is written
    from orchestrator.slave import exit_without_teardown
    exit_without_teardown(main())
