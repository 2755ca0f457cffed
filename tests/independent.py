"""Helpers shared by the tests that check FMUs against independent implementations:
FMPy's communication grid and input tables, a plain RK4 with held inputs, and the
Euler-angle kinematics written with numpy from the spec (not from astftsmc); and the
command line run as a user runs it."""

import contextlib
import io
import math
import os
import signal
import subprocess
import sys
import tempfile

import numpy as np
from fmpy import simulate_fmu


def orchestrator_cli(*args, process=False, cwd=None, env=None, **kwargs):
    """``python -m orchestrator ARGS``, its exit status and output captured as text
    (a subprocess.CompletedProcess). Run in this process by ``orchestrator.cli.main``
    unless ``process`` or ``kwargs`` (preexec_fn ...) ask for a process of its own:
    what most tests check of a command (its status, lines and files) is main()'s, and
    each Python start costs 0.3-0.6 s of CPU. A process proves something only for
    signals, resource limits, what is left at the interpreter's exit, and a package
    imported from elsewhere."""
    argv = [str(a) for a in args]
    if process or kwargs:
        return subprocess.run([sys.executable, "-m", "orchestrator", *argv], cwd=cwd,
                              env=env, capture_output=True, text=True, **kwargs)
    from orchestrator.cli import main
    with _as_a_command(cwd, env) as (out, err):
        try:
            code = main(argv)
        except SystemExit as e:         # argparse's usage errors, --help, --version
            code = e.code if isinstance(e.code, int) else 0 if e.code is None else 1
            if isinstance(e.code, str):
                print(e.code, file=sys.stderr)
    return subprocess.CompletedProcess(["python", "-m", "orchestrator", *argv], code,
                                       out.getvalue(), err.getvalue())


def fmpy_cli(*args, cwd=None):
    """``python -m fmpy ARGS`` (fmpy/__main__.py calls fmpy.cli.main, which reads
    sys.argv) run in this process, its exit status and output captured as text (a
    subprocess.CompletedProcess): an exception main() lets out is status 1 with its
    traceback on stderr, as the interpreter would give. What a process would add is
    its exit, which tests/test_fmpy_exit.py checks on its own (pythonfmu's teardown);
    each Python start with fmpy costs 0.5-1 s of CPU."""
    import traceback

    from fmpy.cli import main
    argv = ["fmpy", *(str(a) for a in args)]
    saved = sys.argv
    with _as_a_command(cwd, None) as (out, err):
        sys.argv = argv
        try:
            main()
            code = 0
        except SystemExit as e:         # validate's sys.exit(problems), usage errors
            code = e.code if isinstance(e.code, int) else 0 if e.code is None else 1
            if isinstance(e.code, str):
                print(e.code, file=sys.stderr)
        except Exception:
            traceback.print_exc()
            code = 1
        finally:
            sys.argv = saved
    return subprocess.CompletedProcess(["python", "-m", *argv], code, out.getvalue(),
                                       err.getvalue())


_SIGNALS = [s for s in ("SIGINT", "SIGTERM", "SIGPIPE") if hasattr(signal, s)]


@contextlib.contextmanager
def _as_a_command(cwd, env):
    """A command's own working folder, environment (with $TMPDIR read anew), standard
    streams and signal handlers, and this process's back afterwards."""
    saved = (os.getcwd(), dict(os.environ), tempfile.tempdir,
             {s: signal.getsignal(getattr(signal, s)) for s in _SIGNALS})
    out, err = io.StringIO(), io.StringIO()
    try:
        if env is not None:
            os.environ.clear()
            os.environ.update(env)
        tempfile.tempdir = None
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            yield out, err
    finally:
        os.chdir(saved[0])
        os.environ.clear()
        os.environ.update(saved[1])
        tempfile.tempdir = saved[2]
        for name, handler in saved[3].items():
            signal.signal(getattr(signal, name), handler)


def comm_grid(stop_time, h):
    """The communication points FMPy uses: start_time + k * h with start_time = 0."""
    n = int(round(stop_time / h))
    return np.arange(n + 1) * h


def input_table(t, signals):
    """Structured array with a 'time' column and one column per input (dict order)."""
    table = np.zeros(len(t), dtype=[("time", np.float64)]
                     + [(name, np.float64) for name in signals])
    table["time"] = t
    for name, values in signals.items():
        table[name] = values
    return table


def run(path, stop_time, h, table=None, start_values=None, output=None):
    return simulate_fmu(str(path), start_time=0.0, stop_time=stop_time, step_size=h,
                        output_interval=h, input=table,
                        start_values=dict(start_values or {}), output=output)


def columns(result, names):
    return np.column_stack([result[n] for n in names])


def substep_count(step, internal_step):
    """n = ceil(step / internal_step), with a relative slack of 1e-9.

    The slack matters: FMPy's steps are t_{k+1} - t_k, e.g. 0.0010000000000000009 for
    a nominal 1e-3, and a bare ceil would then give 11 substeps of 1e-4 instead of 10.
    """
    return max(1, math.ceil(step / internal_step - 1e-9))


