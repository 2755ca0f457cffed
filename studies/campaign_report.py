"""What a campaign's table says: the summary per variant and the figures.

Drawn here rather than in :mod:`studies.plots` (the paper's figures) because these
take a campaign's table, not a run's rows.
"""

import math

import numpy as np

from .metrics import format_metric, label as metric_label


def _columns(table):
    return {n: table[n].to_pylist() for n in table.column_names}


def _median_and_worst(m, values, ok):
    """(the median cell, the worst run: an index into ``ok``'s rows, or a float nan
    when the worst is "not settled", or None when no run has a value) of one metric
    over the runs that did not fail. Each cell says over how many runs it is when
    that is not all of them: a settling time's median counts the runs that did not
    settle as the longest times, and says how many settled."""
    finite = values[np.isfinite(values)]
    if m == "settling" and len(values):
        median = float(np.median(np.where(np.isnan(values), np.inf, values)))
        cell = format_metric(m, math.nan if median == np.inf else median)
        if len(finite) < len(values):
            cell += f" ({len(finite)} of {len(values)} settled)"
        if len(finite) < len(values):
            return cell, math.nan          # a run that never settled is the worst
        return cell, ok[int(np.argmax(values))]
    if not len(finite):
        return format_metric(m, None), None
    cell = format_metric(m, float(np.median(finite)))
    if len(finite) < len(values):
        cell += f" (of {len(finite)} runs)"
    return cell, ok[int(np.nanargmax(values))]


def summary(table, campaign):
    """Markdown lines: per variant the runs, failures, median and worst of each
    metric (failed runs left out; a cell over fewer runs says how many), and the
    worst run of the first metric with its varied values."""
    cols = _columns(table)
    metrics, params = campaign.metrics, list(campaign.parameters)
    head = ["variant", "runs", "failed"] + [f"{m} median" for m in metrics] \
        + [f"{m} worst" for m in metrics]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    worst_lines, reasons = [], {}
    for label in campaign.variants:
        rows = [k for k, v in enumerate(cols["variant"]) if v == label]
        ok = [k for k in rows if cols["status"][k] == "ok"]
        failed = len(rows) - len(ok)
        cells = [label, str(len(rows)), str(failed)]
        worst = {}
        for m in metrics:
            values = np.array([cols[m][k] for k in ok], float)
            cell, worst[m] = _median_and_worst(m, values, ok)
            cells.append(cell)
        for m in metrics:
            k = worst[m]
            cells.append(format_metric(m, k) if k is None or isinstance(k, float) else
                         f"{cols[m][k]:.4g} (run {cols['index'][k]})")
        lines.append("| " + " | ".join(cells) + " |")
        k = worst[metrics[0]]
        if k is not None and not isinstance(k, float):
            worst_lines.append(f"- {label}: worst {metrics[0]} in run {cols['index'][k]}"
                               + (": " + ", ".join(f"{p} = {cols[p][k]:.6g}"
                                                   if isinstance(cols[p][k], float)
                                                   else f"{p} = {cols[p][k]!r}"
                                                   for p in params) if params else ""))
        for k in rows:
            if cols["status"][k] != "ok":
                reasons.setdefault(label, []).append(
                    f"run {cols['index'][k]} {cols['status'][k]}: {cols['error'][k]}")
    out = lines + [""] + worst_lines
    if reasons:
        out += ["", "Failed runs (first three per variant):"]
        for label, why in reasons.items():
            out += [f"- {label}: " + "; ".join(why[:3])
                    + (f"; and {len(why) - 3} more" if len(why) > 3 else "")]
    return out


def _box_label(variant, metric, shown, runs):
    """A box's tick label: the variant, and the count of runs the box is over when
    that is fewer than the runs that did not fail ("ASTSMC\n12 of 100 settled")."""
    if shown == runs:
        return variant
    what = "settled" if metric == "settling" else "with a value"
    return f"{variant}\n{shown} of {runs} {what}"


def _parameter_units(campaign):
    """{"component.variable": unit} of the scenario's FMUs ({} if they cannot be
    read: a figure then says "-")."""
    from orchestrator.cli import _units
    from orchestrator.scenario import ScenarioError, load
    try:
        return _units(load(campaign.scenario, campaign.fmu_dir))
    except (ScenarioError, OSError):
        return {}


def figures(table, campaign):
    """{file name: figure}: each metric's distribution per variant; each metric
    against each varied parameter (numeric ones), one colour per variant."""
    from . import plots     # the Agg backend, set there for every figure we draw
    plt = plots.plt
    cols = _columns(table)
    labels = list(campaign.variants)
    metrics = campaign.metrics
    ok = np.array([s == "ok" for s in cols["status"]])
    variant = np.array(cols["variant"], dtype=object)
    out = {}
    fig, panels = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics) + 1, 3.6),
                               squeeze=False, layout="constrained")
    for panel, m in zip(panels[0], metrics):
        values = np.array(cols[m], float)
        data = [values[ok & (variant == lab) & np.isfinite(values)] for lab in labels]
        runs = [int(np.sum(ok & (variant == lab))) for lab in labels]
        panel.boxplot([d if len(d) else [math.nan] for d in data],
                      tick_labels=[_box_label(lab, m, len(d), n)
                                   for lab, d, n in zip(labels, data, runs)])
        positive = np.concatenate(data) if data else np.array([])
        if len(positive) and positive.min() > 0 and positive.max() / positive.min() > 100:
            panel.set_yscale("log")
        panel.set_title(m + (": runs that settled" if m == "settling" else ""))
        panel.set_ylabel(metric_label(m))
        panel.tick_params(axis="x", labelrotation=30)
    fig.suptitle(f"{campaign.path.stem}: each metric per variant (runs that did not "
                 f"fail; a box over fewer runs says how many)")
    out["distributions.png"] = fig
    params = [p for p in campaign.parameters
              if all(isinstance(x, (int, float)) and not isinstance(x, bool)
                     for x in cols[p])]
    if params:
        from matplotlib.ticker import MaxNLocator
        units = _parameter_units(campaign)
        fig, panels = plt.subplots(len(metrics), len(params),
                                   figsize=(3.2 * len(params) + 1.5, 2.6 * len(metrics)),
                                   squeeze=False, layout="constrained")
        for i, m in enumerate(metrics):
            values = np.array(cols[m], float)
            for j, p in enumerate(params):
                x = np.array(cols[p], float)
                panel = panels[i][j]
                for c, lab in enumerate(labels):
                    sel = ok & (variant == lab)
                    panel.plot(x[sel], values[sel], ".", color=f"C{c}", label=lab,
                               alpha=0.7)
                # a few ticks without an offset: Jyy's 4-digit values ran together
                panel.xaxis.set_major_locator(MaxNLocator(4))
                panel.ticklabel_format(axis="x", useOffset=False)
                if i == len(metrics) - 1:
                    panel.set_xlabel(f"{p} ({units.get(p) or '-'})")
                if j == 0:
                    panel.set_ylabel(metric_label(m) + (
                        "\nruns that settled" if m == "settling" else ""))
        panels[0][-1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
        fig.suptitle(f"{campaign.path.stem}: each metric against each varied parameter")
        out["metrics_vs_parameters.png"] = fig
    return out
