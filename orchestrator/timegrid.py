"""The fixed-step time grid of a co-simulation (and of the monolithic reference)."""


class StepGrid:
    """A fixed-step time grid t_k = start + k step, k = 0 .. n_steps, counted in
    integer nanoseconds: t_k = (start_ns + k step_ns) / 1e9 is the double nearest to
    the true time (k * 0.001 is not), nothing is summed, the last point is the stop
    time, and the times are those libcosim gives its FMUs."""

    TICKS = 1_000_000_000          # per second

    def __init__(self, start_ticks, step_ticks, n_steps):
        self.start_ticks, self.step_ticks, self.n_steps = start_ticks, step_ticks, n_steps
        self.start = start_ticks / self.TICKS
        self.step = step_ticks / self.TICKS

    @classmethod
    def of(cls, start, stop, step):
        ticks = [round(x * cls.TICKS) for x in (start, stop, step)]
        start_t, stop_t, step_t = ticks
        if step_t < 1 or abs(step_t / cls.TICKS - step) > 1e-12 * step:
            raise ValueError(f"step {step!r} is not a whole number of nanoseconds")
        n, rest = divmod(stop_t - start_t, step_t)
        if n < 1 or rest:
            raise ValueError(f"step {step!r} does not divide [{start!r}, {stop!r}] "
                             f"into whole steps")
        return cls(start_t, step_t, n)

    def time(self, k):
        return (self.start_ticks + k * self.step_ticks) / self.TICKS

    def span(self, k, m=1):
        """The step size from t_k to t_(k+m), as hosts pass it: t_(k+m) - t_k."""
        return self.time(k + m) - self.time(k)
