"""6-DOF multirotor dynamics in RotorPy's terms (issue 20; rotorpy/vehicles/multirotor.py
of RotorPy 3.0.0, class ``Multirotor``).

World frame z up, gravity -g e3; body frame as RotorPy's (x forward, z along the
rotors' thrust); the quaternion is RotorPy's [i, j, k, w] and rotates body vectors
into the world frame. State, RotorPy's ``_pack_state`` without its wind (here an
input, not a state):

    x (3, m, world), v (3, m/s, world), q (4: qx, qy, qz, qw), w (3, rad/s, body),
    rotor speeds (4, rad/s)

Parameters travel as one flat tuple (:data:`PARAMETERS` names its entries; the C twin
``csrc/multirotor.c`` reads the same layout). Pure Python on ``math``: the FMUs
bundle it. The fixed-step integration is ``step_kernels.multirotor_step``.
"""

from math import sqrt

from .rigid_body import euler_rates
from .vehicles import RPM_PER_RAD_S, THRUST_CURVES, VEHICLES

#: The flat parameter tuple, in order: the Multirotor FMU's parameters of the same
#: names (rotor i at (rotor_x_i, rotor_y_i, 0) m with spin direction
#: rotor_direction_i; thrust_curve 0 quadratic, 1 rpm polynomial; aero 1 or 0).
PARAMETERS = (("mass", "g", "Ixx", "Iyy", "Izz")
              + tuple(f"rotor_{a}_{i}" for i in range(1, 5) for a in "xy")
              + tuple(f"rotor_direction_{i}" for i in range(1, 5))
              + ("thrust_curve", "k_eta", "k_m")
              + tuple(f"rpm2thrust_{k}" for k in range(3))
              + tuple(f"rpm2torque_{k}" for k in range(3))
              + ("tau_m", "rotor_speed_min", "rotor_speed_max", "c_Dx", "c_Dy", "c_Dz",
                 "k_d", "k_z", "k_h", "k_flap", "aero"))
P = {name: i for i, name in enumerate(PARAMETERS)}
N_PARAMETERS = len(PARAMETERS)         # 37
# where the equations read the tuple (csrc/multirotor.c's MR_* enum)
_XY, _DIRECTION, _CURVE = P["rotor_x_1"], P["rotor_direction_1"], P["thrust_curve"]
_K_ETA, _K_M, _THRUST, _TORQUE = P["k_eta"], P["k_m"], P["rpm2thrust_0"], P["rpm2torque_0"]
_AERO, _C_D, _K_D, _TAU = P["aero"], P["c_Dx"], P["k_d"], P["tau_m"]
N_STATES = 17
#: RotorPy's gravity (Multirotor.__init__: self.g = 9.81)
GRAVITY = 9.81


def vehicle_values(name):
    """The Multirotor FMU's parameter values (by :data:`PARAMETERS` name, thrust_curve
    as its string, aero as a bool) of the set ``astftsmc.vehicles.VEHICLES[name]``;
    g and aero are RotorPy's defaults (9.81, True)."""
    v = VEHICLES[name]
    out = {"mass": v["mass"], "g": GRAVITY, "Ixx": v["Ixx"], "Iyy": v["Iyy"],
           "Izz": v["Izz"], "thrust_curve": v["thrust_curve"], "aero": True}
    for i, ((x, y), d) in enumerate(zip(v["rotor_pos"], v["rotor_directions"]), 1):
        out.update({f"rotor_x_{i}": x, f"rotor_y_{i}": y, f"rotor_direction_{i}": d})
    for k in range(3):
        out[f"rpm2thrust_{k}"] = v["rpm2thrust"][k]
        out[f"rpm2torque_{k}"] = v["rpm2torque"][k]
    for key in ("k_eta", "k_m", "tau_m", "rotor_speed_min", "rotor_speed_max", "c_Dx",
                "c_Dy", "c_Dz", "k_d", "k_z", "k_h", "k_flap"):
        out[key] = v[key]
    return out


def parameter_vector(values):
    """The flat tuple of floats of a dict of :data:`PARAMETERS` values."""
    def number(name):
        value = values[name]
        if name == "thrust_curve":
            return float(THRUST_CURVES.index(value))
        if name == "aero":
            return 1.0 if value else 0.0
        return float(value)
    return tuple(number(name) for name in PARAMETERS)


def rotation_matrix(qx, qy, qz, qw):
    """R (body to world, row-major 9-tuple) of the quaternion normalised first, as
    scipy's ``Rotation.from_quat(q).as_matrix()`` that RotorPy's ``_s_dot_fn`` uses."""
    n = sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    x, y, z, w = qx / n, qy / n, qz / n, qw / n
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
            2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
            2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y))


def quaternion_rate(qx, qy, qz, qw, wx, wy, wz):
    """RotorPy's ``quat_dot``: 1/2 G(q)^T w (Basile Graf's G), no norm penalty (RotorPy
    renormalises after each step instead)."""
    return (0.5 * (qw * wx - qz * wy + qy * wz), 0.5 * (qz * wx + qw * wy - qx * wz),
            0.5 * (-qy * wx + qx * wy + qw * wz), 0.5 * (-qx * wx - qy * wy - qz * wz))


