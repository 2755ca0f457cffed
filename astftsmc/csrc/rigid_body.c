/* rigid_body.py: the plant formulated in body rates and a unit quaternion. */
#include <math.h>

#include "astftsmc_kernels.h"

void astf_euler_from_quaternion(double q0, double q1, double q2, double q3,
                                double angles[3])
{
    /* max(-1.0, min(1.0, v)) with Python's comparisons (a nan gives 1.0) */
    double v = 2.0 * (q0 * q2 - q3 * q1);
    double m = v < 1.0 ? v : 1.0;
    double s = m > -1.0 ? m : -1.0;
    angles[0] = atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2));
    angles[1] = asin(s);
    angles[2] = atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3));
}

/* _euler_map: (p, q, r) of Euler-angle rates a */
static void euler_map(double phi, double theta, double a0, double a1, double a2,
                      double out[3])
{
    double sph = sin(phi), cph = cos(phi), sth = sin(theta), cth = cos(theta);
    out[0] = a0 - sth * a2;
    out[1] = cph * a1 + sph * cth * a2;
    out[2] = -sph * a1 + cph * cth * a2;
}

void astf_euler_rates(double phi, double theta, double p, double q, double r,
                      double x2[3])
{
    double sph = sin(phi), cph = cos(phi), cth = cos(theta);
    double tth = sin(theta) / cth;
    x2[0] = p + sph * tth * q + cph * tth * r;
    x2[1] = cph * q - sph * r;
    x2[2] = (sph * q + cph * r) / cth;
}

void astf_rigid_body_rates(const double x[7], const double u[3], const double d1[3],
                           const double d2[3], double Jxx, double Jyy, double Jzz,
                           double dx[7])
{
    double q0 = x[0], q1 = x[1], q2 = x[2], q3 = x[3], p = x[4], q = x[5], r = x[6];
    double ang[3], x2[3], k[3], m[3], sph, cph, sth, cth, dphi, dth, c0, c1, c2;
    double wp, wq, wr;
    astf_euler_from_quaternion(q0, q1, q2, q3, ang);
    astf_euler_rates(ang[0], ang[1], p, q, r, x2);
    /* body-frame effect of the contract's disturbances */
    euler_map(ang[0], ang[1], d1[0], d1[1], d1[2], k);
    euler_map(ang[0], ang[1], d2[0], d2[1], d2[2], m);
    sph = sin(ang[0]);
    cph = cos(ang[0]);
    sth = sin(ang[1]);
    cth = cos(ang[1]);
    dphi = d1[0];
    dth = d1[1];
    /* (dPsi/dTheta . d1) x2 */
    c0 = -cth * dth * x2[2];
    c1 = -sph * dphi * x2[1] + (cph * cth * dphi - sph * sth * dth) * x2[2];
    c2 = -cph * dphi * x2[1] - (sph * cth * dphi + cph * sth * dth) * x2[2];
    wp = p + k[0];
    wq = q + k[1];
    wr = r + k[2];
    dx[0] = 0.5 * (-q1 * wp - q2 * wq - q3 * wr);
    dx[1] = 0.5 * (q0 * wp + q2 * wr - q3 * wq);
    dx[2] = 0.5 * (q0 * wq - q1 * wr + q3 * wp);
    dx[3] = 0.5 * (q0 * wr + q1 * wq - q2 * wp);
    dx[4] = (u[0] - (Jzz - Jyy) * q * r) / Jxx + m[0] + c0;
    dx[5] = (u[1] - (Jxx - Jzz) * r * p) / Jyy + m[1] + c1;
    dx[6] = (u[2] - (Jyy - Jxx) * p * q) / Jzz + m[2] + c2;
}

void astf_normalized(double q[4])
{
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    q[0] = q[0] / n;
    q[1] = q[1] / n;
    q[2] = q[2] / n;
    q[3] = q[3] / n;
}
