"""Campaigns (studies.campaign, `python -m orchestrator campaign`): a grid gives the
rows of the single runs, a seeded Monte Carlo does not depend on who runs it (this
process, local workers, a real `dask scheduler` with two `dask worker`s on loopback),
a worker killed mid-campaign costs no row, SIGINT and --resume give the table of an
uninterrupted campaign, and bad campaign files are refused in one line before any
worker starts. Short runs (0.1-0.3 s simulated) keep it cheap."""

import contextlib
import itertools
import math
import os
import re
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
from studies.metrics import control_metrics, named_metrics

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
        m = {k: v[1] for k, v in control_metrics(unqualified(single.rows)).items()}
        # the named-column metrics of a run without their columns are nan
        m |= {k: math.nan if v is None else v
              for k, v in named_metrics(unqualified(single.rows)).items()}
        assert r["status"] == "ok"
        bits = lambda x: np.float64(x).tobytes()  # noqa: E731 - bit for bit, nan too
        assert {k: bits(r[k]) for k in METRICS} == {k: bits(m[k]) for k in METRICS}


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
def real_cluster(workers=2, nanny=True):
    """`dask scheduler` and ``workers`` `dask worker`s (each a nanny and its worker
    process, or a worker process alone) on 127.0.0.1: (address, the `dask worker`
    processes)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    started = [subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port",
                                        str(port), "--no-dashboard"], cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(workers):
            started.append(subprocess.Popen(
                dask + ["worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                        "--nworkers", "1", "--no-dashboard"]
                + ([] if nanny else ["--no-nanny"]), cwd=ROOT,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from dask.distributed import Client
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(workers, timeout=60)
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


def _campaign_through_scheduler(address, mc_file, fmu_dir, tmp_path):
    """The Monte Carlo campaign run by the command line on the cluster at
    ``address``: (the finished process, its output folder)."""
    done = orchestrator_cli("campaign", mc_file, "--scheduler", address, "--output",
                            tmp_path / "out", "--fmu-dir", fmu_dir, cwd=ROOT)
    return done, tmp_path / "out"


def _compare_through_scheduler(address, fmu_dir, tmp_path):
    """compare in this process (--workers 1) and on the cluster: {where: (the
    finished process, its metrics.md or None)}."""
    made = {}
    for where in (["--workers", "1"], ["--scheduler", address]):
        out = tmp_path / where[0].strip("-")
        done = orchestrator_cli("compare", SCENARIO, "--controllers", "ASTFTSMC,ASTSMC",
                                "--stop-time", "0.2", "--output-dir", out, "--fmu-dir",
                                fmu_dir, *where, cwd=ROOT, timeout=300)
        table = out / "metrics.md"
        made[where[0]] = (done, table.read_text() if table.exists() else None)
    return made


def _worker_process(nanny):
    """The worker process a `dask worker` (a nanny) started."""
    import psutil
    children = [c for c in psutil.Process(nanny.pid).children(recursive=True)
                if "resource_tracker" not in " ".join(c.cmdline())]
    assert children, "the nanny has no worker process"
    return children[0]


def _runs_done(line):
    """The count of a campaign's progress line ("6/20 runs (...)"), else None."""
    head = line.split(" runs (")[0]
    if "/" in head and head.split("/")[0].isdigit():
        return int(head.split("/")[0])
    return None


def _wait_for_progress(process, runs):
    """Read the campaign's progress lines until ``runs`` runs are done; returns how
    many its last line says."""
    lines = []
    for line in process.stderr:
        lines.append(line)
        done = _runs_done(line)
        if done is not None and done >= runs:
            return done
    raise AssertionError("the campaign ended first: " + "".join(lines))


KILLED_RUNS = 20


