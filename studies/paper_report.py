"""The Markdown report of ``reproduce`` (studies.study.reproduce): Tables 2 and 3
of both comparisons beside the paper, Case 1's ratios beside Case 2's, every metric
of every run, the claims checked in each comparison, K1, the observer, where we
differ and the settings. Pure functions of the runs' scores: nothing runs here.

A score is ``{"metrics": {scenario: {label: control_metrics}}, "paper_style":
{scenario: {label: paper_metrics over the paper's 12 s}}}``; comparisons are keyed
as :data:`COMPARISONS`."""

import math

from .metrics import DEFINITIONS, PAPER_FOUR, format_metric, label as metric_label

#: The two comparisons: key -> how the report names it.
COMPARISONS = {"paper": "(a) as the paper gives it",
               "equal": "(b) equal tuning budget"}
MEANS = ("MSE", "EV")          # over the run's whole horizon; ISE_sum, IAE_sum: 0-12 s
FOUR = PAPER_FOUR


def fmt(x):
    """A number with 4 significant digits; "n/a" for none or nan."""
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.4g}"


def value(score, case, label, name):
    """The mean over the angles of ``name`` as the Tables take it: MSE and EV over
    the run, ISE_sum and IAE_sum the paper's sums over 0-12 s, the others over the
    run."""
    table = score["paper_style"] if name in ("ISE_sum", "IAE_sum") else score["metrics"]
    return table[case][label][name][1]


#: (claim, whose, case, ours, theirs, metrics): ``ours`` beats ``theirs`` (smaller)
#: on every one of the metrics.
CLAIMS = (
    ("Case 1: ASTFTSMC beats ASTNTSMC on MSE, EV, ISE_sum and IAE_sum", "the paper",
     "case1", "ASTFTSMC", "ASTNTSMC", FOUR),
    ("Case 2: ASTFTSMC beats ASTNTSMC on MSE, EV, ISE_sum and IAE_sum", "the paper",
     "case2", "ASTFTSMC", "ASTNTSMC", FOUR),
    ("Robustness: ASTFTSMC beats ASTSMC on MSE, EV, ISE_sum and IAE_sum", "the paper",
     "robustness", "ASTFTSMC", "ASTSMC", FOUR),
    ("Fig. 6: ASTFTSMC's torque chatters less than ASTNTSMC's in Case 1", "the paper",
     "case1", "ASTFTSMC", "ASTNTSMC", ("chattering",)),
    ("Case 1: ASTFTSMC beats the cascaded PID on IAE_sum", "a reviewer",
     "case1", "ASTFTSMC", "cascaded PID", ("IAE_sum",)),
    ("Case 2: ASTFTSMC beats the cascaded PID on IAE_sum", "a reviewer",
     "case2", "ASTFTSMC", "cascaded PID", ("IAE_sum",)),
    ("Robustness: ASTFTSMC beats the cascaded PID on IAE_sum", "a reviewer",
     "robustness", "ASTFTSMC", "cascaded PID", ("IAE_sum",)),
    ("Case 1: ASTFTSMC needs less control effort than the cascaded PID", "a reviewer",
     "case1", "ASTFTSMC", "cascaded PID", ("effort",)),
    ("Case 2: ASTFTSMC needs less control effort than the cascaded PID", "a reviewer",
     "case2", "ASTFTSMC", "cascaded PID", ("effort",)),
    ("Case 1: ASTFTSMC's torque chatters less than the cascaded PID's", "a reviewer",
     "case1", "ASTFTSMC", "cascaded PID", ("chattering",)),
    ("Case 2: ASTFTSMC's torque chatters less than the cascaded PID's", "a reviewer",
     "case2", "ASTFTSMC", "cascaded PID", ("chattering",)),
)


def check_claims(scores):
    """[(claim, whose, {comparison: holds})] for every claim of :data:`CLAIMS` in
    every comparison of ``scores``."""
    out = []
    for text, whose, case, ours, theirs, names in CLAIMS:
        holds = {key: all(value(s, case, ours, n) < value(s, case, theirs, n)
                          for n in names) for key, s in scores.items()}
        out.append((text, whose, holds))
    return out


def _cell(score, case, ours, theirs, names, holds):
    word = "holds" if holds else "DOES NOT HOLD"
    if len(names) > 1:
        return word
    n = names[0]
    return f"{word} ({fmt(value(score, case, ours, n))} vs " \
           f"{fmt(value(score, case, theirs, n))})"


