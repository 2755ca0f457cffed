"""The mixer: collective thrust and body torques to rotor speeds, with a priority rule
when the rotors saturate (docs/vehicle.md, "Mixer priority"). Pure Python on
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

drone-models' "rpm_polynomial" curve (T_i = a + b n_i + c n_i^2, Q_i = a' + b' n_i +
c' n_i^2, n in rpm; astftsmc.vehicles) is not linear in any one function of the
speed. There the allocation's variable is the rotor thrust f_i = T_i itself, limited
to [T(w_min), T(w_max)] (T is increasing on [w_min, w_max]: :func:`problems` checks
it), with the yaw row d_i kappa f_i for the priority rule, kappa the torque curve's
chord (Q(w_max) - Q(w_min)) / (T(w_max) - T(w_min)) (exact at both limits when the
directions sum to 0, as on every set; cf2x_L250: within 1.2 % of the torque range in
between); then the yaw moment is solved exactly along A^-1's yaw column (which
leaves thrust, roll and pitch unchanged) by Newton's method on the true torque
polynomial, and each f_i gives its speed by the thrust polynomial's larger root.
"""

from math import isfinite, sqrt

from .vehicles import RPM_PER_RAD_S, rotor_speed_for_thrust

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


#: the Mixer FMU's vehicle constants, named as the Multirotor's parameters
#: (astftsmc.multirotor.PARAMETERS)
PARAMETERS = (tuple(f"rotor_{a}_{i}" for a in "xy" for i in range(1, 5))
              + tuple(f"rotor_direction_{i}" for i in range(1, 5))
              + ("thrust_curve", "k_eta", "k_m")
              + tuple(f"rpm2{q}_{k}" for q in ("thrust", "torque") for k in range(3))
              + ("rotor_speed_min", "rotor_speed_max"))
#: the length of :meth:`Mixer.table` (csrc/mixer.c's ASTF_MIXER_TABLE)
TABLE = 31
#: Newton on the yaw moment of a polynomial curve stops when the yaw error is within
#: this much of the sum of the rotors' |torques| (their rounding), or after
#: NEWTON_ITERATIONS (a saturated command whose clipped rotors do not move). Measured
#: over 3000 fitting cf2x_L250 commands: 2 or 3 Newton steps
NEWTON_TOLERANCE = 1e-15
NEWTON_ITERATIONS = 12


def arguments(values):
    """The positional arguments of :func:`problems` and :class:`Mixer` from a dict of
    :data:`PARAMETERS` values (the Multirotor's vehicle values fit)."""
    def column(name):
        return [values[f"{name}_{i}"] for i in range(1, 5)]
    polynomials = ()
    if values["thrust_curve"] == "rpm_polynomial":
        polynomials = (tuple(values[f"rpm2thrust_{k}"] for k in range(3)),
                       tuple(values[f"rpm2torque_{k}"] for k in range(3)))
    return (column("rotor_x"), column("rotor_y"), column("rotor_direction"),
            values["k_eta"], values["k_m"], values["rotor_speed_min"],
            values["rotor_speed_max"], *polynomials)


def problems(rotor_x, rotor_y, directions, k_eta, k_m, speed_min, speed_max,
             thrust=None, torque=None):
    """Why these constants cannot make a mixer (empty: they can); ``thrust`` and
    ``torque``: the rpm polynomials (a, b, c) of the rpm_polynomial curve."""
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
    if thrust is not None and not out:
        out += _polynomial_problems(thrust, torque, speed_min)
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


def _polynomial_problems(thrust, torque, speed_min):
    if not all(isfinite(v) for v in (*thrust, *torque)):
        return ["the rpm2thrust and rpm2torque coefficients must be finite"]
    a, b, c = thrust
    if not (c > 0 and b + 2.0 * c * speed_min * RPM_PER_RAD_S > 0):
        return [f"rpm2thrust = {thrust!r} must increase from rotor_speed_min on "
                "(rpm2thrust_2 > 0, rpm2thrust_1 + 2 rpm2thrust_2 n_min > 0): the "
                "mixer inverts it"]
    return []


def _polynomial(coefficients, n):
    a, b, c = coefficients
    return a + b * n + c * (n * n)


