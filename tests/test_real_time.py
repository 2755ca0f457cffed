"""Real-time pacing (``run --real-time [FACTOR]``, orchestrator/algorithm/real_time.py):
the wall time of a paced run, and the overruns of one that cannot keep up."""

import json
import re
import time

import pytest
from orchestrator.algorithm.real_time import LISTED, RealTime
from orchestrator.master import Master
from orchestrator.system import Component, Experiment, System

from independent import orchestrator_cli
from test_algebraic_loops import loop_fmus  # noqa: F401  (the module's C FMUs)


def one_component(fmu, stop_time, step):
    return System(name="paced", source="<test>",
                  components={"a": Component("a", fmu, {"s": 1.0})}, connections=[],
                  experiment=Experiment(stop_time=stop_time, step=step))


def test_a_2_s_run_at_factor_1_takes_2_s(loop_fmus):  # noqa: F811
    """A 2 s run at FACTOR 1 takes 2.0 s +- 2 % of wall time (measured: 2.001 s, the
    load and initialization of an FMU taken from the pool included, on a machine
    with a load average of 17 on 2 cores); never less, as no point is early. The
    compiled loop still runs it, and its own clock (y = t) reaches the stop time.
    (Other factors: the fake clock's test below.)"""
    stop_time, factor = 2.0, 1.0
    system = one_component(loop_fmus["fd"], stop_time, 0.01)
    Master(system).run()       # a warm-up: the FMU unpacked, the C loop compiled
    master = Master(system, real_time=factor)
    started = time.monotonic()
    r = master.run()
    wall = time.monotonic() - started
    expected = stop_time / factor
    assert r.error is None, r.error
    assert expected <= wall <= expected * 1.02, wall
    assert master.loop_used == "compiled"
    assert r.real_time["factor"] == factor and r.real_time["points"] == len(r.rows) - 1
    assert r.rows["a.y"][-1] == stop_time


def test_a_run_too_fast_for_its_factor_reports_its_overruns(loop_fmus,  # noqa: F811
                                                            tmp_path):
    """At FACTOR 1e5 a 2 s run at 1 ms has 20 us of wall time per point, less than
    a step costs with the pacer between steps: most points are late. stderr says
    how many, the worst and when, in one line; the metadata JSON has the same, with
    the first overruns listed, and the run's rows are all there."""
    scenario = tmp_path / "fast.toml"
    scenario.write_text(f'[experiment]\nstop_time = 2.0\nstep = 0.001\n'
                        f'[components.a]\nfmu = "{loop_fmus["fd"]}"\n')
    out = tmp_path / "fast.csv"
    started = time.monotonic()
    p = orchestrator_cli("run", scenario, "--output-file", out, "--real-time", "1e5")
    wall = time.monotonic() - started
    assert p.returncode == 0, p.stderr
    line = next(x for x in p.stderr.splitlines() if x.startswith("real time"))
    found = re.fullmatch(r"real time x100000: (\d+) of 2000 points late, the worst by "
                         r"([0-9.]+) ms at t=([0-9.]+) s", line)
    assert found, line
    meta = json.loads(out.with_suffix(".json").read_text())["real_time"]
    assert meta["overruns"] == int(found[1]) and meta["points"] == 2000
    assert meta["overruns"] > 1000                  # measured: 1999 of 2000
    assert 0 < meta["worst_lateness_s"] < wall
    assert float(found[2]) == pytest.approx(meta["worst_lateness_s"] * 1e3, abs=1e-3)
    assert 0 < meta["worst_at_s"] <= 2.0
    assert len(meta["late"]) == LISTED
    assert all(late > 0 for _, late in meta["late"])
    assert len(out.read_text().splitlines()) == 2002      # header and every row


class FakeClock:
    """A wall clock that moves only when slept on or told to."""

    def __init__(self):
        self.now, self.slept = 100.0, []

    def __call__(self):
        return self.now

    def sleep(self, seconds):
        self.slept.append(seconds)
        self.now += seconds


def test_the_pacer_waits_until_each_point_is_due_and_measures_lateness():
    """Factor 2 from t0 = 1: the point t = 2 is due 0.5 s after the start. Done
    0.2 s after the start it waits 0.3 s (in slices of at most 0.05 s); done at
    0.9 s, the point t = 2.5 (due at 0.75 s) is 0.15 s late and waits for nothing.
    A stop request ends a wait at once."""
    clock = FakeClock()
    pacer = RealTime(2.0, 1.0, clock=clock, sleep=clock.sleep)
    pacer.start()
    clock.now += 0.2
    pacer.pace(2.0)
    assert clock.now == pytest.approx(100.5) and max(clock.slept) <= 0.05
    clock.now = 100.9
    clock.slept.clear()
    pacer.pace(2.5)
    assert clock.slept == []
    r = pacer.report()
    assert r["points"] == 2 and r["overruns"] == 1
    assert r["worst_lateness_s"] == pytest.approx(0.15) and r["worst_at_s"] == 2.5
    assert pacer.summary() == ("real time x2: 1 of 2 points late, the worst by "
                               "150.000 ms at t=2.5 s")
    pacer.pace(10.0, stopped=lambda: True)       # due 4.5 s after the start
    assert clock.now == pytest.approx(100.9) and clock.slept == []


def test_a_bad_factor_is_refused_in_one_line(tmp_path):
    p = orchestrator_cli("run", tmp_path / "none.toml", "--real-time", "0")
    assert p.returncode == 2
    assert "argument --real-time: '0' is not a positive number" in p.stderr
