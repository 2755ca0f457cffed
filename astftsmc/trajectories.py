"""Flat-output trajectories: position and its derivatives up to snap, and yaw with two
derivatives, as RotorPy's trajectories give them (rotorpy/trajectories: hover_traj,
circular_traj, lissajous_traj, minsnap), on ``math`` only (bundled in the FMUs).

Each trajectory is a function of time returning the 18 values of :data:`OUTPUTS`'s
order: x, y, z, their first to fourth derivatives (per order, x y z), yaw, yaw',
yaw''. Yaw is constant (``yaw``) except for min-snap, whose waypoints may carry one.
"""

from math import cos, factorial, isfinite, pi, sin, sqrt

from .mixer import solve

ORDERS = (("", "_ref", "m"), ("v", "_ref", "m/s"), ("a", "_ref", "m/s2"),
          ("j", "_ref", "m/s3"), ("s", "_ref", "m/s4"))
#: the outputs, in the order of a trajectory's values
OUTPUTS = tuple(f"{p}{ax}{s}" for p, s, _ in ORDERS for ax in "xyz") + \
    ("yaw_ref", "dyaw_ref", "ddyaw_ref")


def hover(point, yaw):
    """RotorPy's HoverTraj(x0=point) with a constant yaw: every derivative 0."""
    values = tuple(point) + (0.0,) * 12 + (yaw, 0.0, 0.0)
    return lambda t: values


def step(before, after, step_time, yaw):
    """Hover at ``before`` until ``step_time``, at ``after`` from then on (RotorPy has
    no step: its HoverTraj docs suggest a hover from another start, which is this)."""
    first, second = hover(before, yaw), hover(after, yaw)
    return lambda t: second(t) if t >= step_time else first(t)


def circle(center, radius, freq, yaw):
    """RotorPy's ThreeDCircularTraj(center, radius, freq): x = cx + rx cos w_x t,
    y = cy + ry sin w_y t, z = cz + rz sin w_z t, w = 2 pi freq per axis, yaw
    constant. Each derivative is written as RotorPy writes it (a sign, r w^k, a sine
    or cosine), so the two agree to rounding, but for z's jerk: RotorPy 3.0.0 gives
    +rz w^3 cos w t, the derivative of its own acceleration -rz w^2 sin w t is
    -rz w^3 cos w t, which this gives."""
    (cx, cy, cz), (rx, ry, rz) = center, radius
    wx, wy, wz = (2 * pi * f for f in freq)

    def values(t):
        sx, cxt = sin(wx * t), cos(wx * t)
        sy, cyt = sin(wy * t), cos(wy * t)
        sz, czt = sin(wz * t), cos(wz * t)
        return (cx + rx * cxt, cy + ry * sy, cz + rz * sz,
                -rx * wx * sx, ry * wy * cyt, rz * wz * czt,
                -rx * wx ** 2 * cxt, -ry * wy ** 2 * sy, -rz * wz ** 2 * sz,
                rx * wx ** 3 * sx, -ry * wy ** 3 * cyt, -rz * wz ** 3 * czt,
                rx * wx ** 4 * cxt, ry * wy ** 4 * sy, rz * wz ** 4 * sz,
                yaw, 0.0, 0.0)
    return values


def lissajous(A, B, a, b, delta, x_offset, y_offset, height, yaw):
    """RotorPy's TwoDLissajous: x = x_offset + A sin(a t + delta), y = y_offset +
    B sin(b t), z = height, yaw constant."""
    def values(t):
        sx, cx = sin(a * t + delta), cos(a * t + delta)
        sy, cy = sin(b * t), cos(b * t)
        return (x_offset + A * sx, y_offset + B * sy, height,
                a * A * cx, b * B * cy, 0.0,
                -a ** 2 * A * sx, -b ** 2 * B * sy, 0.0,
                -a ** 3 * A * cx, -b ** 3 * B * cy, 0.0,
                a ** 4 * A * sx, b ** 4 * B * sy, 0.0,
                yaw, 0.0, 0.0)
    return values


# -- minimum snap through waypoints ----------------------------------------------------

#: RotorPy's MinSnap drops a waypoint closer than this to the previous one (but keeps
#: its segment's duration and its yaw, which then no longer line up): refused here
MIN_SEGMENT = 0.1
DEGREE = 7


def parse_waypoints(text):
    """[(x, y, z, yaw), ...] from "x y z [yaw]; x y z [yaw]; ..." (numbers separated
    by spaces or commas, waypoints by semicolons; yaw 0 where every row has three).
    Raises ValueError saying what is wrong."""
    rows = [r.replace(",", " ").split() for r in text.split(";") if r.strip()]
    if len(rows) < 2:
        raise ValueError(f"waypoints={text!r}: at least two waypoints are needed, "
                         "as \"x y z [yaw]; x y z [yaw]; ...\"")
    widths = {len(r) for r in rows}
    if not (widths == {3} or widths == {4}):
        raise ValueError(f"waypoints={text!r}: every waypoint must have 3 numbers "
                         "(x y z) or every one 4 (x y z yaw)")
    try:
        points = [tuple(float(v) for v in r) for r in rows]
    except ValueError as e:
        raise ValueError(f"waypoints={text!r}: {e}") from None
    if not all(isfinite(v) for p in points for v in p):
        raise ValueError(f"waypoints={text!r}: every number must be finite")
    return [p if len(p) == 4 else p + (0.0,) for p in points]