def claims_section(scores, claims):
    lines = ["## The claims, checked in both comparisons", "",
             "Each claim in each comparison: (a) the paper's gains for ASTFTSMC and "
             "ASTSMC, ASTNTSMC tuned to the paper's own Tables 2 and 3 rows; (b) every "
             "controller tuned by `tune` with the same budget on the same cost "
             "(docs/tuning.md). IAE_sum is the Tables' IAE (sum over 0-12 s), effort the time "
             "integral of u^2 and chattering the total variation of u per second over "
             "the run, mean of the three angles.", "",
             "| claim | whose | " + " | ".join(COMPARISONS[k] for k in scores) + " |",
             "|---|---|" + "---|" * len(scores)]
    for (text, whose, holds), spec in zip(claims, CLAIMS):
        _, _, case, ours, theirs, names = spec
        cells = [_cell(scores[k], case, ours, theirs, names, holds[k]) for k in scores]
        lines.append(f"| {text} | {whose} | " + " | ".join(cells) + " |")
    return lines + [""]


def tables_section(scores, labels, cases, paper_tables, horizon, ts):
    """Tables 2 and 3: each controller's four metrics in each comparison, beside the
    paper's and the ratio. ``cases`` {case: stop time}; ``labels`` {case: [label]}."""
    lines = []
    for case, table in (("case1", "Table 2"), ("case2", "Table 3")):
        head = " | ".join(f"ours, {COMPARISONS[k]} | ours / paper" for k in scores)
        lines += [f"## {table}: {case.replace('case', 'Case ')}, mean of the three angles",
                  "",
                  f"MSE and EV are means over each run's 0-{cases[case]:g} s (every 1 ms "
                  f"row); ISE_sum and IAE_sum are, as the paper's ISE and IAE, sums over the "
                  f"{int(round(horizon / ts)) + 1} samples at 1 ms of 0-{horizon:g} s "
                  f"(see the ISE/MSE lines below). The table \"All metrics, every run\" "
                  f"uses each run's full horizon instead, so its ISE_sum and IAE_sum "
                  f"are not these.", "",
                  f"| controller | metric | paper | {head} |",
                  "|---|---|---|" + "---|---|" * len(scores)]
        for label in labels[case]:
            paper = paper_tables.get((case, label))
            for name in FOUR:
                p = paper[name] if paper else None
                cells = []
                for s in scores.values():
                    ours = value(s, case, label, name)
                    cells += [fmt(ours), fmt(ours / p) if p else "n/a"]
                lines.append(f"| {label} | {name} | {fmt(p)} | " + " | ".join(cells) + " |")
        lines.append("")
        for label in labels[case]:
            paper = paper_tables.get((case, label))
            if paper:
                n = paper["ISE_sum"] / paper["MSE"]
                lines.append(f"- {label}: the paper's ISE/MSE = {n:.0f} samples, i.e. "
                             f"a logging step of {20.0 / n * 1e3:.3g} ms over 20 s or "
                             f"{12.0 / n * 1e3:.3g} ms over 12 s.")
        lines.append("")
    return lines


def ratios_section(score, paper_tables):
    """Case 1's ours / paper beside Case 2's, for the controllers the paper tabulates
    (comparison (a))."""
    lines = ["## Against the paper: Case 1 beside Case 2", "",
             "Ours / paper in comparison (a), the Tables' windows.", "",
             "| controller | metric | Case 1 (Table 2) | Case 2 (Table 3) |",
             "|---|---|---|---|"]
    for label in ("ASTFTSMC", "ASTNTSMC"):
        for name in FOUR:
            cells = [fmt(value(score, case, label, name) / paper_tables[case, label][name])
                     for case in ("case1", "case2")]
            lines.append(f"| {label} | {name} | " + " | ".join(cells) + " |")
    return lines + [""]


ALL = tuple(DEFINITIONS)


