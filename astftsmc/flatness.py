"""The position loop: PD with feedforward on position, collective thrust, and the
Z-Y-X attitude references with their first and second derivatives from differential
flatness (docs/vehicle.md, "Flatness"). Pure Python on ``math`` (bundled in the
FMUs). World frame z up; R = Rz(psi) Ry(theta) Rx(phi), body z = R e3.

Desired acceleration (e = reference - state):

    a_des = a_ref + kp e_p + kd e_v,          F = m (a_des + g e3),   T = |F|

T is the norm of F, not F projected on the measured body z as RotorPy's SE3Control
does (u1 = F . b3): the loop takes no attitude input; the two agree when the
vehicle's body z is F's direction. The references put body z along F with yaw psi:
with f = Rz(-psi) F = (f_x, f_y, f_z) (Rz(-psi) b3 = (s_theta c_phi, -s_phi,
c_theta c_phi)),

    theta = atan2(f_x, f_z),     phi = atan2(-f_y, sqrt(f_x^2 + f_z^2)).

Their derivatives need F' and F''. With jerk and snap of the reference and the
nominal closed loop (the vehicle's acceleration is a_des, so e_p' = e_v and
e_v' = -(kp e_p + kd e_v)):

    a_des'  = j_ref + kp e_v + kd e_v'
    a_des'' = s_ref + kp e_v' + kd e_v'',     e_v'' = -(kp e_v + kd e_v')

exact along any motion that follows a_des (on the reference itself: j_ref, s_ref).
"""

from math import atan2, cos, isfinite, sin, sqrt

#: RotorPy's gravity (rotorpy/controllers/quadrotor_control.py, vehicles/multirotor.py)
G = 9.81


def desired_force(mass, kp, kd, position, velocity, ref):
    """(F, F', F'') in the world frame, each a 3-tuple; ``kp``, ``kd`` per axis,
    ``ref`` the 15 flat outputs x..z, vx.., ax.., jx.., sx.. (trajectories.OUTPUTS)."""
    f, df, ddf = [], [], []
    for i in range(3):
        e_p = ref[i] - position[i]
        e_v = ref[3 + i] - velocity[i]
        de_v = -(kp[i] * e_p + kd[i] * e_v)
        dde_v = -(kp[i] * e_v + kd[i] * de_v)
        f.append(mass * (ref[6 + i] + kp[i] * e_p + kd[i] * e_v + (G if i == 2 else 0.0)))
        df.append(mass * (ref[9 + i] + kp[i] * e_v + kd[i] * de_v))
        ddf.append(mass * (ref[12 + i] + kp[i] * de_v + kd[i] * dde_v))
    return f, df, ddf


def _yaw_frame(psi, dpsi, ddpsi, F, dF, ddF):
    """(f, f', f'') for f = Rz(-psi) F. d/dt Rz(-psi) = psi' K Rz(-psi) with
    K = [[0, 1, 0], [-1, 0, 0], [0, 0, 0]], K v = (v_y, -v_x, 0)."""
    c, s = cos(psi), sin(psi)

    def rot(v):
        return (c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2])

    def k(v):
        return (v[1], -v[0], 0.0)
    f, rdf, rddf = rot(F), rot(dF), rot(ddF)
    df = tuple(dpsi * a + b for a, b in zip(k(f), rdf))
    ddf = tuple(ddpsi * a + dpsi * b + dpsi * c_ + d
                for a, b, c_, d in zip(k(f), k(df), k(rdf), rddf))
    return f, df, ddf


def tilt_angles(f, df, ddf):
    """((phi, theta), (phi', theta'), (phi'', theta'')) from f = Rz(-psi) F and its
    derivatives (quotient rule on the two atan2 above)."""
    fx, fy, fz = f
    dfx, dfy, dfz = df
    ddfx, ddfy, ddfz = ddf
    n = fx * fx + fz * fz                 # theta = atan2(fx, fz)
    num = fz * dfx - fx * dfz
    dn = 2.0 * (fx * dfx + fz * dfz)
    dtheta = num / n
    ddtheta = ((fz * ddfx - fx * ddfz) * n - num * dn) / (n * n)
    h = sqrt(n)                           # phi = atan2(-fy, h)
    dh = (fx * dfx + fz * dfz) / h
    ddh = (dfx * dfx + fx * ddfx + dfz * dfz + fz * ddfz - dh * dh) / h
    q = n + fy * fy
    num = fy * dh - h * dfy
    dq = dn + 2.0 * fy * dfy
    dphi = num / q
    ddphi = ((fy * ddh - h * ddfy) * q - num * dq) / (q * q)
    return (atan2(-fy, h), atan2(fx, fz)), (dphi, dtheta), (ddphi, ddtheta)


def references(mass, kp, kd, position, velocity, ref, yaw):
    """The PositionLoop's outputs in the order of :data:`OUTPUTS` with flatness
    derivatives: thrust, the angles, their rates, their accelerations. ``yaw`` is
    (yaw, yaw', yaw''). A thrust direction that is not upward (f_x = f_z = 0, or
    free fall) gives the angles atan2 gives and derivatives 0: never NaN."""
    F, dF, ddF = desired_force(mass, kp, kd, position, velocity, ref)
    f, df, ddf = _yaw_frame(*yaw, F, dF, ddF)
    thrust = sqrt(sum(v * v for v in F))
    if f[0] * f[0] + f[2] * f[2] > 0.0:
        angles, rates, accelerations = tilt_angles(f, df, ddf)
    else:
        angles, rates, accelerations = (atan2(-f[1], 0.0), 0.0), (0.0, 0.0), (0.0, 0.0)
    out = (thrust, *angles, yaw[0], *rates, yaw[1], *accelerations, yaw[2])
    return tuple(v if isfinite(v) else 0.0 for v in out)


OUTPUTS = ("thrust", "phi_ref", "theta_ref", "psi_ref", "dphi_ref", "dtheta_ref",
           "dpsi_ref", "ddphi_ref", "ddtheta_ref", "ddpsi_ref")


def tilt_commands(mass, kp, kd, position, velocity, ref, yaw):
    """(thrust, phi_c, theta_c) without derivatives: what the command filter takes."""
    F, _, _ = desired_force(mass, kp, kd, position, velocity, ref[:9] + (0.0,) * 6)
    f, _, _ = _yaw_frame(yaw, 0.0, 0.0, F, (0.0,) * 3, (0.0,) * 3)
    return sqrt(sum(v * v for v in F)), atan2(-f[1], sqrt(f[0] ** 2 + f[2] ** 2)), \
        atan2(f[0], f[2])


def filter_rates(x, commands, omega, zeta):
    """x' of the second-order command filter per angle, x = (a_1, a_1', a_2, a_2'):
    a'' = omega^2 (c - a) - 2 zeta omega a' (c held over the step)."""
    out = []
    for i, c in enumerate(commands):
        a, da = x[2 * i], x[2 * i + 1]
        out += [da, omega * omega * (c - a) - 2.0 * zeta * omega * da]
    return tuple(out)


def gain_problems(mass, kp, kd):
    names = ("x", "y", "z")
    out = [] if isfinite(mass) and mass > 0 else [f"mass={mass!r} must be positive"]
    for label, gains in (("kp", kp), ("kd", kd)):
        out += [f"{label}_{n}={v!r} must be finite and >= 0"
                for n, v in zip(names, gains) if not (isfinite(v) and v >= 0)]
    return out
