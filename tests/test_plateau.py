"""The plateau of the ASTFTSMC tracking error (issue 24, item 5; docs/mathematics.md
section 8): on the monolithic reference of Case 2 (the session's case2_reference),
the adaptation holds |s| at mu while the super-twisting integral w drains, so the
error sits at the root of lam e^(1/a) + q e = mu and the plateau ends when |w| has
drained exponentially to Km mu^rho1. Both predictions against the measured run."""

import numpy as np
import pytest

from astftsmc.paper import CASE2
from studies import plateau, plots

from independent import orchestrator_cli

AXES = ("phi", "theta", "psi")


def test_the_level_is_the_surface_at_mu(case2_reference):
    found = plateau.measured(case2_reference, CASE2)
    levels = []
    for ax in AXES:
        p = found[ax]
        assert p is not None, ax
        # measured: 0.47e-3, 1.11e-3, 0.53e-3 relative (phi, theta, psi); bound 2e-3
        assert p["level"] == pytest.approx(p["level_pred"], rel=2e-3), ax
        # it lasts: at least a second on the plateau before its end
        assert p["t_end"] - p["t0"] > 1.0, ax
        levels.append(p["level"])
    # q differs per axis (5, 3, 4), so do the levels: theta's the highest
    assert levels[1] > levels[2] > levels[0]
    # the root solves its equation, to the bisection's resolution
    g = CASE2.gains
    e = plateau.plateau_level(g.mu, g.lam, g.a, g.q_theta)
    assert g.lam * e ** (1 / g.a) + g.q_theta * e == pytest.approx(g.mu, rel=1e-12)


def test_the_end_is_when_w_has_drained_to_km_mu_rho1(case2_reference):
    g = CASE2.gains
    found = plateau.measured(case2_reference, CASE2)
    for ax in AXES:
        p = found[ax]
        # |w| reaches Km mu^rho1 where the exponential drain says: measured 7.4 to
        # 8.9 ms after the prediction (on the robustness test -6.3 to 2.2 ms); bound 20 ms
        assert abs(p["t_floor"] - p["end_pred"]) < 0.02, ax
        # then |s| leaves mu (below ON_MU mu): measured 0.33 to 0.34 s later; bound 0.5 s
        assert 0.0 < p["t_end"] - p["end_pred"] < 0.5, ax
        # over the plateau |w| follows the predicted exponential
        t = case2_reference["time"]
        on = (t >= p["t0"]) & (t <= p["end_pred"])
        predicted = abs(p["w0"]) * np.exp(-plateau.drain_rate(g.mu, g.rho1, g.eps)
                                          * (t[on] - p["t0"]))
        measured = np.abs(case2_reference[f"w_{ax}"][on])
        # measured: at most 0.50 % apart (each axis); bound 1 %
        worst = float(np.max(np.abs(measured / predicted - 1)))
        assert worst < 0.01, (ax, worst)


def test_plateau_command_figure_and_refusal(case2_reference, tmp_path):
    from orchestrator.recording import write
    csv = tmp_path / "ref.csv"
    write(csv, case2_reference, {})
    png = tmp_path / "plateau.png"
    p = orchestrator_cli("plateau", "case2", "--result", csv, "--plot", png)
    assert p.returncode == 0, p.stderr
    assert f"wrote {png}" in p.stdout and png.stat().st_size > 50_000
    assert "predicted" in p.stdout and len(p.stdout.splitlines()) == 5
    fig = plateau.figure(case2_reference, CASE2)
    try:
        assert len(fig.axes) == 12
        assert [a.get_yscale() for a in fig.axes[:3]] == ["log"] * 3
    finally:
        plots.plt.close(fig)
    bad = tmp_path / "bad.csv"
    write(bad, case2_reference[["time", "phi"]], {})
    p = orchestrator_cli("plateau", "case2", "--result", bad, "--plot", png)
    assert p.returncode == 1 and "not a result of `reference`" in p.stderr
    assert "Traceback" not in p.stderr
