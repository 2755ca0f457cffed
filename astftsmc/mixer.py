"""The mixer: collective thrust and body torques to rotor speeds, with a priority rule
when the rotors saturate (docs/vehicle_gnc.md, "Mixer priority"). Pure Python on
``math`` (bundled in the FMUs).

Rotor i sits at (x_i, y_i) in the body frame (RotorPy's: x forward, y left, z up),
pushes k_eta w_i^2 along body z and turns the body about z with d_i k_m w_i^2
(d_i = +1 or -1, RotorPy's ``rotor_directions``). With s_i = w_i^2 the wrench is
linear, as in RotorPy's ``Multirotor.f_to_TM`` scaled by k_eta:

    T     = sum k_eta s_i
    tau_x = sum  y_i k_eta s_i
    tau_y = sum -x_i k_eta s_i
    tau_z = sum  d_i k_m   s_i

so s = A^-1 (T, tau_x, tau_y, tau_z). With s_i limited to [w_min^2, w_max^2] the
command is met in the order roll and pitch, then yaw, then collective thrust: roll and
pitch are scaled down together only if no thrust at all would fit them; then the
largest fraction of yaw that fits with some thrust; then the thrust nearest the
command among those that fit (each step is exact: :func:`allocate`).
"""

from math import isfinite, sqrt

#: a pivot below this times the largest entry: the allocation matrix is singular (the
#: geometry gives no independent torques)
PIVOT_MIN = 1e-12
#: commands are clipped to +-_BIG: 1e100 N or N.m is beyond any rotor, and the
#: products with A^-1 and the bounds' differences then stay finite
_BIG = 1e100


def solve(matrix, rhs, pivot_min=PIVOT_MIN):
    """x with matrix x = rhs, by Gaussian elimination with partial pivoting (lists of
    floats; the one dense solver of the bundled core). Raises ValueError if a pivot
    is not above ``pivot_min`` times the largest entry."""
    n = len(rhs)
    a = [list(map(float, row)) + [float(b)] for row, b in zip(matrix, rhs)]
    scale = max((abs(v) for row in a for v in row[:n]), default=0.0) or 1.0
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(a[r][col]))
        if abs(a[pivot][col]) <= pivot_min * scale:
            raise ValueError(f"singular matrix (column {col})")
        a[col], a[pivot] = a[pivot], a[col]
        p = a[col]
        for r in range(col + 1, n):
            f = a[r][col] / p[col]
            if f:
                row = a[r]
                for c in range(col, n + 1):
                    row[c] -= f * p[c]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        x[r] = (a[r][n] - sum(a[r][c] * x[c] for c in range(r + 1, n))) / a[r][r]
    return x


def wrench_matrix(rotor_x, rotor_y, directions, k_eta, k_m):
    """A: (T, tau_x, tau_y, tau_z) = A s for squared rotor speeds s."""
    return [[k_eta] * len(rotor_x),
            [k_eta * y for y in rotor_y],
            [-k_eta * x for x in rotor_x],
            [k_m * d for d in directions]]


def inverse_columns(matrix):
    """The columns of matrix^-1: s per unit of T, tau_x, tau_y, tau_z."""
    n = len(matrix)
    return [solve(matrix, [1.0 if i == k else 0.0 for i in range(n)]) for k in range(n)]


def problems(rotor_x, rotor_y, directions, k_eta, k_m, speed_min, speed_max):
    """Why these constants cannot make a mixer (empty: they can)."""
    out = []
    for name, value in (("k_eta", k_eta), ("k_m", k_m)):
        if not (isfinite(value) and value > 0):
            out.append(f"{name}={value!r} must be positive")
    if not (isfinite(speed_min) and speed_min >= 0):
        out.append(f"rotor_speed_min={speed_min!r} must be >= 0")
    if not (isfinite(speed_max) and speed_max > speed_min):
        out.append(f"rotor_speed_max={speed_max!r} must be > rotor_speed_min")
    for i, d in enumerate(directions, 1):
        if d not in (1, -1):
            out.append(f"rotor_direction_{i}={d!r} must be 1 or -1")
    if not all(isfinite(v) for v in (*rotor_x, *rotor_y)):
        out.append("rotor positions must be finite")
    if out:
        return out
    try:
        columns = inverse_columns(wrench_matrix(rotor_x, rotor_y, directions, k_eta, k_m))
    except ValueError:
        return ["the rotor positions and directions give no independent thrust, roll, "
                "pitch and yaw (the allocation matrix is singular)"]
    if not all(c > 0 for c in columns[0]):
        out.append("pure collective thrust must speed up every rotor (A^-1's thrust "
                   f"column is {columns[0]}): the priority rule needs it")
    return out


