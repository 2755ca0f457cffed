"""The command line as a user meets it, and the metrics against hand computation."""

import json
import subprocess
import sys

import numpy as np
import pytest
from fmpy.util import read_csv

from orchestrator.metrics import paper_metrics


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator", *args],
                          capture_output=True, text=True)


def test_reference_writes_csv_metadata_metrics_and_plot(tmp_path):
    out = tmp_path / "r" / "case1.csv"
    png = tmp_path / "fig" / "case1.png"
    p = run_cli("reference", "case1", "--stop-time", "0.5", "--output-file", str(out),
                "--plot", str(png))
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
    p = run_cli(*args)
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
    assert m["ISE"][0] == pytest.approx((6, 1.25, 5))
    assert m["IAE"][0] == pytest.approx((4, 2.5, 5))
    assert m["MSE"][1] == pytest.approx((6 / 5 + 0.25 + 1) / 3)
    # a horizon and sample time select rows 0, 2, 4 ms up to 2 ms
    sub = paper_metrics(r, horizon=0.002, sample_time=0.002)
    assert sub["samples"] == 2 and sub["ISE"][0][0] == pytest.approx(1 + 4)
