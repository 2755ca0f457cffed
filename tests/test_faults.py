"""Faults during a run, as a user meets them on the command line: a signal, a plant
refusing a step, and many runs in one process (issue: reliability)."""

import os
import pty
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from orchestrator.api import run
from orchestrator.scenario import load
from orchestrator.slave import _extraction_root

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _cli(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "orchestrator", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kwargs)


def _read_terminal(fd, until=None, timeout=120):
    """What a process wrote to the terminal whose master side is ``fd``: up to and
    including the first ``until`` (bytes), or to its end (its last writer gone)
    when ``until`` is None. AssertionError if neither comes within ``timeout`` s."""
    read = b""
    deadline = time.monotonic() + timeout
    while until is None or until not in read:
        left = deadline - time.monotonic()
        assert left > 0, f"nothing more within {timeout} s: ...{read.decode()[-300:]!r}"
        ready, _, _ = select.select([fd], [], [], left)
        if not ready:
            continue
        try:
            chunk = os.read(fd, 4096)
        except OSError:                 # EIO: every writer closed its side
            chunk = b""
        if not chunk:
            assert until is None, f"it ended first: ...{read.decode()[-300:]!r}"
            return read
        read += chunk
    return read


@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_to_a_running_run_keeps_every_row_and_exits_128_plus_it(
        tmp_path, fmu_dir, signum, status):
    """SIGTERM (or Ctrl-C's SIGINT) ends the run at the next communication point:
    the CSV has every row before it, the JSON says why, no FMU is blamed. Its
    stderr is a terminal, as a user's: the signal is sent once the progress bar it
    draws there while stepping (after 2 s) has appeared."""
    name = signal.Signals(signum).name
    out = tmp_path / "case2.csv"
    terminal, its_side = pty.openpty()
    try:
        p = subprocess.Popen([sys.executable, "-m", "orchestrator", "run",
                              str(SCENARIOS / "case2.toml"), "--fmu-dir", str(fmu_dir),
                              "--stop-time", "3600", "--output-file", str(out)],
                             stdout=subprocess.DEVNULL, stderr=its_side)
        os.close(its_side)
        try:
            shown = _read_terminal(terminal, until=b"step/s")  # tqdm's bar: stepping
            p.send_signal(signum)
            shown += _read_terminal(terminal)
            assert p.wait(timeout=60) == status, shown[-300:]
        finally:
            p.kill()
            p.wait()
    finally:
        os.close(terminal)
    stderr = shown.decode()
    assert "Traceback" not in stderr and "fmi2" not in stderr
    assert f"interrupted by {name} at t=" in stderr
    rows = read_csv(str(out))
    n = len(rows)
    assert 1 < n < 3_600_001
    assert np.all(rows["time"] == np.arange(n) / 1000)        # every row, in order
    assert np.all(np.isfinite(rows["plant.theta"]))
    meta = out.with_suffix(".json").read_text()
    assert f"interrupted by {name}" in meta


def test_a_gain_that_overflows_the_law_stops_at_the_first_non_finite_output(tmp_path,
                                                                             fmu_dir):
    """lam = 1e300 is finite, but what it makes of the loop is not: the run stops at
    the first NaN or inf after an exchange, naming that output (here the plant's
    angle, after the first step) and the time, exit 1."""
    out = tmp_path / "huge.csv"
    p = _cli("run", SCENARIOS / "case2.toml", "--fmu-dir", fmu_dir, "--stop-time", 1,
             "--set", "controller.lam=1e300", "--output-file", out)
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 1, stderr
    message = stderr.strip().splitlines()[-1]
    assert re.match(r"error: (plant|controller)\.\w+ = (nan|-?inf) at t=0\.001 s: an "
                    r"output that is not a finite number", message), message
    rows = read_csv(str(out))
    assert all(np.isfinite(rows[n]).all() for n in rows.dtype.names)


def test_gimbal_lock_mid_run_names_the_plant_and_the_angle(tmp_path, fmu_paths):
    """The plant is instantiated before the reference, whose logger FMPy's proxy
    would keep: the plant's reason still reaches the plant's error, and a refused
    step is a failure, not a request to terminate."""
    scenario = tmp_path / "lock.toml"
    scenario.write_text(f'''
[experiment]
stop_time = 2.0
step = 0.001
[components.plant]
fmu = "{fmu_paths["QuadrotorAttitude"]}"
parameters = {{ theta0 = 1.45, u_theta = 0.5 }}
[components.reference]
fmu = "{fmu_paths["AttitudeReference"]}"
''')
    p = _cli("run", scenario, "--output-file", tmp_path / "lock.csv")
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 1, (stdout, stderr)
    message = stderr.strip().splitlines()[-1]
    assert message.startswith("error: plant: fmi2DoStep at t=")
    assert "returned discard" in message and "gimbal lock" in message
    assert "theta=" in message and "cos_theta_min=0.05" in message
    assert "terminate" not in stdout + stderr
    rows = read_csv(str(tmp_path / "lock.csv"))
    assert np.all(np.abs(np.cos(rows["plant.theta"])) >= 0.05)


def _rss_kib():
    with open(f"/proc/{os.getpid()}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])


def test_fifty_runs_in_one_process_leave_nothing_and_do_not_grow(fmu_dir):
    """Each FMU file is unpacked once per process (then reused) and removed at exit;
    fifty short Case 2 runs add no folder after the first and grow the RSS by less
    than 10 % after the first ten (measured here: 7 %, the warm-up of the first 50
    runs, which instances reused or fresh both show; bench figure R measures the
    growth after it)."""
    system = load(SCENARIOS / "case2.toml", fmu_dir)
    rss = []
    folders = []
    for i in range(50):
        r = run(system, stop_time=0.02)
        assert r.error is None and len(r.rows) == 21
        root = Path(_extraction_root[0].path)
        folders.append(sorted(p.name for p in root.iterdir()))
        rss.append(_rss_kib())
    assert all(f == folders[0] for f in folders)       # the first run's, reused
    assert {f.split("-")[0] for f in folders[0]} >= {c.fmu.stem for c in
                                                      system.components.values()}
    print(f"RSS after 10 runs {rss[9]} KiB, after 50 {rss[-1]} KiB")
    assert rss[-1] < 1.10 * rss[9], rss
