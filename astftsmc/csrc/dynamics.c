/* dynamics.py: the attitude plant, paper eqs. 1-5 (spec section 1). */
#include <math.h>

#include "astftsmc_kernels.h"

void astf_body_rates(double phi, double theta, double dphi, double dtheta, double dpsi,
                     double w[3])
{
    double sph = sin(phi), cph = cos(phi), sth = sin(theta), cth = cos(theta);
    w[0] = dphi - sth * dpsi;
    w[1] = cph * dtheta + sph * cth * dpsi;
    w[2] = -sph * dtheta + cph * cth * dpsi;
}

void astf_euler_matrix_rate_product(double phi, double theta, double dphi,
                                    double dtheta, double dpsi, double a[3])
{
    double sph = sin(phi), cph = cos(phi), sth = sin(theta), cth = cos(theta);
    a[0] = -cth * dtheta * dpsi;
    a[1] = -sph * dphi * dtheta + (cph * cth * dphi - sph * sth * dtheta) * dpsi;
    a[2] = -cph * dphi * dtheta - (sph * cth * dphi + cph * sth * dtheta) * dpsi;
}

void astf_coupling_torque(double phi, double theta, double dphi, double dtheta,
                          double dpsi, double Jxx, double Jyy, double Jzz, double n[3])
{
    double a[3], w[3];
    astf_euler_matrix_rate_product(phi, theta, dphi, dtheta, dpsi, a);
    astf_body_rates(phi, theta, dphi, dtheta, dpsi, w);
    /* w x (J w) for diagonal J: the gyroscopic torque of Euler's equations */
    n[0] = Jxx * a[0] + w[1] * w[2] * (Jzz - Jyy);
    n[1] = Jyy * a[1] + w[2] * w[0] * (Jxx - Jzz);
    n[2] = Jzz * a[2] + w[0] * w[1] * (Jyy - Jxx);
}

void astf_attitude_acceleration(double phi, double theta, double dphi, double dtheta,
                                double dpsi, double u_phi, double u_theta,
                                double u_psi, double Jxx, double Jyy, double Jzz,
                                double acc[3])
{
    double n[3], b0, b1, b2, sph, cph, cth, tth;
    astf_coupling_torque(phi, theta, dphi, dtheta, dpsi, Jxx, Jyy, Jzz, n);
    b0 = (u_phi - n[0]) / Jxx;
    b1 = (u_theta - n[1]) / Jyy;
    b2 = (u_psi - n[2]) / Jzz;
    sph = sin(phi);
    cph = cos(phi);
    cth = cos(theta);
    tth = sin(theta) / cth;
    acc[0] = b0 + sph * tth * b1 + cph * tth * b2;
    acc[1] = cph * b1 - sph * b2;
    acc[2] = (sph * b1 + cph * b2) / cth;
}

void astf_torque_for_acceleration(double phi, double theta, double dphi, double dtheta,
                                  double dpsi, double a_phi, double a_theta,
                                  double a_psi, double Jxx, double Jyy, double Jzz,
                                  double u[3])
{
    double n[3], sph, cph, sth, cth;
    astf_coupling_torque(phi, theta, dphi, dtheta, dpsi, Jxx, Jyy, Jzz, n);
    sph = sin(phi);
    cph = cos(phi);
    sth = sin(theta);
    cth = cos(theta);
    u[0] = n[0] + Jxx * (a_phi - sth * a_psi);
    u[1] = n[1] + Jyy * (cph * a_theta + sph * cth * a_psi);
    u[2] = n[2] + Jzz * (-sph * a_theta + cph * cth * a_psi);
}

void astf_plant_rates(const double x[6], const double u[3], const double d1[3],
                      const double d2[3], double Jxx, double Jyy, double Jzz,
                      double dx[6])
{
    double a[3];
    astf_attitude_acceleration(x[0], x[1], x[3], x[4], x[5], u[0], u[1], u[2],
                               Jxx, Jyy, Jzz, a);
    dx[0] = x[3] + d1[0];
    dx[1] = x[4] + d1[1];
    dx[2] = x[5] + d1[2];
    dx[3] = a[0] + d2[0];
    dx[4] = a[1] + d2[1];
    dx[5] = a[2] + d2[2];
}