def rk4(f, x, h):
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate_held(f, x, step, internal_step):
    """One communication step: n equal RK4 substeps of x' = f(x), inputs held in f."""
    n = substep_count(step, internal_step)
    for _ in range(n):
        x = rk4(f, x, step / n)
    return x


def psi_matrix(phi, theta):
    """Psi(Theta): body rates w = Psi x2. Written so that complex angles work."""
    return np.array([[1.0, 0.0, -np.sin(theta)],
                     [0.0, np.cos(phi), np.sin(phi) * np.cos(theta)],
                     [0.0, -np.sin(phi), np.cos(phi) * np.cos(theta)]])


def cross_matrix(g):
    """K[g] with K[g] v = g x v."""
    return np.array([[0.0, -g[2], g[1]], [g[2], 0.0, -g[0]], [-g[1], g[0], 0.0]])


def sig(y, p):
    """|y|^p sign(y), never y**p on a negative y."""
    return np.sign(y) * np.abs(y) ** p


# -- probing an FMU through orchestrator.slave ------------------------------------

def same_instant_reactions(path, inputs, outputs, base, parameters):
    """{input: outputs that change when it changes within an instant}, after one
    doStep so that every state is generic."""
    from orchestrator.slave import Slave
    s = Slave(path, "probe")
    try:
        s.initialize(0.0, values={**base, **parameters})
        s.do_step(0.0, 1e-3)
        before = dict(zip(outputs, s.get(outputs)))
        reacts = {}
        for name in inputs:
            s.set({name: base[name] + 0.0123})
            after = dict(zip(outputs, s.get(outputs)))
            reacts[name] = {o for o in outputs if after[o] != before[o]}
            s.set({name: base[name]})
            assert s.get(outputs) == [before[o] for o in outputs]
        return reacts
    finally:
        s.free()


def refusal(path, values, name="refusing"):
    """The FMUError with which exitInitializationMode refuses ``values``."""
    import pytest

    from orchestrator.slave import FMUError, slave
    s = slave(path, name)              # FMI 2.0 or 3.0, by the FMU's version
    try:
        s.setup(0.0)
        s.set(values)
        s.enter_initialization()
        with pytest.raises(FMUError) as info:
            s.exit_initialization()
    finally:
        s.free()
    return info.value


# -- computing an independent reference once per test session ----------------------

def _key(value):
    if isinstance(value, dict):
        return tuple(sorted((k, _key(v)) for k, v in value.items()))
    if isinstance(value, (list, tuple)):
        return tuple(_key(v) for v in value)
    if isinstance(value, np.ndarray):
        return (value.shape, value.dtype.str, value.tobytes())
    if callable(value):
        return id(value)
    return value


def memoized(function):
    """``function`` remembering its results by the values of its arguments (dicts,
    lists and arrays by content): a reference that several tests (or both kernels'
    runs of one test) compare against is computed once. Results come back as copies,
    so no test can change another's."""
    import copy
    import functools
    results = {}

    @functools.wraps(function)
    def remembered(*args, **kwargs):
        key = (_key(args), _key(kwargs))
        if key not in results:
            results[key] = function(*args, **kwargs)
        return copy.deepcopy(results[key])
    return remembered


# -- libcosim (the Open Simulation Platform) on an SSP ---------------------------------

def libcosim_record(ssp_path, variables, steps):
    """libcosim's run of an SSP (its fixed-step algorithm at 1 ms): after each of
    ``steps`` steps, the values of ``variables`` ([(instance, variable)], Reals) its
    last-value observer holds. Needs libcosimpy (fails under CI=true without it)."""
    import needs
    lc = needs.module("libcosimpy.CosimExecution")
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    ex = lc.CosimExecution.from_ssp_file(str(ssp_path), step_size=1_000_000)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    index = {name: ex.slave_index_from_instance_name(name) for name, _ in variables}
    refs = {name: {v.name.decode(): v.reference for v in ex.slave_variables(i)}
            for name, i in index.items()}
    rows = []
    for _ in range(steps):
        assert ex.step(1)
        rows.append([observer.last_real_values(index[n], [refs[n][v]])[0]
                     for n, v in variables])
    return np.array(rows)


def case2_difference_from_libcosim(ssp_path, steps=2000):
    """Max |difference| of the plant's angles and the torques between libcosim's run
    of a Case 2 SSP and our Jacobi with feedthrough = false (libcosim's exchange:
    every slave steps, then every output is read and every input set; its observer
    samples after the reads, so a feedthrough output carries the previous point's
    inputs, as ours does then), both counting time in nanoseconds."""
    from orchestrator import ssp
    from orchestrator.api import run
    axes = ("phi", "theta", "psi")
    variables = [("plant", a) for a in axes] + [("controller", f"u_{a}") for a in axes]
    theirs = libcosim_record(ssp_path, variables, steps)
    ours = run(ssp.load(ssp_path), stop_time=steps * 1e-3, algorithm="jacobi",
               feedthrough=False).rows
    mine = np.column_stack([ours[f"{n}.{v}"] for n, v in variables])[1:]
    return float(np.max(np.abs(theirs - mine)))
