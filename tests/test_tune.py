"""The tune command (studies/tune.py): Optuna's TPE over a scenario's parameters,
each trial a campaign run. The truth is a toy with an analytic optimum
(scenarios/examples/tune_toy.toml): the plant coasts on phi0 + dphi0 t against
phi_ref = 0.1 cos t, so the MSE is least at the least-squares line through the
reference's samples, which numpy computes here without any simulation."""

import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from studies.study import SCENARIOS
from studies.tune import TuneError, load_tuning, tune

from independent import orchestrator_cli

TOY = SCENARIOS / "examples" / "tune_toy.toml"
RANGES = "phi0=-0.2:0.2,dphi0=-0.2:0.2"


def toy_cost(phi0, dphi0):
    """The toy's MSE: mean over its 201 samples (0-2 s at 10 ms) of the phi error
    squared, over three angles of which theta and psi have no error."""
    t = np.arange(201) * 0.01
    return float(np.mean((phi0 + dphi0 * t - 0.1 * np.cos(t)) ** 2) / 3)


def toy_optimum():
    t = np.arange(201) * 0.01
    line, *_ = np.linalg.lstsq(np.c_[np.ones_like(t), t], 0.1 * np.cos(t), rcond=None)
    return line, toy_cost(*line)


def test_tune_finds_the_toys_least_squares_line(tmp_path, fmu_dir):
    """60 trials in this process (deterministic for the seed; 6 s of CPU)."""
    tuning = load_tuning(TOY, "plant", RANGES, "mse", fmu_dir)
    study = tune(tuning, tmp_path / "toy", 60, seed=0, workers=1,
                 announce=lambda text: None)
    (phi0, dphi0), least = toy_optimum()        # (0.1213, -0.0759), 2.05e-5
    best = study.best_trial
    assert len(study.trials) == 60
    # measured with seed 0: best cost 1.31 times the least, phi0 off by 0.0062 and
    # dphi0 by 0.0020 (of ranges of 0.4); bounds about twice those
    assert best.value < 2.0 * least
    assert abs(best.params["phi0"] - phi0) < 0.015
    assert abs(best.params["dphi0"] - dphi0) < 0.01
    table = pq.read_table(tmp_path / "toy" / "trials.parquet").to_pydict()
    assert table["number"] == list(range(60)) and set(table["state"]) == {"COMPLETE"}
    assert min(table["cost"]) == best.value
    snippet = (tmp_path / "toy" / "best.toml").read_text()
    assert "[variants.QuadrotorAttitude-tuned]" in snippet
    assert f"phi0 = {best.params['phi0']!r}" in snippet
    for name in ("history.png", "importance.png"):
        assert (tmp_path / "toy" / name).stat().st_size > 10_000


def test_trials_run_as_campaign_runs_on_dask_workers(tmp_path, fmu_dir):
    """On a local cluster of 2 worker processes: every trial's cost is the toy's MSE
    at its parameters (the plant is exact), computed on the workers."""
    import os
    tuning = load_tuning(TOY, "plant", RANGES, "mse", fmu_dir)
    study = tune(tuning, tmp_path / "dask", 6, seed=0, workers=2,
                 announce=lambda text: None)
    assert len(study.trials) == 6
    for t in study.trials:
        assert t.value == pytest.approx(toy_cost(t.params["phi0"], t.params["dphi0"]),
                                        rel=1e-9)
    workers = {t.user_attrs["worker"] for t in study.trials}
    assert None not in workers and f":{os.getpid()}" not in " ".join(workers)


