"""Costs that tune a baseline to the paper's own row of it (issue 24, item 2): how
far a run's MSE and EV, over the study's windows (the case's whole horizon, every
1 ms row, as reproduce's Tables 2 and 3 take them), are from the paper's Table 2 or 3
row of the controller, as max |ln(ours / paper)| over the two (0 when both agree,
ln 1.15 = 0.14 at 15 %). For ``tune --cost studies.paper_costs:case1_ASTNTSMC``."""

import math

from .metrics import control_metrics


def paper_row_distance(rows, case, label, names=("MSE", "EV")):
    """max over ``names`` of |ln(ours / paper)| for the paper's (case, label) row."""
    from astftsmc.paper import PAPER_TABLES
    paper = PAPER_TABLES[case, label]
    ours = control_metrics(rows)
    return max(abs(math.log(ours[n][1] / paper[n])) for n in names)


def case1_ASTNTSMC(rows):  # noqa: N802 - named after the paper's row
    return paper_row_distance(rows, "case1", "ASTNTSMC")


def case2_ASTNTSMC(rows):  # noqa: N802
    return paper_row_distance(rows, "case2", "ASTNTSMC")