def _derivative_row(k, tau, dt):
    """The row r with d^k x/dt^k (tau) = r . c for x = sum_j c_j tau^j, tau = t / dt
    (coefficients in normalized time keep the system well scaled whatever dt)."""
    return [factorial(j) / factorial(j - k) * tau ** (j - k) / dt ** k if j >= k
            else 0.0 for j in range(DEGREE + 1)]


def _snap_cost(dt):
    """H with (integral of x''''^2 dt over the segment) = c H c (normalized c)."""
    def entry(j, i):
        if j < 4 or i < 4:
            return 0.0
        return (factorial(j) / factorial(j - 4)) * (factorial(i) / factorial(i - 4)) \
            / (j + i - 7) / dt ** 7
    return [[entry(j, i) for i in range(DEGREE + 1)] for j in range(DEGREE + 1)]


def _constraints(keys, durations, v_start, v_end):
    """RotorPy's get_1d_constraints' equalities (rotorpy/trajectories/minsnap.py), as
    (row over all coefficients, value): positions at both ends of each segment,
    velocity to snap continuous inside, velocity v_start and v_end and acceleration
    and jerk 0 at the two ends."""
    m, n = len(durations), DEGREE + 1
    rows = []

    def put(pairs, value):
        row = [0.0] * (n * m)
        for seg, coeffs in pairs:
            for j, v in enumerate(coeffs):
                row[n * seg + j] += v
        rows.append((row, value))
    for i, dt in enumerate(durations):
        put([(i, _derivative_row(0, 0.0, dt))], keys[i])
        put([(i, _derivative_row(0, 1.0, dt))], keys[i + 1])
        if i < m - 1:
            for k in range(1, 5):
                put([(i, _derivative_row(k, 1.0, dt)),
                     (i + 1, [-v for v in _derivative_row(k, 0.0, durations[i + 1])])],
                    0.0)
    for k, first, last in ((1, v_start, v_end), (2, 0.0, 0.0), (3, 0.0, 0.0)):
        put([(0, _derivative_row(k, 0.0, durations[0]))], first)
        put([(m - 1, _derivative_row(k, 1.0, durations[-1]))], last)
    return rows


def _kkt_solve(durations, rows):
    """(coefficients, multipliers) of least snap under the equalities ``rows`` (each
    (row over all coefficients, value)): the KKT system [[H, E^T], [E, 0]]."""
    m, n = len(durations), DEGREE + 1
    size = n * m + len(rows)
    kkt = [[0.0] * size for _ in range(size)]
    for seg, dt in enumerate(durations):
        for j, line in enumerate(_snap_cost(dt)):
            kkt[n * seg + j][n * seg:n * seg + n] = line
    for r, (row, _) in enumerate(rows):
        kkt[n * m + r][:n * m] = row
        for c, v in enumerate(row):
            kkt[c][n * m + r] = v
    # the KKT matrix is indefinite and mixes snap costs (up to 1e5 / dt^7) with
    # constraint rows of order 1: only an exactly zero pivot means singular
    solution = solve(kkt, [0.0] * (n * m) + [v for _, v in rows], pivot_min=0.0)
    return solution[:n * m], solution[n * m:]


def _minimum_snap_1d(keys, durations, v_start, v_end, v_max):
    """Per segment, the coefficients (in tau) of the polynomial of least snap under
    RotorPy's equalities (:func:`_constraints`) and its inequalities, velocity at
    each segment's middle <= v_max: RotorPy's QP, solved by a primal active set (add
    the most violated bound as an equality; drop an active bound whose multiplier
    turns negative)."""
    n = DEGREE + 1
    equalities = _constraints(keys, durations, v_start, v_end)
    bounds = []
    for i, dt in enumerate(durations):
        row = [0.0] * (n * len(durations))
        row[n * i:n * i + n] = _derivative_row(1, 0.5, dt)
        bounds.append((row, v_max))
    active = []
    for _ in range(4 * len(bounds) + 1):     # each pass adds or drops one bound
        c, multipliers = _kkt_solve(durations, equalities + [bounds[b] for b in active])
        negative = [(mu, b) for mu, b in zip(multipliers[len(equalities):], active)
                    if mu < 0]
        if negative:
            active.remove(min(negative)[1])
            continue
        excess = [(sum(a * x for a, x in zip(row, c)) - bound, b)
                  for b, (row, bound) in enumerate(bounds) if b not in active]
        worst = max(excess, default=(0.0, None))
        if worst[0] <= 1e-12 * max(1.0, abs(v_max)):
            return [c[n * i:n * i + n] for i in range(len(durations))]
        active.append(worst[1])
    raise ValueError("the minimum-snap active set did not settle")