def test_resume_continues_the_study_without_repeating_a_trial(tmp_path, fmu_dir):
    tuning = load_tuning(TOY, "plant", RANGES, "mse", fmu_dir)
    out = tmp_path / "study"
    first = [t.params for t in tune(tuning, out, 5, workers=1,
                                    announce=lambda text: None).trials]
    study = tune(tuning, out, 9, workers=1, resume=True, announce=lambda text: None)
    params = [t.params for t in study.trials]
    assert len(params) == 9 and params[:5] == first
    assert len({(p["phi0"], p["dphi0"]) for p in params}) == 9
    assert pq.read_table(out / "trials.parquet").num_rows == 9
    with pytest.raises(TuneError, match="holds a study already"):
        tune(tuning, out, 9, workers=1, announce=lambda text: None)
    other = load_tuning(TOY, "plant", "phi0=-0.3:0.2,dphi0=-0.2:0.2", "mse", fmu_dir)
    with pytest.raises(TuneError, match="another ranges"):
        tune(other, out, 12, workers=1, resume=True, announce=lambda text: None)


@pytest.mark.parametrize("parameters, message", [
    ("phi0=-1:1,nope=0:1", "--parameters nope: QuadrotorAttitude (component plant) "
                           "has no Real parameter 'nope' (its parameters: Jxx, "),
    ("phi=0:1", "--parameters phi: QuadrotorAttitude (component plant) 'phi' is a "
                "output Real, not a Real parameter"),
    ("K1_*", "--parameters K1_*: QuadrotorAttitude (component plant) has no Real "
             "parameter 'K1_*'"),
    ("phi0=1:0", "--parameters plant.phi0: '1:0': needs finite LOW < HIGH"),
    ("phi0", "--parameters plant.phi0: its value 0.0 is not positive: give a range, "
             "phi0=LOW:HIGH[:log]"),
])
def test_bad_parameters_are_refused_naming_the_component_and_variable(
        tmp_path, fmu_dir, parameters, message):
    p = orchestrator_cli("tune", TOY, "--component", "plant", "--parameters", parameters,
                         "--budget", "3", "--output", tmp_path / "t", "--fmu-dir", fmu_dir)
    assert p.returncode == 1 and p.stderr.count("\n") == 1, p.stderr
    assert p.stderr.startswith(f"error: {TOY}: {message}"), p.stderr
    assert not (tmp_path / "t").exists()


def test_a_bad_component_or_cost_is_refused(tmp_path, fmu_dir):
    p = orchestrator_cli("tune", TOY, "--component", "nope", "--parameters", "lam",
                         "--budget", "3", "--fmu-dir", fmu_dir)
    assert p.returncode == 1
    assert p.stderr == (f"error: {TOY}: --component nope: no such component (components: "
                        f"reference, plant)\n")
    p = orchestrator_cli("tune", TOY, "--component", "plant", "--parameters", RANGES,
                         "--cost", "rms", "--budget", "3", "--fmu-dir", fmu_dir)
    assert p.returncode == 1 and "--cost rms: not one of ise, iae, mse" in p.stderr


def test_a_custom_cost_is_called_on_the_rows(tmp_path, fmu_dir):
    """FILE.py:FUNCTION as the cost, here the final phi = phi0 + 2 dphi0, nan when it
    is negative: a trial whose cost is not finite is a failed trial, not the end."""
    (tmp_path / "final_phi.py").write_text(
        "import math\n"
        "def cost(rows):\n"
        "    return rows['phi'][-1] if rows['phi'][-1] >= 0 else math.nan\n")
    tuning = load_tuning(TOY, "plant", RANGES, f"{tmp_path / 'final_phi.py'}:cost",
                         fmu_dir)
    study = tune(tuning, tmp_path / "s", 8, workers=1, announce=lambda text: None)
    states = set()
    for t in study.trials:
        final = t.params["phi0"] + 2.0 * t.params["dphi0"]
        states.add(t.state.name)
        if final >= 1e-12:
            assert t.state.name == "COMPLETE" and t.value == pytest.approx(final, abs=1e-12)
        elif final < -1e-12:
            assert t.state.name == "FAIL" and t.user_attrs["error"] == "the cost is nan"
    assert states == {"COMPLETE", "FAIL"}           # seed 0: both kinds in 8 trials
