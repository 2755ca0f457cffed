"""The command line as a user meets it, and the metrics against hand computation."""

import json
import subprocess

import numpy as np
import pytest
from fmpy.util import read_csv

from independent import orchestrator_cli
from studies.metrics import paper_metrics


def test_reference_writes_csv_metadata_metrics_and_plot(tmp_path):
    out = tmp_path / "r" / "case1.csv"
    png = tmp_path / "fig" / "case1.png"
    p = orchestrator_cli("reference", "case1", "--stop-time", "0.5", "--output-file", out,
                         "--plot", png)
    assert p.returncode == 0, p.stderr
    result = read_csv(str(out))
    assert len(result) == 501 and result["time"][-1] == 0.5
    assert {"phi", "u_phi", "K1_phi", "d2_hat_psi", "phi_ref"} <= set(result.dtype.names)
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["case"] == "case1" and "fmpy" in meta["versions"]
    assert png.stat().st_size > 20_000
    assert "MSE" in p.stdout and "paper" in p.stdout


@pytest.mark.parametrize("args, words", [
    (["reference", "case2", "--step", "0.3", "--stop-time", "1"], ["case2", "0.3"]),
    (["reference", "case7"], ["case7"]),
])
def test_bad_input_is_one_line_and_no_traceback(args, words):
    p = orchestrator_cli(*args)
    assert p.returncode != 0
    assert "Traceback" not in p.stderr
    last = p.stderr.strip().splitlines()[-1]
    for word in words:
        assert word in last, p.stderr


def test_paper_metrics_by_hand():
    t = np.arange(0, 0.0045, 0.001)        # 0, 1, 2, 3, 4 ms
    r = np.zeros(len(t), dtype=[(n, float) for n in (
        "time", "phi", "theta", "psi", "phi_ref", "theta_ref", "psi_ref")])
    r["time"] = t
    r["phi"] = [1, -1, 2, 0, 0]            # errors: reference 0
    r["theta"] = [0.5, 0.5, 0.5, 0.5, 0.5]
    r["psi_ref"] = [1, 1, 1, 1, 1]         # error -1 everywhere
    m = paper_metrics(r)
    assert m["MSE"][0] == pytest.approx((6 / 5, 0.25, 1.0))
    assert m["EV"][0] == pytest.approx((6 / 5 - (2 / 5) ** 2, 0.0, 0.0))
    assert m["ISE_sum"][0] == pytest.approx((6, 1.25, 5))
    assert m["IAE_sum"][0] == pytest.approx((4, 2.5, 5))
    assert m["MSE"][1] == pytest.approx((6 / 5 + 0.25 + 1) / 3)
    # a horizon and sample time select rows 0, 2, 4 ms up to 2 ms
    sub = paper_metrics(r, horizon=0.002, sample_time=0.002)
    assert sub["samples"] == 2 and sub["ISE_sum"][0][0] == pytest.approx(1 + 4)


def test_every_option_and_sub_command_has_help_and_the_program_its_name():
    import argparse

    from orchestrator.cli import build_parser, program_name
    parser = build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helped = {c.dest: c.help for c in subs._choices_actions}
    assert set(helped) == set(subs.choices)
    for name, sub in [("", parser)] + list(subs.choices.items()):
        assert name == "" or helped[name], name
        for action in sub._actions:
            assert action.help and action.help != argparse.SUPPRESS, \
                (name, action.option_strings or action.dest)
    assert program_name("/usr/local/bin/astftsmc") == "astftsmc"
    assert program_name("/x/orchestrator/__main__.py") == "python -m orchestrator"


def test_console_script_names_itself_astftsmc():
    import shutil
    script = shutil.which("astftsmc")
    if script is None:
        pytest.skip("the console script is not installed")
    p = subprocess.run([script, "--help"], capture_output=True, text=True)
    assert p.returncode == 0 and p.stdout.startswith("usage: astftsmc "), p.stdout