def _a_worker_killed_mid_campaign(address, workers, fmu_dir, tmp_path):
    """A campaign of KILLED_RUNS runs whose first worker process is SIGKILLed once
    six are done: (runs done when it was killed, whether that process is gone, the
    campaign's exit status, its stderr after the kill, its output folder)."""
    path = _file(tmp_path, f"""
scenario = "{SCENARIO}"
metrics = ["MSE", "peak"]
samples = {KILLED_RUNS}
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
        at_kill = _wait_for_progress(process, 6)
        worker = _worker_process(workers[0])
        worker.kill()                # SIGKILL, mid-run: the nanny restarts it
        gone = worker.wait(timeout=30) is not None or not worker.is_running()
        rest = process.stderr.read()
        status = process.wait(timeout=300)
    finally:
        process.kill()
    return at_kill, gone, status, rest, tmp_path / "out"


def _interrupted_then_resumed(address, mc_file, fmu_dir, tmp_path):
    """Ctrl-C on the Monte Carlo campaign in this process once five runs are done,
    then --resume on the cluster: (the interrupted campaign's exit status and
    stderr, the indices its parts kept, the resumed campaign's finished process,
    the output folder)."""
    out = tmp_path / "out"
    process = subprocess.Popen(_campaign_cli(mc_file, "--workers", 1, "--output", out,
                                             "--fmu-dir", fmu_dir),
                               cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_progress(process, 5)
        process.send_signal(signal.SIGINT)
        rest = process.stderr.read()
        status = process.wait(timeout=60)
    finally:
        process.kill()
    kept = {i for p in (out / "parts").glob("*.parquet")
            for i in pq.read_table(p)["index"].to_pylist()}
    resumed = orchestrator_cli("campaign", mc_file, "--scheduler", address, "--output",
                               out, "--resume", "--fmu-dir", fmu_dir, cwd=ROOT)
    return (status, rest), kept, resumed, out


def test_on_a_real_cluster(mc_file, mc_reference, fmu_dir, tmp_path):
    """One cluster for every check that needs one (started once, whichever
    pytest-xdist worker runs this): the Monte Carlo through --scheduler equals the
    in-process table; so does compare's; a worker killed mid-campaign costs no row;
    an interrupted campaign resumed on the cluster gives the uninterrupted table."""
    for part in ("campaign", "compare", "killed", "resumed"):
        (tmp_path / part).mkdir()
    with real_cluster() as (address, workers):
        campaign = _campaign_through_scheduler(address, mc_file, fmu_dir,
                                               tmp_path / "campaign")
        compared = _compare_through_scheduler(address, fmu_dir, tmp_path / "compare")
        killed = _a_worker_killed_mid_campaign(address, workers, fmu_dir,
                                               tmp_path / "killed")
        resumed = _interrupted_then_resumed(address, mc_file, fmu_dir,
                                            tmp_path / "resumed")
    # the Monte Carlo through --scheduler: the in-process table, bit for bit
    done, out = campaign
    assert done.returncode == 0, done.stderr
    assert _what(pq.read_table(out / "results.parquet")) == _what(mc_reference)
    assert (out / "summary.md").exists() and (out / "distributions.png").exists()
    # compare --scheduler writes the table compare --workers 1 writes
    for where, (done, _) in compared.items():
        assert done.returncode == 0, (where, done.stderr)
    here, there = compared["--workers"][1], compared["--scheduler"][1]
    assert here == there and "| ASTFTSMC |" in here and "| ASTSMC |" in here
    assert "failed" not in here
    # a worker process killed mid-campaign: every run a row, every one ok
    at_kill, gone, status, rest, out = killed
    assert 6 <= at_kill < KILLED_RUNS and gone
    assert status == 0, rest
    table = pq.read_table(out / "results.parquet")
    assert table["index"].to_pylist() == list(range(KILLED_RUNS))
    assert set(table["status"].to_pylist()) == {"ok"}
    # Ctrl-C keeps the finished runs and says --resume; --resume on the cluster runs
    # the rest: the uninterrupted table
    (status, rest), kept, done, out = resumed
    assert status == 130, rest
    assert "--resume" in rest.strip().splitlines()[-1]
    assert 5 <= len(kept) < 24
    assert done.returncode == 0, done.stderr
    assert f"resuming: {len(kept)} of 24 runs" in done.stderr
    assert _what(pq.read_table(out / "results.parquet")) == _what(mc_reference)


def _probe_campaign(tmp_path, probe_fmu, exits):
    """A campaign of len(exits) runs of 20 ms with the probe FMU, run k ending its
    worker process in its exits[k]-th step (0: never)."""
    scenario = _file(tmp_path, SCENARIO.read_text()
                     + f'\n[components.probe]\nfmu = "{probe_fmu}"\n', "with_probe.toml")
    return _file(tmp_path, f"""
scenario = "{scenario}"
metrics = ["peak"]
[experiment]
stop_time = 0.02
[grid]
probe.exit_at_step = {list(exits)}
""")


def test_a_run_that_kills_its_worker_is_lost_and_costs_no_other_row(probe_fmu, fmu_dir,
                                                                    tmp_path,
                                                                    monkeypatch):
    """Run 0 ends its worker process in its 5th step, every time. Its batch (runs
    0-2) is not retried; each of its runs, and those of any batch queued on the
    dying worker (blamed by Dask too), runs again in a process of its own: run 0
    ends that one too and is recorded lost, with its exit status; the others are
    rows of their own."""
    runs = 6
    monkeypatch.setattr(campaign_module, "BATCHES_PER_WORKER", 1)
    assert campaign_module.batch_size(runs, 2) == 3
    path = _probe_campaign(tmp_path, probe_fmu, [5] + [0] * (runs - 1))
    table, ran = run_campaign(load_campaign(path, fmu_dir), tmp_path / "out", workers=2,
                              announce=lambda text: None)
    assert ran == runs and table["index"].to_pylist() == list(range(runs))
    status = table["status"].to_pylist()
    assert status == ["lost"] + ["ok"] * (runs - 1), table.to_pylist()[:3]
    assert table["error"].to_pylist()[0] == \
        "it ended its own process (exit status 70) when run alone"


def test_a_campaign_whose_workers_are_all_gone_records_its_runs_lost_and_says_so(
        probe_fmu, fmu_dir, tmp_path, monkeypatch):
    """One `dask worker --no-nanny`: run 0 ends it and nothing starts another. The
    campaign does not wait for ever: after the grace without a worker, the runs it
    had submitted (a window made 2 x 1 thread + 2 here) are rows marked lost, the
    others were never started, and the error says both counts."""
    from studies import dask_runs
    monkeypatch.setattr(dask_runs, "NO_WORKER_GRACE", 2.0)
    monkeypatch.setattr(dask_runs, "IN_FLIGHT_PER_THREAD", 2)
    monkeypatch.setattr(campaign_module, "MAX_BATCH", 1)
    path = _probe_campaign(tmp_path, probe_fmu, [5] + [0] * 5)
    out = tmp_path / "out"
    with real_cluster(workers=1, nanny=False) as (address, _):
        with pytest.raises(campaign_module.CampaignError) as raised:
            run_campaign(load_campaign(path, fmu_dir), out, scheduler=address,
                         announce=lambda text: None)
    message = str(raised.value)
    assert re.fullmatch(rf"--scheduler {address} had no worker for \d+ s: 4 unfinished "
                        rf"runs recorded lost; 2 not started \(--resume runs them\)",
                        message), message
    rows = [r for p in sorted((out / "parts").glob("part-*.parquet"))
            for r in pq.read_table(p).to_pylist()]
    assert sorted(r["index"] for r in rows) == [0, 1, 2, 3]
    assert {r["status"] for r in rows} == {"lost"}
    assert all(re.fullmatch(rf"no worker was left on --scheduler {address} for \d+ s",
                            r["error"]) for r in rows), rows


def test_a_local_cluster_whose_workers_are_gone_is_started_again_and_loses_no_row(
        fmu_dir, tmp_path, monkeypatch):
    """Both nannies of the local cluster are closed after the first row, as when a
    nanny fails to restart its worker: no worker will come back, so the cluster is
    started anew and the unfinished runs are submitted there; every row is the one
    of the same run in this process."""
    from studies import dask_runs
    made = []
    monkeypatch.setattr(campaign_module, "MAX_BATCH", 1)
    monkeypatch.setattr(campaign_module, "connect", lambda *a, **k: made.append(
        dask_runs.Workers(*a, **k)) or made[-1])
    path = _file(tmp_path, f"""
scenario = "{SCENARIO}"
metrics = ["peak"]
[experiment]
stop_time = 0.02
[grid]
plant.phi0 = {np.linspace(0.1, 0.8, 8).tolist()}
""")

    def close_every_nanny(row):
        if len(made) == 1 and made[0].restarts == 0:
            cluster = made[0].cluster
            for nanny in list(cluster.workers.values()):
                cluster.sync(nanny.close)
    said = []
    campaign = load_campaign(path, fmu_dir)
    table, ran = run_campaign(campaign, tmp_path / "out", workers=2,
                              progress=close_every_nanny, announce=said.append)
    alone, _ = run_campaign(campaign, tmp_path / "here", workers=1,
                            announce=lambda text: None)
    assert made[0].restarts == 1
    assert any("lost every worker: started it again" in text for text in said), said
    assert _what(table) == _what(alone)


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
    # counted, not expanded: 1e9 points would be 8 GB before the question
    "a billion grid points": ('[grid]\n"controller.lam" = { linear = [1.0, 9.0, '
                              '1_000_000_000] }\n',
                              "1000000000 runs; more than 10000 need --yes"),
    "overflowing uniform": ('[random]\nplant.phi0 = { uniform = [-1e308, 1e308] }\n',
                            "[random] plant.phi0: uniform from -1e+308 to 1e+308: the "
                            "width is not a finite number"),
    "overflowing normal": ('[random]\nplant.phi0 = { normal = [0.0, 1e308] }\n',
                           "[random] plant.phi0: mean 0 +- 10 sigma (1e+308) is not a "
                           "finite number: draws would overflow"),
    "overflowing linear grid": ('[grid]\nplant.phi0 = { linear = [-1e308, 1e308, 3] }\n',
                                "[grid] plant.phi0: linear from -1e+308 to 1e+308: the "
                                "span is not a finite number"),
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


# -- --resume on a folder with gaps: exactly the missing runs, nothing twice -----------

def test_resume_runs_exactly_the_missing_indices(mc_file, mc_reference, fmu_dir,
                                                 tmp_path):
    """A folder holding the reference's rows but for three: a merged results.parquet
    without runs 4 and 9 (gaps below the highest index there) and a part without run
    20 (below the highest, 23). --resume runs those three and nothing else (a run
    already in results.parquet or a part is not run again), and the merged table is
    the uninterrupted campaign's; the rows kept are kept as they were."""
    import pyarrow as pa
    import pyarrow.compute as pc
    from studies.campaign_folder import CampaignFolder
    out = tmp_path / "out"
    campaign = load_campaign(mc_file, fmu_dir)
    folder = CampaignFolder(out, campaign.text, campaign_module.schema(campaign), True)
    folder.prepare()            # the folder as a campaign leaves it: marker, hash
    folder.close()
    index = mc_reference["index"]
    missing = [4, 9, 20]
    kept = pc.invert(pc.is_in(index, value_set=pa.array(missing, index.type)))
    merged = mc_reference.filter(pc.and_(kept, pc.less(index, 16)))
    part = mc_reference.filter(pc.and_(kept, pc.greater_equal(index, 16)))
    pq.write_table(merged.replace_schema_metadata(folder.schema.metadata),
                   out / "results.parquet")
    pq.write_table(part.replace_schema_metadata(folder.schema.metadata),
                   out / "parts" / "part-00000.parquet")
    ran, announced = [], []

    def progress(row):
        ran.append(row["index"])
    table, count = run_campaign(campaign, out, workers=1,
                                resume=True, progress=progress,
                                announce=announced.append)
    assert sorted(ran) == missing and count == 3
    assert f"resuming: 21 of 24 runs already in {out}" in announced
    assert table["index"].to_pylist() == list(range(24))
    assert _what(table) == _what(mc_reference)

    def bits(row):      # wall_time and worker too: a kept row was not run again
        return {k: np.float64(v).tobytes() if isinstance(v, float) else v
                for k, v in row.items()}
    stored = {r["index"]: bits(r) for r in pq.read_table(out / "results.parquet")
              .to_pylist()}
    assert all(stored[r["index"]] == bits(r)
               for r in merged.to_pylist() + part.to_pylist())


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
    p = orchestrator_cli("campaign", path, "--workers", 1, "--output", tmp_path / "out",
                         "--fmu-dir", fmu_dir, env=dict(os.environ, TMPDIR=str(tmpdir)))
    assert p.returncode == 0, p.stderr
    assert f"removed 1 leftover of dead runs: {leftover}\n" in p.stderr
    assert p.stderr.count("leftover") == 1 and not leftover.exists()