class Mixer:
    """The allocation of one vehicle, fixed at construction (:func:`problems` first).
    Without polynomials the quadratic curve (variable s_i = w_i^2), with them the
    rpm_polynomial curve (variable f_i = T_i; module docstring)."""

    def __init__(self, rotor_x, rotor_y, directions, k_eta, k_m, speed_min, speed_max,
                 thrust=None, torque=None):
        self.thrust, self.torque = thrust, torque
        self.directions = [float(d) for d in directions]
        self.speed_min, self.speed_max = speed_min, speed_max
        if thrust is None:
            self.columns = inverse_columns(wrench_matrix(rotor_x, rotor_y, directions,
                                                         k_eta, k_m))
            self.low, self.high = speed_min ** 2, speed_max ** 2
        else:
            n_min, n_max = speed_min * RPM_PER_RAD_S, speed_max * RPM_PER_RAD_S
            self.low, self.high = _polynomial(thrust, n_min), _polynomial(thrust, n_max)
            # the torque curve's chord over the thrust range: with sum d_i = 0 its
            # offset cancels and the linear yaw row is exact at both limits
            chord = (_polynomial(torque, n_max) - _polynomial(torque, n_min)) \
                / (self.high - self.low)
            self.columns = inverse_columns(wrench_matrix(rotor_x, rotor_y, directions,
                                                         1.0, chord))

    def table(self):
        """The allocation as the flat tuple of :data:`TABLE` floats that the C twin
        (csrc/mixer.c) reads: A^-1's columns b_T, b_x, b_y, b_z, the variable's
        limits, the curve (0 quadratic, 1 rpm polynomial) and its polynomials (zeros
        for the quadratic), the directions, the speed limits."""
        polynomials = (self.thrust, self.torque) if self.thrust else ((0.0,) * 3,) * 2
        return tuple(float(v) for v in (
            *(c for column in self.columns for c in column), self.low, self.high,
            float(self.thrust is not None), *polynomials[0], *polynomials[1],
            *self.directions, self.speed_min, self.speed_max))

    @classmethod
    def from_table(cls, table):
        """The Mixer whose :meth:`table` is ``table``."""
        if len(table) != TABLE:
            raise ValueError(f"a mixer table has {TABLE} entries, got {len(table)}")
        mixer = cls.__new__(cls)
        mixer.columns = [list(table[4 * k:4 * k + 4]) for k in range(4)]
        mixer.low, mixer.high = table[16], table[17]
        polynomial = table[18] != 0.0
        mixer.thrust = tuple(table[19:22]) if polynomial else None
        mixer.torque = tuple(table[22:25]) if polynomial else None
        mixer.directions = list(table[25:29])
        mixer.speed_min, mixer.speed_max = table[29], table[30]
        return mixer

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
        if self.thrust is None:
            return [sqrt(v) for v in s], min(shortfall, 1.0), delivered
        return self._polynomial_speeds(s, delivered[3]), min(shortfall, 1.0), delivered

    def _speeds_of_thrusts(self, f):
        low, high = self.low, self.high
        return [min(max(rotor_speed_for_thrust(self.thrust, min(max(v, low), high)),
                        self.speed_min), self.speed_max) for v in f]

    def _polynomial_speeds(self, f, yaw):
        """The speeds of the thrusts f + lam b_z (b_z: A^-1's yaw column, which moves
        neither thrust nor roll nor pitch) whose true yaw moment is ``yaw``: Newton's
        method on lam, dQ_i/df_i = Q'(n_i) / T'(n_i); thrusts clipped to the limits."""
        bz, d = self.columns[3], self.directions
        (_, b, c), (_, b_q, c_q) = self.thrust, self.torque
        lam = 0.0
        for _ in range(NEWTON_ITERATIONS):
            speeds = self._speeds_of_thrusts([v + lam * z for v, z in zip(f, bz)])
            rpm = [w * RPM_PER_RAD_S for w in speeds]
            torques = [d_i * _polynomial(self.torque, n) for d_i, n in zip(d, rpm)]
            error = sum(torques) - yaw
            if abs(error) <= NEWTON_TOLERANCE * sum(abs(v) for v in torques):
                break
            slope = sum(d_i * z * (b_q + 2.0 * c_q * n) / (b + 2.0 * c * n)
                        for d_i, z, n in zip(d, bz, rpm))
            if not slope > 0.0:
                break
            lam = lam - error / slope
        return self._speeds_of_thrusts([v + lam * z for v, z in zip(f, bz)])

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