class Mixer:
    """The allocation of one vehicle, fixed at construction (:func:`problems` first)."""

    def __init__(self, rotor_x, rotor_y, directions, k_eta, k_m, speed_min, speed_max):
        self.columns = inverse_columns(wrench_matrix(rotor_x, rotor_y, directions,
                                                     k_eta, k_m))
        self.low, self.high = speed_min ** 2, speed_max ** 2

    def allocate(self, thrust, u_phi, u_theta, u_psi):
        """(rotor speeds, saturation, (T, tau_x, tau_y, tau_z) delivered).

        saturation is 0 when the command fits the limits as given, else the largest
        relative shortfall of the three priorities: 1 - the fraction of roll/pitch
        kept, 1 - the fraction of yaw kept, |T - T delivered| / |T| (1 if T = 0), at
        most 1. A NaN in the command counts as 0 and an infinite or huge value as
        +-1e100 (far beyond any rotor), so that no sum overflows: never NaN.
        Both report saturation 1."""
        bt, bx, by, bz = self.columns
        command = (thrust, u_phi, u_theta, u_psi)
        thrust, u_phi, u_theta, u_psi = (0.0 if v != v else min(max(v, -_BIG), _BIG)
                                         for v in command)
        rp = [u_phi * x + u_theta * y for x, y in zip(bx, by)]
        yaw = [u_psi * z for z in bz]
        k_rp = self._largest_fraction([0.0] * len(bt), rp)
        rp = [k_rp * v for v in rp]
        k_yaw = self._largest_fraction(rp, yaw)
        base = [a + k_yaw * b for a, b in zip(rp, yaw)]
        t_low, t_high = self._thrust_range(base)
        t = min(max(thrust, t_low), t_high)
        s = [min(max(b + t * c, self.low), self.high) for b, c in zip(base, bt)]
        shortfall = max(1.0 - k_rp, 1.0 - k_yaw,
                        abs(thrust - t) / abs(thrust) if thrust else float(t != 0.0))
        if (thrust, u_phi, u_theta, u_psi) != command:
            shortfall = 1.0
        delivered = (t, k_rp * u_phi, k_rp * u_theta, k_yaw * u_psi)
        return [sqrt(v) for v in s], min(shortfall, 1.0), delivered

    def _thrust_range(self, base):
        """[T_low, T_high]: the thrusts T with low <= base_i + T bt_i <= high for
        every rotor (bt_i > 0); empty (T_low > T_high) if none."""
        bt = self.columns[0]
        return (max((self.low - b) / c for b, c in zip(base, bt)),
                min((self.high - b) / c for b, c in zip(base, bt)))

    def _largest_fraction(self, base, extra):
        """The largest k in [0, 1] for which some thrust fits base + k extra. The
        bounds on T are L_i(k) = (low - base_i - k extra_i) / bt_i and U_j(k) = (high
        - base_j - k extra_j) / bt_j, linear in k; some T fits iff L_i(k) <= U_j(k)
        for every pair, and each pair bounds k once its slope is positive. ``base``
        fits (k = 0), so the answer is exact up to rounding."""
        bt = self.columns[0]
        k = 1.0
        for b_i, e_i, c_i in zip(base, extra, bt):
            for b_j, e_j, c_j in zip(base, extra, bt):
                gap = (self.high - b_j) / c_j - (self.low - b_i) / c_i   # U_j - L_i at 0
                slope = e_j / c_j - e_i / c_i                            # d(L_i - U_j)/dk
                if slope > 0 and gap < k * slope:
                    k = max(gap, 0.0) / slope
        return k
