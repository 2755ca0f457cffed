"""Progress of one time-stepped run on stderr, for the command line's ``run`` (the
master's ``progress(k, n)`` hook, :class:`orchestrator.master.Master`) and any other
loop over a time grid that calls it the same way (the study's ``reference``).

Nothing is shown for a run that ends within ``after`` seconds of wall time (2 s):
a short run prints no more than before. After that, on a terminal a tqdm bar over
the base steps; piped or logged, a plain line at every tenth of the run
("run: t = 8 of 20 s (40 %), 3.1 s, ~4.7 s left"), as compare and reproduce print
one per finished run.
"""

import sys
import time


class RunProgress:
    """``progress(k, n)``: base step k of n done, of a run from ``start`` to
    ``stop`` (s of simulated time). ``clock`` is the wall clock (a test's own)."""

    def __init__(self, start, stop, what="run", stream=None, after=2.0,
                 clock=time.perf_counter):
        self.start, self.stop, self.what = start, stop, what
        self.stream = stream or sys.stderr
        self.after, self.clock = after, clock
        self.started = clock()
        self.bar = None
        self.tenths = 0           # the last tenth of the run a plain line was shown for

    def __call__(self, k, n):
        elapsed = self.clock() - self.started
        if self.bar is None and elapsed < self.after:
            return
        if self.stream.isatty():
            self._bar(k, n)
        else:
            self._line(k, n, elapsed)

    def _bar(self, k, n):
        if self.bar is None:
            from tqdm import tqdm
            # a terminal that reports no size (a bare pty, some CI consoles) gets
            # 80 x 24: tqdm would draw nothing there (no width, and no row to draw on)
            sized = _columns(self.stream) > 0
            self.bar = tqdm(total=n, unit="step", file=self.stream, desc=self.what,
                            dynamic_ncols=sized, ncols=None if sized else 80,
                            nrows=None if sized else 24, unit_scale=True)
        self.bar.update(k - self.bar.n)
        if k == n:
            self.bar.close()

    def _line(self, k, n, elapsed):
        tenths = 10 * k // n
        if tenths <= self.tenths:
            return
        self.tenths = tenths
        t = self.start + (self.stop - self.start) * k / n
        tail = f"~{elapsed * (n - k) / k:.1f} s left" if k < n else "done"
        print(f"{self.what}: t = {t:g} of {self.stop:g} s ({100 * k // n} %), "
              f"{elapsed:.1f} s, {tail}", file=self.stream, flush=True)


def _columns(stream):
    """The width the terminal of ``stream`` reports (0 when it reports no size)."""
    import os
    try:
        size = os.get_terminal_size(stream.fileno())
        return size.columns if size.lines else 0
    except (OSError, ValueError, AttributeError):
        return 0
