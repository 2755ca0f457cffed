"""Campaigns (studies.campaign, `python -m orchestrator campaign`): a grid gives the
rows of the single runs, a seeded Monte Carlo does not depend on who runs it (this
process, local workers, a real `dask scheduler` with two `dask worker`s on loopback),
a worker killed mid-campaign costs no row, SIGINT and --resume give the table of an
uninterrupted campaign, and bad campaign files are refused in one line before any
worker starts. Short runs (0.1-0.3 s simulated) keep it cheap."""

import contextlib
import os
import itertools
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from independent import orchestrator_cli
from orchestrator.api import run
from orchestrator.recording import unqualified
from studies import campaign as campaign_module
from studies.campaign import METRICS, load_campaign, run_campaign
from studies.metrics import control_metrics

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "robustness.toml"
#: columns that say where and how fast a run ran, not what it computed
WHERE = ["wall_time", "worker"]

MONTE_CARLO = f"""
scenario = "{SCENARIO}"
variants = ["ASTFTSMC", "ASTSMC", "CascadedPID"]
metrics = {list(METRICS)!r}
samples = 8
seed = 11
[experiment]
stop_time = 0.2
[random]
plant.Jxx = {{ uniform = [-0.3, 0.3], relative = true }}
plant.phi0 = {{ normal = [0.0, 0.4] }}
"plant.theta0" = {{ truncated_normal = [0.0, 0.3, -0.5, 0.5] }}
"""


