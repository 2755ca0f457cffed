"""Streaming recording: rows go to the result file a chunk at a time as the run goes
(orchestrator/recording.py, Recorder and ResultFile), so memory does not grow with
the run's length; the file is the same, byte for byte, as the whole table written at
once; a run stopped mid-way keeps every row so far; Parquet holds what the CSV holds;
``[recording] interval`` and ``variables`` (globs) pick rows and columns. Peak memory
against run length is measured by bench/ (figure R), not here."""

import re
from pathlib import Path

import numpy as np
import pytest

from orchestrator import recording
from orchestrator.api import apply_overrides, load_system
from orchestrator.master import Master
from orchestrator.recording import ResultFile, read_csv, read_parquet
from orchestrator.scenario import ScenarioError, load
from orchestrator.system import Component, Connection, Experiment, System

from independent import orchestrator_cli

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
AXES = ("phi", "theta", "psi")


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of 16 rows (the least): a short run flushes many, and one chunk's text
    takes the small path of the CSV writer while the whole table takes Arrow's."""
    monkeypatch.setattr(recording, "CHUNK_BYTES", 0)
    assert recording.chunk_rows(46) == 16


def _case2(fmu_dir, stop_time, **changes):
    return apply_overrides(load_system(SCENARIOS / "case2.toml", fmu_dir),
                           stop_time=stop_time, **changes)


def _streamed(system, path, compiled_loop=True, keep_bytes=0):
    """(RunResult, the Master) of a run streamed into ``path``, committed."""
    with ResultFile(path) as sink:
        master = Master(system, compiled_loop=compiled_loop, sinks=[sink],
                        keep_bytes=keep_bytes)
        result = master.run()
        sink.commit({"scenario": "test"})
    return result, master


