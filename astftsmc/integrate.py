"""The one fixed-step integrator of the project: classical RK4.

The observer's sign() terms make the loop non-smooth, so every integrator here is
fixed-step (spec section 6); the FMUs and the monolithic reference share this one.
"""


def rk4_step(f, t, x, h, k1=None):
    """x(t + h) by one classical Runge-Kutta step of x' = f(t, x).

    ``x`` and ``f``'s result are tuples of floats; ``k1 = f(t, x)`` may be passed when
    the caller has already evaluated it.
    """
    if k1 is None:
        k1 = f(t, x)
    half = 0.5 * h
    k2 = f(t + half, tuple(a + half * b for a, b in zip(x, k1)))
    k3 = f(t + half, tuple(a + half * b for a, b in zip(x, k2)))
    k4 = f(t + h, tuple(a + h * b for a, b in zip(x, k3)))
    sixth = h / 6.0
    return tuple(a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                 for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4))


def substeps(step_size, internal_step):
    """How many equal internal steps, none longer than ``internal_step``, fill a step."""
    n = int(step_size / internal_step)
    if n * internal_step < step_size * (1.0 - 1e-12):
        n += 1
    return max(n, 1)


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
