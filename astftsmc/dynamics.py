"""Quadrotor attitude dynamics, paper eqs. 1-5 (spec section 1).

State ``x1 = Theta = (phi, theta, psi)`` (Z-Y-X Euler angles, rad) and ``x2`` its time
derivative (rad/s). Body rates ``w = Psi(Theta) x2`` with

    Psi = [[1, 0, -s(th)], [0, c(ph), s(ph) c(th)], [0, -s(ph), c(ph) c(th)]]

Euler's equations ``J w' + w x (J w) = U`` become ``J Psi x2' = U - N x2`` with

    N x2 = J Psidot x2 + w x (J w)

so that ``x2' = f + g U + d2`` with ``f = -(J Psi)^-1 N x2`` and ``g = (J Psi)^-1``.
J is diagonal. Every function works on scalars; Psi is singular at cos(theta) = 0.
"""

from math import cos, sin


def body_rates(phi, theta, dphi, dtheta, dpsi):
    """Body rates (p, q, r) = Psi(Theta) x2 (eq. 1)."""
    sph, cph, sth, cth = sin(phi), cos(phi), sin(theta), cos(theta)
    return (dphi - sth * dpsi,
            cph * dtheta + sph * cth * dpsi,
            -sph * dtheta + cph * cth * dpsi)


def euler_matrix_rate_product(phi, theta, dphi, dtheta, dpsi):
    """Psidot(Theta, x2) x2, with Psidot = d/dt Psi along Theta' = x2."""
    sph, cph, sth, cth = sin(phi), cos(phi), sin(theta), cos(theta)
    return (-cth * dtheta * dpsi,
            -sph * dphi * dtheta + (cph * cth * dphi - sph * sth * dtheta) * dpsi,
            -cph * dphi * dtheta - (sph * cth * dphi + cph * sth * dtheta) * dpsi)


def coupling_torque(phi, theta, dphi, dtheta, dpsi, Jxx, Jyy, Jzz):
    """N(Theta, x2) x2 = J Psidot x2 + w x (J w) (eq. 3), in N.m."""
    a0, a1, a2 = euler_matrix_rate_product(phi, theta, dphi, dtheta, dpsi)
    p, q, r = body_rates(phi, theta, dphi, dtheta, dpsi)
    # w x (J w) for diagonal J: the gyroscopic torque of Euler's equations.
    return (Jxx * a0 + q * r * (Jzz - Jyy),
            Jyy * a1 + r * p * (Jxx - Jzz),
            Jzz * a2 + p * q * (Jyy - Jxx))


def attitude_acceleration(phi, theta, dphi, dtheta, dpsi, u_phi, u_theta, u_psi,
                          Jxx, Jyy, Jzz):
    """f(x) + g(x) U = (J Psi)^-1 (U - N x2) (eqs. 3-5), in rad/s^2.

    Uses the closed-form Psi^-1 = [[1, s(ph) t(th), c(ph) t(th)], [0, c(ph), -s(ph)],
    [0, s(ph)/c(th), c(ph)/c(th)]], valid for cos(theta) != 0.
    """
    n0, n1, n2 = coupling_torque(phi, theta, dphi, dtheta, dpsi, Jxx, Jyy, Jzz)
    b0 = (u_phi - n0) / Jxx
    b1 = (u_theta - n1) / Jyy
    b2 = (u_psi - n2) / Jzz
    sph, cph, cth = sin(phi), cos(phi), cos(theta)
    tth = sin(theta) / cth
    return (b0 + sph * tth * b1 + cph * tth * b2,
            cph * b1 - sph * b2,
            (sph * b1 + cph * b2) / cth)


def torque_for_acceleration(phi, theta, dphi, dtheta, dpsi, a_phi, a_theta, a_psi,
                            Jxx, Jyy, Jzz):
    """The U with f(x) + g(x) U = a, i.e. U = N x2 + J Psi a (no inverse needed).

    This is how the control law (eq. 8) maps a commanded acceleration to torques.
    """
    n0, n1, n2 = coupling_torque(phi, theta, dphi, dtheta, dpsi, Jxx, Jyy, Jzz)
    sph, cph, sth, cth = sin(phi), cos(phi), sin(theta), cos(theta)
    return (n0 + Jxx * (a_phi - sth * a_psi),
            n1 + Jyy * (cph * a_theta + sph * cth * a_psi),
            n2 + Jzz * (-sph * a_theta + cph * cth * a_psi))


def plant_rates(phi, theta, psi, dphi, dtheta, dpsi, u_phi, u_theta, u_psi,
                d1_phi, d1_theta, d1_psi, d2_phi, d2_theta, d2_psi, Jxx, Jyy, Jzz):
    """State derivative of the disturbed plant (eq. 5).

    x1' = x2 + d1 (mismatched), x2' = f + g U + d2 (matched). ``psi`` does not enter
    the dynamics (yaw symmetry) but is part of the state signature.
    """
    a0, a1, a2 = attitude_acceleration(phi, theta, dphi, dtheta, dpsi,
                                       u_phi, u_theta, u_psi, Jxx, Jyy, Jzz)
    return (dphi + d1_phi, dtheta + d1_theta, dpsi + d1_psi,
            a0 + d2_phi, a1 + d2_theta, a2 + d2_psi)
