"""Finite-time disturbance observer, paper eq. 6 with n = 2 (spec section 2).

One axis at a time. Channel 1 (states z10, z11, z12) estimates the mismatched
disturbance d1 entering x1' = x2 + d1; channel 2 (z20, z21) estimates the matched d2
entering x2' = f + g U + d2. The estimates are d1_hat = z11, d/dt d1_hat = v11 (which
is z11') and d2_hat = z21.
"""

from .sig import sig, sig_sqrt, sign


def mismatched_observer_rates(z10, z11, z12, x1, x2, l10, l11, l12, L1):
    """(z10', z11', z12') of channel 1; z11' = v11 is also d/dt d1_hat.

    v10 = -l10 L1^(1/3) sig(z10 - x1)^(2/3) + z11,   z10' = v10 + x2
    v11 = -l11 L1^(1/2) sig(z11 - v10)^(1/2) + z12,  z11' = v11
    z12' = -l12 L1 sign(z12 - v11)
    """
    v10 = -l10 * L1 ** (1.0 / 3.0) * sig(z10 - x1, 2.0 / 3.0) + z11
    v11 = -l11 * L1 ** 0.5 * sig_sqrt(z11 - v10) + z12
    return v10 + x2, v11, -l12 * L1 * sign(z12 - v11)


def matched_observer_rates(z20, z21, x2, nominal_acceleration, l20, l21, L2):
    """(z20', z21') of channel 2, given the model's f(x) + g(x) U for this axis.

    v20 = -l20 L2^(1/2) sig(z20 - x2)^(1/2) + z21,   z20' = v20 + f + g U
    z21' = -l21 L2 sign(z21 - v20)
    """
    v20 = -l20 * L2 ** 0.5 * sig_sqrt(z20 - x2) + z21
    return v20 + nominal_acceleration, -l21 * L2 * sign(z21 - v20)