def _distances(waypoints):
    return [sqrt(sum((b - a) ** 2 for a, b in zip(p[:3], q[:3])))
            for p, q in zip(waypoints, waypoints[1:])]


def minsnap_problems(waypoints, v_avg):
    """Why a min-snap through these waypoints cannot be made (empty: it can)."""
    if not (isfinite(v_avg) and v_avg > 0):
        return [f"minsnap_v_avg={v_avg!r} must be positive"]
    return [f"waypoints {i + 1} and {i + 2} are {d:.3g} m apart, not more than "
            f"{MIN_SEGMENT} m (RotorPy's MinSnap drops such a waypoint but keeps its "
            "segment's duration)"
            for i, d in enumerate(_distances(waypoints)) if d <= MIN_SEGMENT]


class MinSnap:
    """RotorPy's MinSnap(points, yaw_angles, yaw_rate_max, v_max, v_avg, v_start,
    v_end): segments of duration |p_i+1 - p_i| / v_avg; x, y, z and yaw each a
    7th-degree polynomial per segment of least integrated squared snap, each axis'
    velocity at each segment's middle at most v_max (the yaw rate at most
    yaw_rate_max; RotorPy's one-sided bounds). Before the start and after the end
    the time is clipped, as RotorPy's is. RotorPy's defaults."""

    def __init__(self, waypoints, v_avg=1.0, v_max=3.0, yaw_rate_max=2 * pi,
                 v_start=(0.0, 0.0, 0.0), v_end=(0.0, 0.0, 0.0)):
        self.durations = [d / v_avg for d in _distances(waypoints)]
        self.starts = [0.0]
        for dt in self.durations:
            self.starts.append(self.starts[-1] + dt)
        axes = list(zip(*waypoints))
        self.coefficients = [_minimum_snap_1d(axes[a], self.durations, v_start[a],
                                              v_end[a], v_max) for a in range(3)]
        self.coefficients.append(_minimum_snap_1d(axes[3], self.durations, 0.0, 0.0,
                                                  yaw_rate_max))

    def __call__(self, t):
        t = min(max(t, self.starts[0]), self.starts[-1])
        i = 0      # RotorPy's segment: the first that ends at or after t
        while i < len(self.durations) - 1 and self.starts[i] + self.durations[i] < t:
            i += 1
        dt = self.durations[i]
        tau = (t - self.starts[i]) / dt
        c = self.coefficients
        return tuple(_evaluate(c[a][i], k, tau, dt) for k in range(5) for a in range(3)) \
            + tuple(_evaluate(c[3][i], k, tau, dt) for k in range(3))


# -- one flat table per trajectory, the kernels' form --------------------------------

#: the kinds, numbered in the first entry of a table (csrc/trajectories.c)
HOVER, STEP, CIRCLE, LISSAJOUS, MINSNAP = range(5)


def table(kind, *args):
    """The flat tuple of floats of a trajectory (step_kernels.trajectory_outputs):
    the kind's number, then its arguments as :func:`hover` .. :func:`lissajous` take
    them (``MINSNAP``: a :class:`MinSnap`; its segment count, start times,
    durations, then per axis x, y, z, yaw and segment the 8 coefficients)."""
    if kind == MINSNAP:
        traj, = args
        flat = [float(len(traj.durations)), *traj.starts, *traj.durations]
        flat += [v for axis in traj.coefficients for segment in axis for v in segment]
        return (float(MINSNAP), *map(float, flat))
    flat = [v for a in args for v in (a if isinstance(a, (tuple, list)) else (a,))]
    return (float(kind), *map(float, flat))


def from_table(values):
    """The trajectory function of a :func:`table`."""
    kind, rest = int(values[0]), values[1:]
    if kind == HOVER:
        return hover(rest[:3], rest[3])
    if kind == STEP:
        return step(rest[:3], rest[3:6], rest[6], rest[7])
    if kind == CIRCLE:
        return circle(rest[:3], rest[3:6], rest[6:9], rest[9])
    if kind == LISSAJOUS:
        return lissajous(*rest[:9])
    m = int(rest[0])
    traj = MinSnap.__new__(MinSnap)
    traj.starts, traj.durations = list(rest[1:m + 2]), list(rest[m + 2:2 * m + 2])
    c = rest[2 * m + 2:]
    n = DEGREE + 1
    traj.coefficients = [[list(c[n * (m * a + i):n * (m * a + i + 1)]) for i in range(m)]
                         for a in range(4)]
    return traj


def _evaluate(c, k, tau, dt):
    """d^k x/dt^k at tau, x = sum c_j tau^j (Horner)."""
    value = 0.0
    for j in range(DEGREE, k - 1, -1):
        value = value * tau + c[j] * (factorial(j) // factorial(j - k))
    return value / dt ** k
