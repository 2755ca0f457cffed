/* mixer.py's Mixer.allocate and step_kernels.mixer_outputs: the allocation of a
 * command by a vehicle's table (Mixer.table: ASTF_MIXER_TABLE doubles, laid out as
 * the T_* enum below), with the Python operations in their order. Python's
 * max(a, b) is a unless b > a and min(a, b) is a unless b < a: MAX2 and MIN2 keep
 * that, so a tie or a NaN goes the same way on both sides. */
#include <math.h>

#include "astftsmc_kernels.h"

enum {
    T_BT = 0, T_BX = 4, T_BY = 8, T_BZ = 12, T_LOW = 16, T_HIGH = 17, T_CURVE = 18,
    T_THRUST = 19, T_TORQUE = 22, T_DIRECTION = 25, T_SPEED_MIN = 29, T_SPEED_MAX = 30
};

#define MAX2(a, b) ((b) > (a) ? (b) : (a))
#define MIN2(a, b) ((b) < (a) ? (b) : (a))

/* mixer._BIG, NEWTON_TOLERANCE and NEWTON_ITERATIONS */
static const double big = 1e100, newton_tolerance = 1e-15;
enum { NEWTON_ITERATIONS = 12 };
/* vehicles.RPM_PER_RAD_S */
static const double rpm_per_rad_s = 60.0 / (2.0 * ASTF_PI);

/* Mixer._largest_fraction */
static double largest_fraction(const double *t, const double base[4],
                               const double extra[4])
{
    const double *bt = t + T_BT;
    double k = 1.0;
    int i, j;
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++) {
            double gap = (t[T_HIGH] - base[j]) / bt[j] - (t[T_LOW] - base[i]) / bt[i];
            double slope = extra[j] / bt[j] - extra[i] / bt[i];
            if (slope > 0 && gap < k * slope) k = MAX2(gap, 0.0) / slope;
        }
    }
    return k;
}

/* mixer._polynomial */
static double polynomial(const double c[3], double n)
{
    return c[0] + c[1] * n + c[2] * (n * n);
}

/* Mixer._speeds_of_thrusts with vehicles.rotor_speed_for_thrust */
static void speeds_of_thrusts(const double *t, const double f[4], double out[4])
{
    const double *p = t + T_THRUST;
    int i;
    for (i = 0; i < 4; i++) {
        double v = MIN2(MAX2(f[i], t[T_LOW]), t[T_HIGH]);
        double n = (-p[1] + sqrt(p[1] * p[1] - 4.0 * p[2] * (p[0] - v))) / (2.0 * p[2]);
        double w = n / rpm_per_rad_s;
        out[i] = MIN2(MAX2(w, t[T_SPEED_MIN]), t[T_SPEED_MAX]);
    }
}

/* Mixer._polynomial_speeds: Newton on lam along b_z for the true yaw moment */
static void polynomial_speeds(const double *t, const double f[4], double yaw,
                              double out[4])
{
    const double *bz = t + T_BZ, *d = t + T_DIRECTION, *q = t + T_TORQUE;
    double b = t[T_THRUST + 1], c = t[T_THRUST + 2], lam = 0.0, g[4], rpm[4];
    int it, i;
    for (it = 0; it < NEWTON_ITERATIONS; it++) {
        double error = 0.0, slope = 0.0, scale = 0.0, torques[4];
        for (i = 0; i < 4; i++) g[i] = f[i] + lam * bz[i];
        speeds_of_thrusts(t, g, out);
        for (i = 0; i < 4; i++) rpm[i] = out[i] * rpm_per_rad_s;
        for (i = 0; i < 4; i++) torques[i] = d[i] * polynomial(q, rpm[i]);
        for (i = 0; i < 4; i++) error = error + torques[i];
        error = error - yaw;
        for (i = 0; i < 4; i++) scale = scale + fabs(torques[i]);
        if (fabs(error) <= newton_tolerance * scale) break;
        for (i = 0; i < 4; i++)
            slope = slope + d[i] * bz[i] * (q[1] + 2.0 * q[2] * rpm[i])
                / (b + 2.0 * c * rpm[i]);
        if (!(slope > 0.0)) break;
        lam = lam - error / slope;
    }
    for (i = 0; i < 4; i++) g[i] = f[i] + lam * bz[i];
    speeds_of_thrusts(t, g, out);
}

void astftsmc_mixer_outputs(const double *table, const double command[4],
                            double out[5])
{
    const double *bt = table + T_BT;
    double c[4], rp[4], yaw[4], base[4], zero[4] = {0.0, 0.0, 0.0, 0.0}, s[4];
    double k_rp, k_yaw, t_low, t_high, thr, shortfall, ratio;
    int i, changed = 0;
    for (i = 0; i < 4; i++) {
        double v = command[i];
        c[i] = v != v ? 0.0 : MIN2(MAX2(v, -big), big);
        if (!(c[i] == v)) changed = 1;
    }
    for (i = 0; i < 4; i++) rp[i] = c[1] * table[T_BX + i] + c[2] * table[T_BY + i];
    for (i = 0; i < 4; i++) yaw[i] = c[3] * table[T_BZ + i];
    k_rp = largest_fraction(table, zero, rp);
    for (i = 0; i < 4; i++) rp[i] = k_rp * rp[i];
    k_yaw = largest_fraction(table, rp, yaw);
    for (i = 0; i < 4; i++) base[i] = rp[i] + k_yaw * yaw[i];
    t_low = (table[T_LOW] - base[0]) / bt[0];
    t_high = (table[T_HIGH] - base[0]) / bt[0];
    for (i = 1; i < 4; i++) {
        t_low = MAX2(t_low, (table[T_LOW] - base[i]) / bt[i]);
        t_high = MIN2(t_high, (table[T_HIGH] - base[i]) / bt[i]);
    }
    thr = MIN2(MAX2(c[0], t_low), t_high);
    for (i = 0; i < 4; i++)
        s[i] = MIN2(MAX2(base[i] + thr * bt[i], table[T_LOW]), table[T_HIGH]);
    ratio = c[0] != 0.0 ? fabs(c[0] - thr) / fabs(c[0]) : (thr != 0.0 ? 1.0 : 0.0);
    shortfall = MAX2(MAX2(1.0 - k_rp, 1.0 - k_yaw), ratio);
    if (changed) shortfall = 1.0;
    out[4] = MIN2(shortfall, 1.0);
    if (table[T_CURVE] == 0.0) {
        for (i = 0; i < 4; i++) out[i] = sqrt(s[i]);
    } else {
        polynomial_speeds(table, s, k_yaw * c[3], out);
    }
}

void astftsmc_mixer_outputs_io(const double *table, double *io)
{
    double command[4];
    int i;
    for (i = 0; i < 4; i++) command[i] = io[i];
    astftsmc_mixer_outputs(table, command, io);
}
