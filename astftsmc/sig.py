"""The odd power ``sig(y)^p = |y|^p sign(y)`` used throughout the paper.

``(-x) ** (11/9)`` is nan in numpy and complex in Python: the paper's odd-over-odd
exponents mean this odd extension, so every fractional power of a signed quantity goes
through :func:`sig` or one of its cheaper forms below.

The controller evaluates 21 fractional powers per law evaluation and 40 evaluations
per communication step; a general power (libm ``pow``) costs several times a square
root, so the observer's exponent 1/2 uses ``sqrt`` and the pairs of powers of one
quantity (s^rho1 with s^(2 rho1 - 1); sig(e)^(1/a) with |e|^(1/a - 1)) come from one
power. Each form is the same function of y; its last bit may differ from ``y ** p``'s
(no form is less accurate than pow by more than 1 ulp: tests/test_equations.py). The
exponent 2/3 stays with pow: glibc's cbrt is off by up to 2 ulp, so cbrt^2 by 7.
The C twin (csrc/sig.c) computes each form with the same operations in the same order.
"""
from math import sqrt


def sign(y: float) -> float:
    """sign(y) with sign(0) = 0, as in the paper's sliding-mode laws."""
    if y > 0.0:
        return 1.0
    if y < 0.0:
        return -1.0
    return 0.0


def sig(y: float, p: float) -> float:
    """|y|^p * sign(y)."""
    if y > 0.0:
        return y ** p
    if y < 0.0:
        return -((-y) ** p)
    return 0.0


def sig_sqrt(y: float) -> float:
    """sig(y)^(1/2) = sqrt|y| sign(y)."""
    if y > 0.0:
        return sqrt(y)
    if y < 0.0:
        return -sqrt(-y)
    return 0.0


def sig_pair(y: float, p: float) -> tuple[float, float]:
    """(sig(y)^p, sig(y)^(2p - 1)) from one power, for 0 < p < 1.

    |y|^(2p-1) = |y|^p (|y|^p / |y|): the quotient is |y|^(p-1), finite for every
    y != 0, so neither factor under- nor overflows where the result does not."""
    if y > 0.0:
        t = y ** p
        return t, t * (t / y)
    if y < 0.0:
        m = -y
        t = m ** p
        return -t, -(t * (t / m))
    return 0.0, 0.0


def sig_and_slope(y: float, p: float) -> tuple[float, float]:
    """(sig(y)^p, |y|^(p - 1)) from one power, for p > 1: sig(y)^p = y |y|^(p-1)."""
    if y > 0.0:
        r = y ** (p - 1.0)
        return y * r, r
    if y < 0.0:
        r = (-y) ** (p - 1.0)
        return y * r, r
    return 0.0, 0.0
