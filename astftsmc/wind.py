"""Wind velocity in the world frame (m/s, z up) as pure functions of time, on ``math``
only (bundled in the FMUs).

"none", "constant", "sinusoid" and "ladder" are RotorPy 3.0.0's NoWind, ConstantWind,
SinusoidWind and LadderWind (rotorpy/wind/default_winds.py), written as RotorPy
writes them so that the two agree bit for bit. RotorPy's winds take the vehicle's
position too; these four ignore it there as here. "gust" is a deterministic discrete
gust per axis (RotorPy's only gusts, its Dryden winds, filter random noise).

Each wind is a function of t returning (wind_x, wind_y, wind_z).
"""

from math import cos, floor, pi, sin

KINDS = ("none", "constant", "sinusoid", "ladder", "gust")
#: "1-cosine": up and back down within the gust's length; "MIL-F-8785C": up over the
#: length, then held (MIL-F-8785C 3.7.3's discrete gust, d_m/V the length in time)
GUST_SHAPES = ("1-cosine", "MIL-F-8785C")
AXES = "xyz"


def no_wind():
    """RotorPy's NoWind: 0 on every axis."""
    return constant((0.0, 0.0, 0.0))


def constant(wind):
    """RotorPy's ConstantWind(wx, wy, wz)."""
    values = tuple(float(w) for w in wind)
    return lambda t: values


def sinusoid(amplitudes, frequencies, phases):
    """RotorPy's SinusoidWind: A sin(2 pi f (t + p)) per axis, f in Hz and the phase
    p in seconds (RotorPy's), in RotorPy's order of operations."""
    axes = tuple(zip(amplitudes, frequencies, phases))

    def values(t):
        return tuple(a * sin(2 * pi * f * (t + p)) for a, f, p in axes)
    return values


def linspace(low, high, n):
    """numpy.linspace(low, high, n) as numpy 2 computes it (k step + low, the last
    value high itself), so that the levels are RotorPy's to the bit."""
    if n == 1:
        return (float(low),)
    delta = high - low
    step = delta / (n - 1)
    if step == 0:       # numpy's branch for a zero step: (k / div) delta + low
        return tuple(k / (n - 1) * delta + low for k in range(n - 1)) + (float(high),)
    return tuple(k * step + low for k in range(n - 1)) + (float(high),)


def switches(elapsed, duration):
    """How many times a ladder of step ``duration`` has stepped ``elapsed`` seconds
    after its start: the largest k >= 0 with elapsed >= k duration (compared as
    RotorPy compares, a difference of times against the duration; the floor is
    corrected by one where the division rounds across an integer)."""
    if not elapsed >= duration:
        return 0
    k = floor(elapsed / duration)
    if elapsed >= (k + 1) * duration:
        return k + 1
    if elapsed < k * duration:
        return k - 1
    return k


def ladder_axis(low, high, steps, duration, start, sequence=()):
    """One axis of RotorPy's LadderWind(min, max, duration, Nstep): levels
    linspace(low, high, steps); level sequence[0] from ``start`` (RotorPy: the time of
    its first update), the next one each ``duration`` seconds, cyclically. An empty
    ``sequence`` is RotorPy's random_flag=False order, 0, 1, .., steps - 1; another
    replays a random_flag=True run whose drawn levels are known."""
    levels = linspace(low, high, steps)
    order = tuple(sequence) or tuple(range(steps))
    return lambda t: levels[order[switches(t - start, duration) % len(order)]]


def ladder(axes, start):
    """RotorPy's LadderWind on three axes: ``axes`` holds (low, high, steps, duration,
    sequence) per axis."""
    functions = tuple(ladder_axis(low, high, n, d, start, seq)
                      for low, high, n, d, seq in axes)
    return lambda t: tuple(f(t) for f in functions)


def gust_axis(onset, length, amplitude, shape):
    """A discrete gust from ``onset`` on, tau = t - onset:

        "1-cosine":     (A/2) (1 - cos(2 pi tau / T)) for 0 <= tau <= T, else 0
        "MIL-F-8785C":  (A/2) (1 - cos(pi tau / T))   for 0 <= tau <= T, A after,
                        0 before
    """
    held = shape == "MIL-F-8785C"
    omega = (pi if held else 2 * pi) / length

    def value(t):
        tau = t - onset
        if tau <= 0.0:
            return 0.0
        if tau >= length:
            return amplitude if held else 0.0
        return 0.5 * amplitude * (1.0 - cos(omega * tau))
    return value


def gust(axes, shape):
    """A gust per axis: ``axes`` holds (onset, length, amplitude) per axis."""
    functions = tuple(gust_axis(onset, length, a, shape) for onset, length, a in axes)
    return lambda t: tuple(f(t) for f in functions)


def parse_sequence(text, name, steps):
    """The level indices of a "i j k ..." String (0-based, spaces or commas), or ()
    for an empty one; raises ValueError naming ``name`` and what is wrong."""
    words = text.replace(",", " ").split()
    try:
        indices = tuple(int(w) for w in words)
    except ValueError:
        raise ValueError(f"{name}={text!r} must be level indices (integers) separated "
                         "by spaces or commas") from None
    bad = [i for i in indices if not 0 <= i < steps]
    if bad:
        raise ValueError(f"{name}={text!r}: level {bad[0]} is not in 0..{steps - 1} "
                         f"(ladder_steps_{name[-1]}={steps})")
    return indices


def ladder_problems(axis, low, high, steps, duration):
    """Why one axis of a ladder cannot run, as RotorPy's LadderWind refuses it (its
    checks, its words) and a duration that must be positive for a function of time."""
    problems = []
    if steps < 1:
        problems.append(f"ladder_steps_{axis}={steps} must be at least 1 (RotorPy: "
                        "the number of steps must be greater than or equal to 1)")
    if high - low < 0:
        problems.append(f"ladder_max_{axis}={high!r} must not be below ladder_min_"
                        f"{axis}={low!r} (RotorPy: the max value must be greater than "
                        "the min value)")
    if not duration > 0:
        problems.append(f"ladder_duration_{axis}={duration!r} must be positive")
    return problems


def gust_problems(axis, length):
    if not length > 0:
        return [f"gust_length_{axis}={length!r} must be positive"]
    return []