@pytest.mark.parametrize("compiled_loop", [True, False])
def test_streamed_rows_are_the_bytes_of_the_whole_table(fmu_dir, tmp_path, small_chunks,
                                                        compiled_loop):
    """Case 2 over 1.5 s in 94 chunks: the streamed CSV is byte for byte the CSV of
    the in-memory rows written at once (> 50 000 values: Arrow's formatter; each
    chunk: repr), and the rows it keeps (keep_bytes) are the first of the same."""
    system = _case2(fmu_dir, 1.5)
    whole = Master(system, compiled_loop=compiled_loop).run()
    assert whole.error is None and len(whole.rows) == whole.n_rows == 1501
    assert len(whole.rows) * len(whole.rows.dtype.names) > recording._ARROW_FROM
    recording.write(tmp_path / "whole.csv", whole.rows, {"scenario": "test"})
    kept = 100 * 8 * len(whole.rows.dtype.names)          # the first 100 rows
    streamed, master = _streamed(system, tmp_path / "streamed.csv", compiled_loop, kept)
    assert streamed.error is None and streamed.n_rows == 1501
    assert (tmp_path / "streamed.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    assert streamed.rows.tobytes() == whole.rows[:100].tobytes()
    assert len(master.recorder.buffer) == 16


def test_the_chunk_buffer_is_bounded_whatever_the_run_length(fmu_dir, tmp_path):
    """The buffer the compiled loop fills is at most CHUNK_BYTES (and CHUNK_ROWS
    rows), allocated once: its size does not depend on the run's length."""
    for columns in (2, 46, 10_000):
        rows = recording.chunk_rows(columns)
        assert recording.CHUNK_ROWS[0] <= rows <= recording.CHUNK_ROWS[1]
        assert rows * columns * 8 <= max(recording.CHUNK_BYTES,
                                         recording.CHUNK_ROWS[0] * columns * 8)
    sizes = []
    for stop_time in (0.1, 2.0):
        _, master = _streamed(_case2(fmu_dir, stop_time), tmp_path / f"{stop_time}.csv")
        sizes.append(master.recorder.buffer.nbytes)
        assert master.recorder.count == round(stop_time * 1000) + 1
    assert sizes[0] == sizes[1] <= recording.CHUNK_BYTES


def test_a_run_stopped_mid_way_keeps_every_row_so_far(probe_fmu, fmu_paths, tmp_path,
                                                      small_chunks):
    """The probe refuses its 500th doStep (t = 0.499 s to 0.5 s): the file has the
    rows of 0 .. 0.499 s, the 31 flushed chunks and the last, partial one."""
    system = System("fail", {"ref": Component("ref", fmu_paths["AttitudeReference"]),
                             "p": Component("p", probe_fmu, {"fail_at_step": 500})},
                    [Connection("ref", "phi_ref", "p", "x")],
                    Experiment(stop_time=2.0, step=1e-3))
    result, _ = _streamed(system, tmp_path / "stopped.csv")
    assert "refusing doStep 500 at t=0.499 s" in str(result.error)
    rows = read_csv(tmp_path / "stopped.csv")
    assert result.n_rows == len(rows) == 500
    assert np.array_equal(rows["time"], np.arange(500) / 1000)
    assert np.array_equal(rows["p.steps"], np.arange(500))    # p's doSteps so far


@pytest.mark.parametrize("compiled_loop", [True, False])
def test_a_stop_request_keeps_the_rows_of_the_last_partial_chunk(fmu_dir, tmp_path,
                                                                 small_chunks,
                                                                 compiled_loop):
    """What a signal does (Master.stop_requested) at 1 s: 1001 rows, 62 chunks of 16
    and 9 rows in the buffer, all in the file up to the time the error names."""
    with ResultFile(tmp_path / "stopped.csv") as sink:
        master = Master(_case2(fmu_dir, 5.0), compiled_loop=compiled_loop,
                        sinks=[sink], keep_bytes=0)

        def progress(k, n):
            if k >= 1000:
                master.stop_requested = "stopped by the test"
        master.progress = progress
        result = master.run()
        sink.commit({"scenario": "test"})
    assert str(result.error) == "stopped by the test at t=1 s"
    rows = read_csv(tmp_path / "stopped.csv")
    assert len(rows) == result.n_rows == 1001 and len(result.rows) == 0
    assert np.array_equal(rows["time"], np.arange(1001) / 1000)


def test_a_signal_keeps_every_row_to_the_time_it_names(fmu_dir, tmp_path):
    """SIGTERM through the command line (chunks flushed by then): exit status 143,
    the last row at the time the message names, every row before it, no temporary
    file left. (It often arrives while a chunk is written, with no row in the
    buffer: the test above stops with some.)"""
    import signal
    import subprocess
    import sys
    out = tmp_path / "case2.csv"
    p = subprocess.Popen([sys.executable, "-m", "orchestrator", "run",
                          str(SCENARIOS / "case2.toml"), "--fmu-dir", str(fmu_dir),
                          "--stop-time", "3600", "--output-file", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=tmp_path)
    try:
        chunk = _wait_for_chunks(tmp_path, 2, p)
        p.send_signal(signal.SIGTERM)
        _, stderr = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 143, stderr
    t = float(re.search(r"interrupted by SIGTERM at t=([0-9.e+-]+) s", stderr).group(1))
    rows = read_csv(out)
    assert len(rows) > 2 * chunk
    assert rows["time"][-1] == t and np.all(rows["time"] == np.arange(len(rows)) / 1000)
    assert [f.name for f in tmp_path.iterdir() if f.name.startswith(".")] == []


def _wait_for_chunks(folder, chunks, process, timeout=120.0):
    """Until the run's temporary result file holds more than ``chunks`` chunks of
    rows (counted as its lines), bounded by ``timeout``; the rows of one chunk."""
    import time
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        for f in folder.glob(".case2.csv.*.tmp"):
            text = f.read_bytes()
            if b"\n" in text:
                rows = recording.chunk_rows(text[:text.index(b"\n")].count(b",") + 1)
                if text.count(b"\n") - 1 > chunks * rows:
                    return rows
        time.sleep(0.2)             # polling the file, not standing in for it
    raise AssertionError(f"not {chunks} chunks of rows in {timeout:g} s")


def test_parquet_output_reads_back_equal_to_the_csv(fmu_dir, tmp_path):
    p = orchestrator_cli("run", SCENARIOS / "case2.toml", "--fmu-dir", fmu_dir,
                         "--stop-time", "0.5", "--output-file", tmp_path / "r.parquet",
                         cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "wrote " + str(tmp_path / "r.parquet") + " (501 rows" in p.stdout
    q = orchestrator_cli("run", SCENARIOS / "case2.toml", "--fmu-dir", fmu_dir,
                         "--stop-time", "0.5", "--output-file", tmp_path / "r.csv",
                         cwd=tmp_path)
    assert q.returncode == 0, q.stderr
    parquet, csv = read_parquet(tmp_path / "r.parquet"), read_csv(tmp_path / "r.csv")
    assert parquet.dtype == csv.dtype and parquet.tobytes() == csv.tobytes()
    assert sorted(f.name for f in tmp_path.iterdir()) == ["r.csv", "r.json",
                                                          "r.parquet"]


def test_parquet_keeps_every_type(tmp_path):
    """Real, Integer, Boolean and String columns, over several row groups, read
    back with their types and values (and as the CSV of the same rows reads)."""
    rows = np.empty(40, [("time", float), ("n", np.int32), ("on", bool), ("s", object)])
    rows["time"] = np.arange(40) / 7
    rows["n"] = np.arange(40) - 20
    rows["on"] = np.arange(40) % 3 == 0
    rows["s"] = [f'say "{k}", then' for k in range(40)]
    with ResultFile(tmp_path / "t.parquet") as sink:
        sink.begin(rows.dtype)
        for start in range(0, 40, 16):
            sink.write(rows[start:start + 16])
        sink.commit({"scenario": "test"})
    recording.write(tmp_path / "t.csv", rows, {"scenario": "test"})
    back = read_parquet(tmp_path / "t.parquet")
    assert back.dtype == rows.dtype
    for name in rows.dtype.names:
        assert list(back[name]) == list(rows[name]) == list(read_csv(tmp_path / "t.csv")[name])
    import pyarrow.parquet as pq
    assert pq.ParquetFile(tmp_path / "t.parquet").num_row_groups == 3


def _scenario_with(tmp_path, recording_table):
    text = (SCENARIOS / "case2.toml").read_text() + f"\n[recording]\n{recording_table}\n"
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("compiled_loop", [True, False])
def test_interval_keeps_every_nth_point_and_the_last(fmu_dir, tmp_path, small_chunks,
                                                     compiled_loop):
    """interval = 7 over 100 base steps: the points 0, 7, ..., 98 and the last, 100,
    each the row of the run recording every point, in both loops."""
    full = Master(_case2(fmu_dir, 0.1), compiled_loop=compiled_loop).run()
    system = load(_scenario_with(tmp_path, "interval = 7"), fmu_dir).with_experiment(
        stop_time=0.1)
    result, _ = _streamed(system, tmp_path / "every7.csv", compiled_loop, None)
    expected = np.r_[np.arange(0, 101, 7), 100]
    assert result.error is None and result.n_rows == len(expected) == 16
    assert result.rows.tobytes() == full.rows[expected].tobytes()
    assert read_csv(tmp_path / "every7.csv").tobytes() == full.rows[expected].tobytes()


def test_variables_globs_pick_the_outputs_they_match(fmu_dir, tmp_path):
    full = Master(_case2(fmu_dir, 0.05)).run()
    system = load(_scenario_with(
        tmp_path, 'variables = ["plant.*", "controller.u_*", "plant.phi", '
                  '"reference.phi_ref"]'), fmu_dir).with_experiment(stop_time=0.05)
    rows = Master(system).run().rows
    plant = [n for n in full.rows.dtype.names if n.startswith("plant.")]
    assert rows.dtype.names == ("time", *plant, "controller.u_phi", "controller.u_theta",
                                "controller.u_psi", "reference.phi_ref")
    for name in rows.dtype.names:
        assert np.array_equal(rows[name], full.rows[name]), name


@pytest.mark.parametrize("table, message", [
    ('variables = ["plant.*", "plantt.ph?"]',
     "{path}: [recording] variables: 'plantt.ph?' matches no output of any component"),
    ('variables = ["controller.[xy]*"]',
     "{path}: [recording] variables: 'controller.[xy]*' matches no output of any "
     "component"),
    ("interval = 0", "{path}: [recording] interval must be a whole number of base "
                     "points from 1 to 1e+09, not a number (0)"),
    ("interval = 2.5", "{path}: [recording] interval must be a whole number of base "
                       "points from 1 to 1e+09, not a number (2.5)"),
    ("interval = true", "{path}: [recording] interval must be a whole number of base "
                        "points from 1 to 1e+09, not a boolean (true)"),
])
def test_bad_recording_tables_are_refused_naming_the_file(fmu_dir, tmp_path, table,
                                                          message):
    path = _scenario_with(tmp_path, table)
    with pytest.raises(ScenarioError) as info:
        load(path, fmu_dir)
    assert str(info.value) == message.format(path=path)
    p = orchestrator_cli("run", path, "--fmu-dir", fmu_dir, "--stop-time", "0.01",
                         cwd=tmp_path)
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert p.stderr.strip().splitlines() == [f"error: {message.format(path=path)}"]
    assert not (tmp_path / "results").exists()


def test_a_glob_matches_the_variant_s_own_outputs(fmu_dir, tmp_path):
    """A glob is expanded over the FMUs that run: with Case 2's CascadedPID variant
    "controller.*" is the PID's outputs (u_* and rate_error_integral_*)."""
    system = load(_scenario_with(tmp_path, 'variables = ["controller.*"]'), fmu_dir)
    rows = Master(system.with_variant("CascadedPID").with_experiment(
        stop_time=0.01)).run().rows
    assert rows.dtype.names == ("time", *(f"controller.u_{a}" for a in AXES),
                                *(f"controller.rate_error_integral_{a}" for a in AXES))


def test_streamed_control_metrics_are_those_of_the_rows(fmu_dir, small_chunks):
    """studies.metrics.StreamedControlMetrics as a sink of a run that keeps no row
    (chunks of 16), against control_metrics over the rows of the same run kept in
    memory, over the whole run and over a window starting and ending mid-chunk."""
    from orchestrator.api import run
    from orchestrator.recording import unqualified
    from studies.metrics import StreamedControlMetrics, control_metrics
    rows = unqualified(run(SCENARIOS / "case2.toml", fmu_dir=fmu_dir, stop_time=1.5).rows)
    for window in (dict(), dict(start=0.3005, stop=1.2)):
        streamed = StreamedControlMetrics(**window, band=0.05)
        result = run(SCENARIOS / "case2.toml", fmu_dir=fmu_dir, stop_time=1.5,
                     sinks=[streamed], keep_bytes=0)
        assert len(result.rows) == 0 and result.n_rows == 1501
        expected, got = control_metrics(rows, **window, band=0.05), streamed.result()
        assert list(got) == list(expected)
        for name, (per_axis, mean) in expected.items():
            np.testing.assert_allclose(got[name][0], per_axis, rtol=1e-13, err_msg=name)
            np.testing.assert_allclose(got[name][1], mean, rtol=1e-13, err_msg=name)


def test_an_ssp_export_carries_the_interval_and_the_globs(fmu_dir, tmp_path):
    from orchestrator import ssp
    system = load(_scenario_with(tmp_path, 'interval = 7\nvariables = ["plant.*"]'),
                  fmu_dir)
    with ssp.load(ssp.export(system, tmp_path / "s.ssp")) as back:
        assert back.record_interval == 7 and back.record == ("plant.*",)
