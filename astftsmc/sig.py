"""The odd power ``sig(y)^p = |y|^p sign(y)`` used throughout the paper.

``(-x) ** (11/9)`` is nan in numpy and complex in Python: the paper's odd-over-odd
exponents mean this odd extension, so every fractional power of a signed quantity goes
through :func:`sig`.
"""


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