def test_describe_an_fmu_lists_parameters_ports_and_documentation(fmu_dir, tmp_path):
    fmu = fmu_dir / "ASTFTSMC.fmu"
    p = orchestrator_cli("describe", str(fmu))
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    for section in ("inputs (15):", "outputs (21):", "parameters ("):
        assert any(line.strip().startswith(section) for line in lines), section
    lam = next(line.split() for line in lines if line.split()[:1] == ["lam"])
    assert lam[1:4] == ["Real", "-", "10.0"] and "surface gain" in " ".join(lam)
    jxx = next(line.split() for line in lines if line.split()[:1] == ["Jxx"])
    assert jxx[1:4] == ["Real", "kg.m2", "0.0552"]
    u = next(line.split() for line in lines if line.split()[:1] == ["u_phi"])
    assert u[1:3] == ["Real", "N.m"]
    k1 = next(line for line in lines if line.split()[:1] == ["K1_phi"])
    assert "none (a state)" in k1
    assert "documentation/index.html" in p.stdout
    page = tmp_path / "doc.html"
    d = orchestrator_cli("doc", str(fmu), "-o", str(page), "--no-open")
    assert d.returncode == 0, d.stderr
    assert "<td>lam</td>" in page.read_text() and "docs/ports.md" in page.read_text()
    bad = orchestrator_cli("describe", str(tmp_path / "none.fmu"))
    assert bad.returncode == 1 and "no such file" in bad.stderr


def test_describe_a_scenario_lists_its_variants(fmu_dir):
    p = orchestrator_cli("describe", "scenarios/case2.toml", "--fmu-dir", str(fmu_dir))
    assert p.returncode == 0, p.stderr
    assert "variants (run one with `run SCENARIO --variant NAME`):" in p.stdout
    assert "  QuaternionPlant: component plant -> QuaternionAttitude.fmu" in p.stdout


def test_run_variant(tmp_path, fmu_dir):
    out = tmp_path / "v.csv"
    p = orchestrator_cli("run", "scenarios/case2.toml", "--variant", "QuaternionPlant",
                         "--stop-time", "0.05", "--fmu-dir", fmu_dir, "--output-file", out)
    assert p.returncode == 0, p.stderr
    names = read_csv(str(out)).dtype.names
    assert "plant.phi" in names
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["variant"] == "QuaternionPlant"
    bad = orchestrator_cli("run", "scenarios/case2.toml", "--variant", "LQR", "--fmu-dir",
                           fmu_dir, "--output-file", out)
    assert bad.returncode == 1 and "no variant 'LQR'" in bad.stderr
    assert "ASTNTSMC, CascadedPID, QuaternionPlant" in bad.stderr


@pytest.mark.parametrize("stop, compared", [("0.05", ()), ("8", ()),
                                            ("12.5", ("ISE_sum", "IAE_sum"))])
def test_short_runs_are_not_compared_with_the_paper(tmp_path, fmu_dir, stop, compared):
    p = orchestrator_cli("run", "scenarios/case2.toml", "--stop-time", stop, "--fmu-dir",
                         fmu_dir, "--output-file", tmp_path / "c.csv")
    assert p.returncode == 0, p.stderr
    lines = {line.split()[0]: line for line in p.stdout.splitlines()
             if line.startswith("  ")}
    for name in ("MSE", "EV", "ISE_sum", "IAE_sum"):
        assert ("ratio" in lines[name]) == (name in compared), lines[name]
    if stop != "12.5":
        assert "0-12 s)" not in p.stdout     # the sums are over the run's own span
        assert f"0-{stop} s" in p.stdout
    assert "not compared with Table 3" in p.stdout
    assert "MSE and EV are over 0-20 s" in p.stdout.replace("'s", "") or \
        "the paper's MSE and EV are over 0-20 s" in p.stdout


def test_paper_comparison_rule():
    from studies.metrics import paper_comparison
    t = np.round(np.arange(0, 20.0005, 0.001), 9)
    r = np.zeros(len(t), dtype=[(n, float) for n in (
        "time", "phi", "theta", "psi", "phi_ref", "theta_ref", "psi_ref")])
    r["time"] = t
    r["phi"] = 0.01
    full = paper_comparison(r, 20.0)
    assert full["mean_covered"] and full["sums_covered"]
    assert full["sums"]["samples"] == 12001 and full["mean"]["samples"] == 20001
    assert full["sum_window"] == (0.0, 12.0) and full["mean_window"] == (0.0, 20.0)
    part = paper_comparison(r[t <= 15], 20.0)
    assert part["sums_covered"] and not part["mean_covered"]
    coarse = paper_comparison(r[::2], 20.0)      # a 2 ms grid lacks half the samples
    assert not coarse["sums_covered"] and "6001 of the 12001" in coarse["why"]
    assert not paper_comparison(r, 30.0)["mean_covered"]
