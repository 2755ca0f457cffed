"""Real-time pacing (``run --real-time [FACTOR]``): every communication point is
held back to the wall clock.

The point at simulated time t is due at wall time w0 + (t - t0) / FACTOR, w0 the
wall clock (time.monotonic) when the start row was recorded: FACTOR 1 is real
time, 2 twice as fast, 0.5 half as fast. When the step to a point is done, its
lateness is the wall time then minus the time it was due: a point with lateness >
0 is an overrun (the master fell behind: there is nothing to wait for), else the
pacer sleeps until it is due, in slices of at most ``SLICE`` s so that a stop
request (Ctrl-C, SIGTERM) is seen within one. A late master does not try to
catch up by skipping waits later: each point keeps its own deadline, so lateness
can grow but never exceeds what the computation itself cost.

The compiled loop stays the fast path: under pacing it is handed one base step per
call (the pacer runs between calls). Each point's lateness is measured; what is
kept is bounded whatever the run's length: the count of points and of overruns,
the worst lateness and when, the total, and the first ``LISTED`` overruns in full.
``report()`` is what the front ends write.
"""

import math
import time

#: the longest sleep between two looks at a stop request (s)
SLICE = 0.05
#: the overruns listed in full in the report (the first ones)
LISTED = 100


class RealTime:
    """Paces a run's communication points after the start."""

    def __init__(self, factor, start_time, clock=time.monotonic, sleep=time.sleep):
        if not (isinstance(factor, (int, float)) and factor > 0 and math.isfinite(factor)):
            raise ValueError(f"real-time factor must be a positive finite number, not "
                             f"{factor!r}")
        self.factor, self.start_time = float(factor), start_time
        self.clock, self.sleep = clock, sleep
        self.points = self.overruns = 0
        self.worst, self.worst_at, self.total_late = 0.0, None, 0.0
        self.late = []                  # the first LISTED overruns: [t, lateness]
        self.started = None

    def start(self):
        """The wall time the start row was recorded at: w0."""
        self.started = self.clock()

    def pace(self, t, stopped=lambda: False):
        """Point ``t`` is done: record its lateness, then wait until it is due (or
        until ``stopped()``)."""
        due = self.started + (t - self.start_time) / self.factor
        now = self.clock()
        self.points += 1
        lateness = now - due
        if lateness > 0:
            self.overruns += 1
            self.total_late += lateness
            if len(self.late) < LISTED:
                self.late.append([float(t), lateness])
            if lateness > self.worst:
                self.worst, self.worst_at = lateness, float(t)
        while now < due and not stopped():
            self.sleep(min(due - now, SLICE))
            now = self.clock()

    def report(self):
        """{factor, points, overruns, worst_lateness_s, worst_at_s,
        mean_lateness_s (of the overruns), late: [[t, lateness], ...] (the first
        LISTED overruns)} of the points paced so far."""
        return {"factor": self.factor, "points": self.points, "overruns": self.overruns,
                "worst_lateness_s": self.worst, "worst_at_s": self.worst_at,
                "mean_lateness_s": self.total_late / self.overruns if self.overruns
                else 0.0, "late": list(self.late)}

    def summary(self):
        """One line for stderr."""
        r = self.report()
        if not r["overruns"]:
            return (f"real time x{r['factor']:g}: {r['points']} points, no overrun")
        return (f"real time x{r['factor']:g}: {r['overruns']} of {r['points']} points "
                f"late, the worst by {r['worst_lateness_s'] * 1e3:.3f} ms at "
                f"t={r['worst_at_s']:.9g} s")