def _file(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _what(table):
    """The rows without WHERE, each float as its bytes: bit for bit, nan equal to nan
    (pyarrow's equals says nan != nan)."""
    return [{k: np.float64(v).tobytes() if isinstance(v, float) else v
             for k, v in row.items()} for row in table.drop_columns(WHERE).to_pylist()]


@pytest.fixture(scope="module")
def mc_file(tmp_path_factory):
    return _file(tmp_path_factory.mktemp("mc"), MONTE_CARLO)


@pytest.fixture(scope="module")
def mc_reference(mc_file, fmu_dir, tmp_path_factory):
    """The Monte Carlo campaign run in this process, one run after the other."""
    table, ran = run_campaign(load_campaign(mc_file, fmu_dir),
                              tmp_path_factory.mktemp("mc-here"), workers=1,
                              announce=lambda text: None)
    assert ran == 24 and table["status"].to_pylist() == ["ok"] * 24
    return table


def _campaign_cli(*args):
    return [sys.executable, "-m", "orchestrator", "campaign", *map(str, args)]


def test_grid_rows_equal_single_runs_bit_for_bit(tmp_path, fmu_dir):
    lam, phi0 = [4.0, 8.0, 16.0], np.linspace(0.2, 1.0, 3).tolist()
    path = _file(tmp_path, f"""
scenario = "{SCENARIO}"
metrics = {list(METRICS)!r}
[experiment]
stop_time = 0.1
[grid]
"controller.lam" = {lam!r}
plant.phi0 = {{ linear = [0.2, 1.0, 3] }}
""")
    table, _ = run_campaign(load_campaign(path, fmu_dir), tmp_path / "out", workers=1,
                            announce=lambda text: None)
    rows = table.to_pylist()
    assert len(rows) == 9
    assert sorted((r["controller.lam"], r["plant.phi0"]) for r in rows) == \
        sorted(itertools.product(lam, phi0))
    for r in rows:
        single = run(SCENARIO, fmu_dir, stop_time=0.1, values={
            "controller.lam": r["controller.lam"], "plant.phi0": r["plant.phi0"]})
        assert single.error is None
        m = control_metrics(unqualified(single.rows))
        assert r["status"] == "ok"
        bits = lambda x: np.float64(x).tobytes()  # noqa: E731 - bit for bit, nan too
        assert {k: bits(r[k]) for k in METRICS} == {k: bits(m[k][1]) for k in METRICS}


def test_monte_carlo_is_reproducible_and_independent_of_the_workers(
        mc_file, mc_reference, fmu_dir, tmp_path):
    table, _ = run_campaign(load_campaign(mc_file, fmu_dir), tmp_path / "w2", workers=2,
                            announce=lambda text: None)
    assert _what(table) == _what(mc_reference)
    rows = mc_reference.to_pylist()
    J = np.array([r["plant.Jxx"] for r in rows])
    assert np.all(np.abs(J / 0.0552 - 1) <= 0.3)           # the FMU's Jxx, +-30 %
    assert np.all(np.abs([r["plant.theta0"] for r in rows]) <= 0.5)
    by_sample = {}
    for r in rows:      # every variant of a sample meets the same draws
        by_sample.setdefault(r["index"] // 3, set()).add(
            (r["plant.Jxx"], r["plant.phi0"], r["plant.theta0"]))
    assert all(len(d) == 1 for d in by_sample.values())
    assert len({d.pop() for d in by_sample.values()}) == 8


def test_failures_and_the_wall_clock_limit_are_rows(tmp_path, fmu_dir):
    """theta0 = 1.56 rad starts the plant in its gimbal-lock guard (|cos| < 0.05); a
    30 s run cannot finish within the 1 s limit (it takes several seconds)."""
    path = _file(tmp_path, f"""
scenario = "{SCENARIO}"
metrics = ["MSE"]
time_limit = 1.0
[experiment]
stop_time = 30.0
[grid]
plant.theta0 = [0.1, 1.56]
""")
    table, _ = run_campaign(load_campaign(path, fmu_dir), tmp_path / "out", workers=1,
                            announce=lambda text: None)
    slow, locked = table.to_pylist()
    assert slow["status"] == "timeout" and "wall-clock limit of 1 s" in slow["error"]
    assert 1.0 <= slow["wall_time"] < 1.5        # checked every 100 steps (0.1 s)
    assert locked["status"] == "failed" and "gimbal lock" in locked["error"]
    assert np.isnan(slow["MSE"]) and np.isnan(locked["MSE"])


def test_traces_are_the_runs_rows(tmp_path, fmu_dir):
    path = _file(tmp_path, f"""
scenario = "{SCENARIO}"
[experiment]
stop_time = 0.1
[grid]
plant.phi0 = [0.3, 0.7]
""")
    table, _ = run_campaign(load_campaign(path, fmu_dir), tmp_path / "out", workers=1,
                            traces=True, announce=lambda text: None)
    for row in table.to_pylist():
        trace = pq.read_table(tmp_path / "out" / "traces"
                              / f"run-{row['index']:07d}.parquet")
        single = run(SCENARIO, fmu_dir, stop_time=0.1,
                     values={"plant.phi0": row["plant.phi0"]}).rows
        assert trace.column_names == list(single.dtype.names)
        for name in single.dtype.names:
            assert np.array_equal(trace[name].to_numpy(), single[name])


# -- a real cluster: `dask scheduler` and two `dask worker`s on loopback ---------------

@contextlib.contextmanager
def real_cluster():
    """`dask scheduler` and two `dask worker`s (each a nanny and its worker process)
    on 127.0.0.1: (address, the two `dask worker` processes)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    started = [subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port",
                                        str(port), "--no-dashboard"], cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            started.append(subprocess.Popen(
                dask + ["worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                        "--nworkers", "1", "--no-dashboard"], cwd=ROOT,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from dask.distributed import Client
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address, started[1:]
    finally:
        import psutil
        for p in reversed(started):
            # each worker process with its nanny: a nanny whose worker was restarted
            # took 8 s to stop the new one on its own
            try:
                children = psutil.Process(p.pid).children(recursive=True)
            except psutil.NoSuchProcess:
                children = []
            for child in children:
                with contextlib.suppress(psutil.NoSuchProcess):
                    child.terminate()
            p.terminate()
        for p in reversed(started):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def _campaign_through_scheduler(address, mc_file, mc_reference, fmu_dir, tmp_path):
    done = subprocess.run(_campaign_cli(mc_file, "--scheduler", address, "--output",
                                        tmp_path / "out", "--fmu-dir", fmu_dir),
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    assert _what(table) == _what(mc_reference)
    assert (tmp_path / "out" / "summary.md").exists()
    assert (tmp_path / "out" / "distributions.png").exists()


def _compare_through_scheduler(address, fmu_dir, tmp_path):
    """compare --scheduler writes the table compare --workers 1 writes."""
    tables = []
    for where in (["--workers", "1"], ["--scheduler", address]):
        out = tmp_path / where[0].strip("-")
        done = orchestrator_cli("compare", SCENARIO, "--controllers", "ASTFTSMC,ASTSMC",
                                "--stop-time", "0.2", "--output-dir", out, "--fmu-dir",
                                fmu_dir, *where, cwd=ROOT, timeout=300)
        assert done.returncode == 0, done.stderr
        tables.append((out / "metrics.md").read_text())
    assert tables[0] == tables[1] and "| ASTSMC |" in tables[0]


def _worker_process(nanny):
    """The worker process a `dask worker` (a nanny) started."""
    import psutil
    children = [c for c in psutil.Process(nanny.pid).children(recursive=True)
                if "resource_tracker" not in " ".join(c.cmdline())]
    assert children, "the nanny has no worker process"
    return children[0]


def _wait_for_progress(process, runs):
    """Read the campaign's progress lines until ``runs`` runs are done."""
    lines = []
    for line in process.stderr:
        lines.append(line)
        head = line.split(" runs (")[0]
        if "/" in head and head.split("/")[0].isdigit() and \
                int(head.split("/")[0]) >= runs:
            return lines
    raise AssertionError("the campaign ended first: " + "".join(lines))


def _a_worker_killed_mid_campaign(address, workers, fmu_dir, tmp_path):
    path = _file(tmp_path, f"""
scenario = "{SCENARIO}"
metrics = ["MSE", "peak"]
samples = 20
seed = 3
[experiment]
stop_time = 0.2
[random]
plant.phi0 = {{ uniform = [-0.5, 0.5] }}
""")
    process = subprocess.Popen(_campaign_cli(path, "--scheduler", address, "--output",
                                             tmp_path / "out", "--fmu-dir", fmu_dir),
                               cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_progress(process, 6)
        _worker_process(workers[0]).kill()       # SIGKILL, mid-run: the nanny restarts it
        rest = process.stderr.read()
        assert process.wait(timeout=300) == 0, rest
    finally:
        process.kill()
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    assert table["index"].to_pylist() == list(range(20))
    assert set(table["status"].to_pylist()) == {"ok"}


def _interrupted_then_resumed(address, mc_file, mc_reference, fmu_dir, tmp_path):
    """Ctrl-C on a campaign in this process, --resume on the cluster: the table of
    the uninterrupted campaign."""
    out = tmp_path / "out"
    process = subprocess.Popen(_campaign_cli(mc_file, "--workers", 1, "--output", out,
                                             "--fmu-dir", fmu_dir),
                               cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_progress(process, 5)
        process.send_signal(signal.SIGINT)
        rest = process.stderr.read()
        assert process.wait(timeout=60) == 130, rest
    finally:
        process.kill()
    assert "--resume" in rest.strip().splitlines()[-1]
    kept = {i for p in (out / "parts").glob("*.parquet")
            for i in pq.read_table(p)["index"].to_pylist()}
    assert 5 <= len(kept) < 24
    # the rest on the real cluster
    done = subprocess.run(_campaign_cli(mc_file, "--scheduler", address, "--output", out,
                                        "--resume", "--fmu-dir", fmu_dir),
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"resuming: {len(kept)} of 24 runs" in done.stderr
    table = pq.read_table(out / "results.parquet")
    assert _what(table) == _what(mc_reference)


def test_on_a_real_cluster(mc_file, mc_reference, fmu_dir, tmp_path):
    """One cluster for every check that needs one (started once, whichever
    pytest-xdist worker runs this): the Monte Carlo through --scheduler equals the
    in-process table; so does compare's; a worker killed mid-campaign costs no row;
    an interrupted campaign resumed on the cluster gives the uninterrupted table."""
    for part in ("campaign", "compare", "killed", "resumed"):
        (tmp_path / part).mkdir()
    with real_cluster() as (address, workers):
        _campaign_through_scheduler(address, mc_file, mc_reference, fmu_dir,
                                    tmp_path / "campaign")
        _compare_through_scheduler(address, fmu_dir, tmp_path / "compare")
        _a_worker_killed_mid_campaign(address, workers, fmu_dir, tmp_path / "killed")
        _interrupted_then_resumed(address, mc_file, mc_reference, fmu_dir,
                                  tmp_path / "resumed")


def test_a_run_that_kills_its_worker_is_lost_and_costs_no_other_row(probe_fmu, fmu_dir,
                                                                    tmp_path,
                                                                    monkeypatch):
    """Run 0 ends its worker process in its 5th step, every time. Its batch (runs
    0-2) dies twice (allowed-failures = 1); then each of its runs runs alone: run 0
    dies twice more and is recorded as lost; its batch mates, and the runs of any
    batch queued on the dying worker (blamed by Dask too), are rows of their own."""
    scenario = _file(tmp_path, SCENARIO.read_text()
                     + f'\n[components.probe]\nfmu = "{probe_fmu}"\n', "with_probe.toml")
    runs = 6
    monkeypatch.setattr(campaign_module, "BATCHES_PER_WORKER", 1)
    assert campaign_module.batch_size(runs, 2) == 3
    path = _file(tmp_path, f"""
scenario = "{scenario}"
metrics = ["peak"]
[experiment]
stop_time = 0.02
[grid]
probe.exit_at_step = {[5] + [0] * (runs - 1)}
""")
    table, ran = run_campaign(load_campaign(path, fmu_dir), tmp_path / "out", workers=2,
                              announce=lambda text: None)
    assert ran == runs and table["index"].to_pylist() == list(range(runs))
    status = table["status"].to_pylist()
    assert status == ["lost"] + ["ok"] * (runs - 1), table.to_pylist()[:3]
    assert "its worker died" in table["error"].to_pylist()[0]


# -- bad campaign files -----------------------------------------------------------------

BAD = {
    "unknown parameter": ('[random]\nplant.Jxq = { uniform = [0.0, 1.0] }\n',
                          "[random] plant.Jxq: unknown parameter"),
    "negative sigma": ('[random]\nplant.phi0 = { normal = [0.0, -0.1] }\n',
                       "sigma must be positive"),
    "empty grid": ('[grid]\n"controller.lam" = []\n', "[grid] controller.lam: an empty grid"),
    "relative on zero": ('[grid]\nplant.dphi0 = { values = [-0.1, 0.1], relative = true }\n',
                         "a relative range on plant.dphi0 = 0.0"),
    "ten million runs": ('samples = 10_000_000\n[random]\nplant.phi0 = { uniform = [0.0, 1.0] }\n',
                         "10000000 runs; more than 10000 need --yes"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_campaign_files_are_refused_in_one_line_before_any_worker(
        case, tmp_path, fmu_dir, capsys, monkeypatch):
    from orchestrator.cli import main

    def no_worker(*a, **k):
        raise AssertionError("a worker was started")
    monkeypatch.setattr(campaign_module, "connect", no_worker)
    monkeypatch.setattr(campaign_module, "execute", no_worker)
    body, expected = BAD[case]
    top, _, tables = body.partition("[")
    path = _file(tmp_path, f'scenario = "{SCENARIO}"\n{top}'
                 + (f"[{tables}" if tables else ""))
    code = main(["campaign", str(path), "--output", str(tmp_path / "out"),
                 "--fmu-dir", str(fmu_dir)])
    err = capsys.readouterr().err
    assert code == 1
    assert err.count("\n") == 1 and err.startswith(f"error: {path}: "), err
    assert expected in err
    assert not (tmp_path / "out").exists()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_campaign_start_removes_what_killed_runs_left(tmp_path, fmu_dir):
    """Issue 23: the folder a killed worker unpacked its FMUs into (named with its
    pid and start time, the process gone) goes at the next campaign's start."""
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    tmpdir = tmp_path / "TMPDIR"
    tmpdir.mkdir()
    leftover = tmpdir / f"astftsmc-fmus-{int(gone.stdout)}-4242-abcdefgh"
    (leftover / "QuadrotorAttitude-x").mkdir(parents=True)
    os.utime(leftover, (1e9, 1e9))
    path = _file(tmp_path, f'scenario = "{SCENARIO}"\nmetrics = {list(METRICS)!r}\n'
                 '[experiment]\nstop_time = 0.01\n[grid]\n"controller.lam" = [8.0]\n')
    p = subprocess.run(_campaign_cli(path, "--workers", 1, "--output", tmp_path / "out",
                                     "--fmu-dir", fmu_dir), capture_output=True,
                       text=True, env=dict(os.environ, TMPDIR=str(tmpdir)), timeout=240)
    assert p.returncode == 0, p.stderr
    assert f"removed 1 leftover of dead runs: {leftover}\n" in p.stderr
    assert p.stderr.count("leftover") == 1 and not leftover.exists()
