"""Reference and disturbance signals as pure functions of time.

The attitude reference is analytic (value, first and second derivative); the
disturbance profile covers the paper's three disturbance cases and the port contract's
list (constant, sine/cosine, piecewise-constant amplitude schedule, step, band-limited
noise with a seed). Being functions of t alone, both are exact at any communication
step a host chooses.
"""

from math import cos, floor, log, pi, sin, sqrt
from typing import NamedTuple


class Harmonic(NamedTuple):
    """x(t) = offset + amplitude sin(omega t + phase); phase = pi/2 gives a cosine."""
    offset: float = 0.0
    amplitude: float = 0.0
    omega: float = 1.0
    phase: float = 0.0


def harmonic(t, h: Harmonic):
    """(x, x', x'') of a harmonic reference, computed analytically."""
    arg = h.omega * t + h.phase
    s, c = sin(arg), cos(arg)
    return (h.offset + h.amplitude * s,
            h.amplitude * h.omega * c,
            -h.amplitude * h.omega * h.omega * s)


#: How many breakpoints an amplitude schedule may have.
SCHEDULE_POINTS = 4


class DisturbanceProfile(NamedTuple):
    """One disturbance signal:

        d(t) = offset + step_height [t >= step_time]
               + A(t) sin(omega t + phase) + noise_std n(t)

    A(t) is ``amplitude`` before the first breakpoint, then ``schedule[k][1]`` from
    ``schedule[k][0]`` on (breakpoints in increasing time). n(t) is band-limited noise
    of unit variance at its knots (:func:`band_limited_noise`).
    """
    offset: float = 0.0
    amplitude: float = 0.0
    omega: float = 1.0
    phase: float = 0.0
    step_time: float = 0.0
    step_height: float = 0.0
    schedule: tuple = ()
    noise_std: float = 0.0
    noise_sample_time: float = 0.01
    noise_seed: int = 1


def scheduled_amplitude(t, amplitude, schedule):
    """A(t): the last breakpoint reached wins."""
    for t_k, a_k in schedule:
        if t >= t_k:
            amplitude = a_k
        else:
            break
    return amplitude


_MASK64 = (1 << 64) - 1


def _splitmix64(x):
    """SplitMix64 finaliser: a counter-based hash, so noise at t needs no history."""
    x = (x + 0x9E3779B97F4A7C15) & _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)


def gaussian_knot(seed, k):
    """Standard normal sample number k of stream ``seed`` (Box-Muller on two hashes)."""
    base = ((seed & 0xFFFFFFFF) << 33) ^ ((2 * k) & _MASK64)
    u1 = ((_splitmix64(base) >> 11) + 1) * (1.0 / 9007199254740992.0)   # (0, 1]
    u2 = (_splitmix64(base ^ 1) >> 11) * (1.0 / 9007199254740992.0)     # [0, 1)
    return sqrt(-2.0 * log(u1)) * cos(2.0 * pi * u2)


def band_limited_noise(t, sample_time, seed):
    """Unit-variance white samples every ``sample_time`` s, linearly interpolated.

    Reproducible from (seed, t) alone on every platform and at any host step; its
    power lies mostly below 1/(2 sample_time) Hz.
    """
    x = t / sample_time
    k = floor(x)
    frac = x - k
    return (1.0 - frac) * gaussian_knot(seed, k) + frac * gaussian_knot(seed, k + 1)


def disturbance(t, p: DisturbanceProfile):
    """d(t) of one profile."""
    value = p.offset
    if p.step_height != 0.0 and t >= p.step_time:
        value += p.step_height
    amplitude = scheduled_amplitude(t, p.amplitude, p.schedule)
    if amplitude != 0.0:
        value += amplitude * sin(p.omega * t + p.phase)
    if p.noise_std != 0.0:
        value += p.noise_std * band_limited_noise(t, p.noise_sample_time, p.noise_seed)
    return value
