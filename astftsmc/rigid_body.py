"""An attitude plant formulated independently of the Euler-angle model: a rigid body
with body rates w and a unit quaternion q (scalar first), Euler's equations

    J w' = U - w x (J w),        q' = 1/2 q (x) (0, w_eff),

with its outputs converted to the port contract's Z-Y-X Euler angles and rates.
It exists to show that a plant from elsewhere drops in.

The contract defines the disturbances in Euler-angle coordinates (x1' = x2 + d1,
x2' = f + g U + d2, with w = Psi(Theta) x2 and Psidot taken along x2, spec section
1). In body terms that is w_eff = w + Psi d1 for the kinematics and an extra
w' = Psi d2 + (dPsi/dTheta . d1) x2, so both plants obey the same equations while
sharing no code but this mapping.
"""

from math import asin, atan2, cos, sin, sqrt


def quaternion_from_euler(phi, theta, psi):
    """Z-Y-X (yaw, pitch, roll) Euler angles to a unit quaternion (w, x, y, z)."""
    cr, sr = cos(phi / 2), sin(phi / 2)
    cp, sp = cos(theta / 2), sin(theta / 2)
    cy, sy = cos(psi / 2), sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def euler_from_quaternion(q0, q1, q2, q3):
    """Unit quaternion to Z-Y-X Euler angles (phi, theta, psi), each in (-pi, pi]."""
    s = max(-1.0, min(1.0, 2.0 * (q0 * q2 - q3 * q1)))
    return (atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2)), asin(s),
            atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3)))


def _euler_map(phi, theta, a0, a1, a2):
    """(p, q, r) of Euler-angle rates a: the Z-Y-X kinematic map applied to a."""
    sph, cph, sth, cth = sin(phi), cos(phi), sin(theta), cos(theta)
    return (a0 - sth * a2, cph * a1 + sph * cth * a2, -sph * a1 + cph * cth * a2)


def euler_rates(phi, theta, p, q, r):
    """Euler-angle rates of body rates (inverse of the kinematic map)."""
    sph, cph, cth = sin(phi), cos(phi), cos(theta)
    tth = sin(theta) / cth
    return (p + sph * tth * q + cph * tth * r, cph * q - sph * r, (sph * q + cph * r) / cth)


def rigid_body_rates(q0, q1, q2, q3, p, q, r, u0, u1, u2, d1, d2, Jxx, Jyy, Jzz):
    """(q', w') of the disturbed rigid body; d1, d2 as the port contract defines them."""
    phi, theta, _ = euler_from_quaternion(q0, q1, q2, q3)
    x2 = euler_rates(phi, theta, p, q, r)
    # body-frame effect of the contract's disturbances (module docstring)
    k0, k1, k2 = _euler_map(phi, theta, *d1)
    m0, m1, m2 = _euler_map(phi, theta, *d2)
    sph, cph, sth, cth = sin(phi), cos(phi), sin(theta), cos(theta)
    dphi, dth = d1[0], d1[1]
    # (dPsi/dTheta . d1) x2, with Psi = [[1,0,-s th],[0,c ph, s ph c th],[0,-s ph, c ph c th]]
    c0 = -cth * dth * x2[2]
    c1 = -sph * dphi * x2[1] + (cph * cth * dphi - sph * sth * dth) * x2[2]
    c2 = -cph * dphi * x2[1] - (sph * cth * dphi + cph * sth * dth) * x2[2]
    wp, wq, wr = p + k0, q + k1, r + k2
    dq = (0.5 * (-q1 * wp - q2 * wq - q3 * wr), 0.5 * (q0 * wp + q2 * wr - q3 * wq),
          0.5 * (q0 * wq - q1 * wr + q3 * wp), 0.5 * (q0 * wr + q1 * wq - q2 * wp))
    dw = ((u0 - (Jzz - Jyy) * q * r) / Jxx + m0 + c0,
          (u1 - (Jxx - Jzz) * r * p) / Jyy + m1 + c1,
          (u2 - (Jyy - Jxx) * p * q) / Jzz + m2 + c2)
    return dq + dw


def normalized(q0, q1, q2, q3):
    n = sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    return q0 / n, q1 / n, q2 / n, q3 / n
