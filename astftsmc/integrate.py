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