def all_metrics_section(scores):
    lines = ["## All metrics, every run", "",
             "Over each run's whole horizon (20 s for Cases 1 and 2, 30 s for the "
             "robustness test, not the 12 s of the sums in Tables 2 and 3): MSE, EV; "
             "ISE_int and IAE_int, time integrals; ISE_sum and IAE_sum, the paper's sums "
             "over 1 ms samples; peak |e|; settling time, the first time after which "
             "|e| stays below 0.01 rad; control effort (integral of u^2); chattering "
             "index (total variation of u per second); docs/metrics.md defines each. "
             "Mean of the three angles. **not settled** as a "
             "settling time: |e| of at least one angle is still above 0.01 rad at the "
             "run's last sample (it has not settled into the band by the end of the "
             "run), so the mean over the angles has no value.", "",
             "| comparison | experiment | controller | "
             + " | ".join(metric_label(n) for n in ALL) + " |",
             "|---|---|---|" + "---|" * len(ALL)]
    for key, s in scores.items():
        for case, group in s["metrics"].items():
            for label, m in group.items():
                lines.append(f"| {key} | {case} | {label} | " + " | ".join(
                    format_metric(k, m[k][1] if k in m else None) for k in ALL) + " |")
    return lines + [""]


def k1_section(k1):
    lines = ["Fig. 4, K1 in the robustness test (mean over 10-20 s, mean and max "
             "after 20 s):", ""]
    for label, per_axis in k1.items():
        lines.append(f"- {label}: " + "; ".join(
            f"{ax} {a:.3g} -> {b:.3g} (max {c:.3g})" for ax, (a, b, c) in per_axis.items()))
    return lines + [
        "", "With the observer not fed back the disturbance of 0.5 after 20 s must be "
        "rejected by the super-twisting terms alone, so K1 rises, as in the "
        "paper's Fig. 4; with it fed back the observer cancels the disturbance and "
        "K1 stays at its floor.", ""]


def observer_section(estimates):
    return [
        "## What the co-simulated observer estimates", "",
        "In Case 2 after 2 s, max |d2_hat - d2| is "
        + ", ".join(f"{ax} {fmt(v)}" for ax, v in estimates["d2"].items())
        + " rad/s2 against a disturbance amplitude of 0.05, and |d2_hat - (d2 + "
        "d2_hold)| is " + ", ".join(f"{ax} {fmt(v)}" for ax, v in
                                    estimates["lumped"].items())
        + " (RMS " + ", ".join(f"{fmt(v)}" for v in estimates["lumped_rms"].values())
        + " against " + ", ".join(f"{fmt(v)}" for v in estimates["d2_rms"].values())
        + " to d2). Inside a communication step the controller runs on while the "
        "plant holds the torque of the communication point, so channel 2 of the "
        "observer (told the commanded acceleration) sees d2 plus the held "
        "torque's acceleration error d2_hold (a controller output) and estimates "
        "their sum; the law subtracts it, which compensates the hold as well. "
        "`observer_torque = \"applied\"` makes d2_hat follow d2 (3e-4) at the "
        "price of a tracking error about 100 times larger (README, \"What the "
        "observer estimates\").", ""]


def differences_section(score, paper_tables):
    m = score["metrics"]
    return [
        "## Where we differ from the paper", "",
        "- ASTNTSMC is the literature-form law (the paper's own ASTNTSMC law and "
        "gains are not published) with gains tuned by `tune` to the paper's Table 2 "
        "and 3 rows of it (MSE and EV, docs/tuning.md): the row is then as strong as "
        "the paper's, and the ranking, not the value, is the claim tested.",
        "- ISE_sum and IAE_sum depend on the paper's unstated logging; MSE and EV do not, "
        "and those are the ones held to the paper.",
        f"- ASTFTSMC's Case 1 and Case 2 errors are nearly the same (MSE "
        f"{fmt(m['case1']['ASTFTSMC']['MSE'][1])} and "
        f"{fmt(m['case2']['ASTFTSMC']['MSE'][1])}): the observer cancels "
        f"either disturbance and the initial transient dominates. The paper's "
        f"Table 2 MSE is {fmt(paper_tables[('case1', 'ASTFTSMC')]['MSE'])}, "
        f"its Table 3 {fmt(paper_tables[('case2', 'ASTFTSMC')]['MSE'])}.",
        f"- The everyday cascaded PID, which the paper does not show, has MSE "
        f"{fmt(m['case1']['cascaded PID']['MSE'][1])} in Case 1 and "
        f"{fmt(m['case2']['cascaded PID']['MSE'][1])} in Case 2 (ASTNTSMC: "
        f"{fmt(m['case1']['ASTNTSMC']['MSE'][1])}, "
        f"{fmt(m['case2']['ASTNTSMC']['MSE'][1])}), with the smoothest "
        f"torque of all (chattering "
        f"{fmt(m['case1']['cascaded PID']['chattering'][1])} N m/s in Case "
        f"1); the mismatched disturbance of Case 2 is where the observer pays.", ""]
