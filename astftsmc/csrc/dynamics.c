/* dynamics.py: the attitude plant, paper eqs. 1-5 (spec section 1). */
#include <math.h>

#include "astftsmc_kernels.h"

/* sin and cos of phi and theta, taken once per evaluation: the Python functions take
 * them in each function, but the same call on the same argument gives the same
 * double, so sharing them changes no result, only the count of calls (the kernels'
 * trigonometry is a third of the plant's time). */
typedef struct { double sph, cph, sth, cth; } trig;

static trig trig_of(double phi, double theta)
{
    trig t;
    t.sph = sin(phi);
    t.cph = cos(phi);
    t.sth = sin(theta);
    t.cth = cos(theta);
    return t;
}

static void body_rates_t(const trig *t, double dphi, double dtheta, double dpsi,
                         double w[3])
{
    w[0] = dphi - t->sth * dpsi;
    w[1] = t->cph * dtheta + t->sph * t->cth * dpsi;
    w[2] = -t->sph * dtheta + t->cph * t->cth * dpsi;
}

static void rate_product_t(const trig *t, double dphi, double dtheta, double dpsi,
                           double a[3])
{
    double sph = t->sph, cph = t->cph, sth = t->sth, cth = t->cth;
    a[0] = -cth * dtheta * dpsi;
    a[1] = -sph * dphi * dtheta + (cph * cth * dphi - sph * sth * dtheta) * dpsi;
    a[2] = -cph * dphi * dtheta - (sph * cth * dphi + cph * sth * dtheta) * dpsi;
}

static void coupling_torque_t(const trig *t, double dphi, double dtheta, double dpsi,
                              double Jxx, double Jyy, double Jzz, double n[3])
{
    double a[3], w[3];
    rate_product_t(t, dphi, dtheta, dpsi, a);
    body_rates_t(t, dphi, dtheta, dpsi, w);
    /* w x (J w) for diagonal J: the gyroscopic torque of Euler's equations */
    n[0] = Jxx * a[0] + w[1] * w[2] * (Jzz - Jyy);
    n[1] = Jyy * a[1] + w[2] * w[0] * (Jxx - Jzz);
    n[2] = Jzz * a[2] + w[0] * w[1] * (Jyy - Jxx);
}

void astf_body_rates(double phi, double theta, double dphi, double dtheta, double dpsi,
                     double w[3])
{
    trig t = trig_of(phi, theta);
    body_rates_t(&t, dphi, dtheta, dpsi, w);
}

void astf_euler_matrix_rate_product(double phi, double theta, double dphi,
                                    double dtheta, double dpsi, double a[3])
{
    trig t = trig_of(phi, theta);
    rate_product_t(&t, dphi, dtheta, dpsi, a);
}

void astf_coupling_torque(double phi, double theta, double dphi, double dtheta,
                          double dpsi, double Jxx, double Jyy, double Jzz, double n[3])
{
    trig t = trig_of(phi, theta);
    coupling_torque_t(&t, dphi, dtheta, dpsi, Jxx, Jyy, Jzz, n);
}

void astf_attitude_acceleration(double phi, double theta, double dphi, double dtheta,
                                double dpsi, double u_phi, double u_theta,
                                double u_psi, double Jxx, double Jyy, double Jzz,
                                double acc[3])
{
    trig t = trig_of(phi, theta);
    double n[3], b0, b1, b2, tth;
    coupling_torque_t(&t, dphi, dtheta, dpsi, Jxx, Jyy, Jzz, n);
    b0 = (u_phi - n[0]) / Jxx;
    b1 = (u_theta - n[1]) / Jyy;
    b2 = (u_psi - n[2]) / Jzz;
    tth = t.sth / t.cth;
    acc[0] = b0 + t.sph * tth * b1 + t.cph * tth * b2;
    acc[1] = t.cph * b1 - t.sph * b2;
    acc[2] = (t.sph * b1 + t.cph * b2) / t.cth;
}

void astf_torque_for_acceleration(double phi, double theta, double dphi, double dtheta,
                                  double dpsi, double a_phi, double a_theta,
                                  double a_psi, double Jxx, double Jyy, double Jzz,
                                  double u[3])
{
    trig t = trig_of(phi, theta);
    double n[3];
    coupling_torque_t(&t, dphi, dtheta, dpsi, Jxx, Jyy, Jzz, n);
    u[0] = n[0] + Jxx * (a_phi - t.sth * a_psi);
    u[1] = n[1] + Jyy * (t.cph * a_theta + t.sph * t.cth * a_psi);
    u[2] = n[2] + Jzz * (-t.sph * a_theta + t.cph * t.cth * a_psi);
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
