"""Progress of `run` and `reference` (issue 24, item 6): orchestrator.progress.
RunProgress on the master's progress(k, n) hook and the reference's, shown only
after 2 s of wall time, a tqdm bar on a terminal, plain lines when piped; and the
default result names of the README's commands, which must not collide."""

import io
import shutil
from pathlib import Path

from astftsmc.paper import CASE2
from astftsmc.reference_sim import simulate
from orchestrator.progress import RunProgress

from independent import orchestrator_cli

ROOT = Path(__file__).resolve().parent.parent


class Clock:
    """A wall clock the test moves: no sleeping."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class Terminal(io.StringIO):
    def isatty(self):
        return True


def drive(stream, seconds_per_call, n=1000, every=100):
    clock = Clock()
    progress = RunProgress(0.0, 20.0, "run", stream=stream, clock=clock)
    for k in range(every, n + 1, every):
        clock.now += seconds_per_call
        progress(k, n)
    return stream.getvalue()


def test_piped_progress_is_a_line_per_tenth_after_two_seconds():
    text = drive(io.StringIO(), 0.5)        # 0.5 s of wall time per 2 s simulated
    lines = text.splitlines()
    # 0.5, 1.0, 1.5 s: nothing yet; from 2.0 s (40 %) on a line per tenth
    assert lines[0] == "run: t = 8 of 20 s (40 %), 2.0 s, ~3.0 s left"
    assert [line.split("(")[1].split(")")[0] for line in lines] == \
        ["40 %", "50 %", "60 %", "70 %", "80 %", "90 %", "100 %"]
    assert lines[-1] == "run: t = 20 of 20 s (100 %), 5.0 s, done"


def test_a_run_shorter_than_two_seconds_prints_nothing():
    assert drive(io.StringIO(), 0.19) == ""
    assert drive(Terminal(), 0.19) == ""


def test_on_a_terminal_a_tqdm_bar_to_the_end():
    text = drive(Terminal(), 0.5)
    assert "\r" in text and "run:" in text          # tqdm redraws one line
    last = text.split("\r")[-1]
    assert "100%" in last and "1.00k/1.00k" in last
    assert "run: t =" not in text                   # no plain lines on a terminal


def test_reference_calls_the_hook_to_its_last_step():
    seen = []
    simulate(CASE2, stop_time=0.05, progress=lambda k, n: seen.append((k, n)))
    assert seen == [(k, 500) for k in range(100, 501, 100)]


def test_readme_toml_then_ssp_runs_write_their_own_results(tmp_path, fmu_dir):
    """The README's first command, then `export-ssp` and `run results/case2.ssp`
    in a fresh folder: the SSP run's default result is results/case2-ssp.csv, not
    the TOML run's results/case2.csv (which made it exit 1)."""
    shutil.copytree(ROOT / "scenarios", tmp_path / "scenarios")
    short = ("--stop-time", "0.05", "--fmu-dir", fmu_dir)
    first = orchestrator_cli("run", "scenarios/case2.toml", *short, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    exported = orchestrator_cli("export-ssp", "scenarios/case2.toml", "-o",
                                "results/case2.ssp", "--fmu-dir", fmu_dir, cwd=tmp_path)
    assert exported.returncode == 0, exported.stderr
    ssp = orchestrator_cli("run", "results/case2.ssp", "--stop-time", "0.05",
                           cwd=tmp_path)
    assert ssp.returncode == 0, ssp.stderr
    assert "wrote results/case2-ssp.csv" in ssp.stdout
    # still Case 2 to the paper's Table 3 (a short run: not compared, and it says so)
    assert "not compared with Table 3" in ssp.stdout
    assert {p.name for p in (tmp_path / "results").glob("*.csv")} == \
        {"case2.csv", "case2-ssp.csv"}
    assert "run: t =" not in first.stderr + ssp.stderr     # short runs: no progress