def rotor_thrust_torque(speed, p):
    """Thrust (N, along body z) and drag torque magnitude (N.m) of one rotor at
    ``speed`` rad/s: RotorPy's k_eta w^2, k_m w^2 (``compute_body_wrench``) or
    drone-models' polynomials in rpm (first_principles ``rpm2thrust``, ``rpm2torque``)."""
    if p[_CURVE] == 0.0:
        s2 = speed * speed
        return p[_K_ETA] * s2, p[_K_M] * s2
    n = speed * RPM_PER_RAD_S
    i, j = _THRUST, _TORQUE
    n2 = n * n
    return (p[i] + p[i + 1] * n + p[i + 2] * n2, p[j] + p[j + 1] * n + p[j + 2] * n2)


def body_wrench(wx, wy, wz, speeds, ax, ay, az, p):
    """RotorPy's ``Multirotor.compute_body_wrench``: (force, moment) in the body frame
    of the rotors at ``speeds`` and the body airspeed (ax, ay, az) = R^T (v - wind).

    Each rotor i at r_i = (x_i, y_i, 0) sees the local airspeed v_i = a + w x r_i and
    gives its thrust T_i e3 and, with aero: translational lift k_h (v_ix^2 + v_iy^2)
    added to T_i, rotor drag (H force) -w_i diag(k_d, k_d, k_z) v_i at the hub and a
    flapping moment -k_flap w_i (v_i x e3); its moment is r_i x F_i plus its drag
    torque dir_i Q_i e3. Parasitic drag -|a| diag(c_Dx, c_Dy, c_Dz) a acts at the
    centre of mass.
    """
    aero = p[_AERO] != 0.0
    k_d, k_z, k_h, k_flap = p[_K_D:_K_D + 4]          # k_d, k_z, k_h, k_flap
    fx = fy = fz = mx = my = mz = 0.0
    for i in range(4):
        rx, ry = p[_XY + 2 * i], p[_XY + 2 * i + 1]
        speed = speeds[i]
        thrust, torque = rotor_thrust_torque(speed, p)
        hx = hy = hz = 0.0
        if aero:
            lx, ly, lz = ax - wz * ry, ay + wz * rx, az + (wx * ry - wy * rx)
            thrust = thrust + k_h * (lx * lx + ly * ly)
            hx, hy, hz = -speed * (k_d * lx), -speed * (k_d * ly), -speed * (k_z * lz)
            mx = mx - k_flap * speed * ly
            my = my + k_flap * speed * lx
        f = thrust + hz
        fx, fy, fz = fx + hx, fy + hy, fz + f
        mx = mx + ry * f
        my = my - rx * f
        mz = mz + (rx * hy - ry * hx) + p[_DIRECTION + i] * torque
    if aero:
        norm = sqrt(ax * ax + ay * ay + az * az)
        fx = fx - norm * (p[_C_D] * ax)
        fy = fy - norm * (p[_C_D + 1] * ay)
        fz = fz - norm * (p[_C_D + 2] * az)
    return (fx, fy, fz), (mx, my, mz)


def multirotor_rates(s, cmd, wind, d2, p):
    """RotorPy's ``Multirotor._s_dot_fn`` (without its zero wind derivative) of the
    state ``s`` (module docstring) with the rotor speed commands ``cmd`` (rad/s, as
    given: the step clips them), the world wind, and the matched disturbance d2
    (rad/s2) added to the body angular acceleration:

        x' = v,  m v' = -m g e3 + R F,  q' = 1/2 G(q)^T w,
        w' = J^-1 (M - w x J w) + d2,   w_i' = (cmd_i - w_i) / tau_m.
    """
    vx, vy, vz = s[3], s[4], s[5]
    qx, qy, qz, qw = s[6], s[7], s[8], s[9]
    wx, wy, wz = s[10], s[11], s[12]
    r = rotation_matrix(qx, qy, qz, qw)
    rx, ry, rz = vx - wind[0], vy - wind[1], vz - wind[2]
    ax = r[0] * rx + r[3] * ry + r[6] * rz
    ay = r[1] * rx + r[4] * ry + r[7] * rz
    az = r[2] * rx + r[5] * ry + r[8] * rz
    (fx, fy, fz), (mx, my, mz) = body_wrench(wx, wy, wz, s[13:17], ax, ay, az, p)
    m, g = p[0], p[1]
    dv = ((r[0] * fx + r[1] * fy + r[2] * fz) / m,
          (r[3] * fx + r[4] * fy + r[5] * fz) / m,
          (-(m * g) + (r[6] * fx + r[7] * fy + r[8] * fz)) / m)
    Ixx, Iyy, Izz = p[2], p[3], p[4]
    hx, hy, hz = Ixx * wx, Iyy * wy, Izz * wz
    dw = ((mx - (wy * hz - wz * hy)) / Ixx + d2[0],
          (my - (wz * hx - wx * hz)) / Iyy + d2[1],
          (mz - (wx * hy - wy * hx)) / Izz + d2[2])
    rate = 1.0 / p[_TAU]
    return ((vx, vy, vz) + dv + quaternion_rate(qx, qy, qz, qw, wx, wy, wz) + dw
            + tuple(rate * (c - w) for c, w in zip(cmd, s[13:17])))


def clipped(value, low, high):
    """numpy.clip of one value (max, then min; a NaN stays NaN)."""
    value = low if low > value else value
    return high if high < value else value


def multirotor_outputs(s, angles):
    """The Multirotor FMU's 23 outputs: x .. vz, the unwrapped Z-Y-X ``angles`` of the
    state's quaternion, their rates (the inverse kinematic map of the body rates),
    p, q, r, qx .. qw, the rotor speeds."""
    return (tuple(s[:6]) + tuple(angles) + euler_rates(angles[0], angles[1], *s[10:13])
            + tuple(s[10:13]) + tuple(s[6:10]) + tuple(s[13:17]))
