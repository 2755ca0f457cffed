/* multirotor.py and step_kernels.multirotor_step / multirotor_outputs: the 6-DOF
 * multirotor in RotorPy's terms. Parameters: the flat layout of
 * astftsmc.multirotor.PARAMETERS (ASTF_MR_* below). */
#include <math.h>

#include "astftsmc_kernels.h"

enum {
    MR_MASS = 0, MR_G = 1, MR_IXX = 2, MR_IYY = 3, MR_IZZ = 4, MR_ROTOR_XY = 5,
    MR_DIRECTION = 13, MR_CURVE = 17, MR_K_ETA = 18, MR_K_M = 19, MR_RPM2THRUST = 20,
    MR_RPM2TORQUE = 23, MR_TAU_M = 26, MR_SPEED_MIN = 27, MR_SPEED_MAX = 28,
    MR_C_D = 29, MR_K_D = 32, MR_K_Z = 33, MR_K_H = 34, MR_K_FLAP = 35, MR_AERO = 36
};

/* vehicles.RPM_PER_RAD_S */
static const double rpm_per_rad_s = 60.0 / (2.0 * ASTF_PI);

/* multirotor.rotation_matrix */
static void rotation_matrix(double qx, double qy, double qz, double qw, double r[9])
{
    double n = sqrt(qx * qx + qy * qy + qz * qz + qw * qw);
    double x = qx / n, y = qy / n, z = qz / n, w = qw / n;
    r[0] = 1.0 - 2.0 * (y * y + z * z);
    r[1] = 2.0 * (x * y - z * w);
    r[2] = 2.0 * (x * z + y * w);
    r[3] = 2.0 * (x * y + z * w);
    r[4] = 1.0 - 2.0 * (x * x + z * z);
    r[5] = 2.0 * (y * z - x * w);
    r[6] = 2.0 * (x * z - y * w);
    r[7] = 2.0 * (y * z + x * w);
    r[8] = 1.0 - 2.0 * (x * x + y * y);
}

/* multirotor.quaternion_rate */
static void quaternion_rate(const double q[4], const double w[3], double dq[4])
{
    double qx = q[0], qy = q[1], qz = q[2], qw = q[3];
    double wx = w[0], wy = w[1], wz = w[2];
    dq[0] = 0.5 * (qw * wx - qz * wy + qy * wz);
    dq[1] = 0.5 * (qz * wx + qw * wy - qx * wz);
    dq[2] = 0.5 * (-qy * wx + qx * wy + qw * wz);
    dq[3] = 0.5 * (-qx * wx - qy * wy - qz * wz);
}

/* multirotor.rotor_thrust_torque */
static void rotor_thrust_torque(double speed, const double *p, double *thrust,
                                double *torque)
{
    double n, n2, s2;
    const double *a = p + MR_RPM2THRUST, *b = p + MR_RPM2TORQUE;
    if (p[MR_CURVE] == 0.0) {
        s2 = speed * speed;
        *thrust = p[MR_K_ETA] * s2;
        *torque = p[MR_K_M] * s2;
        return;
    }
    n = speed * rpm_per_rad_s;
    n2 = n * n;
    *thrust = a[0] + a[1] * n + a[2] * n2;
    *torque = b[0] + b[1] * n + b[2] * n2;
}

/* multirotor.body_wrench: a = the body airspeed */
static void body_wrench(const double w[3], const double speeds[4], const double a[3],
                        const double *p, double f[3], double m[3])
{
    int aero = p[MR_AERO] != 0.0, i;
    double k_d = p[MR_K_D], k_z = p[MR_K_Z], k_h = p[MR_K_H], k_flap = p[MR_K_FLAP];
    double wx = w[0], wy = w[1], wz = w[2], ax = a[0], ay = a[1], az = a[2];
    double fx = 0.0, fy = 0.0, fz = 0.0, mx = 0.0, my = 0.0, mz = 0.0;
    for (i = 0; i < 4; i++) {
        double rx = p[MR_ROTOR_XY + 2 * i], ry = p[MR_ROTOR_XY + 2 * i + 1];
        double speed = speeds[i], thrust, torque, hx = 0.0, hy = 0.0, hz = 0.0, fi;
        rotor_thrust_torque(speed, p, &thrust, &torque);
        if (aero) {
            double lx = ax - wz * ry, ly = ay + wz * rx, lz = az + (wx * ry - wy * rx);
            thrust = thrust + k_h * (lx * lx + ly * ly);
            hx = -speed * (k_d * lx);
            hy = -speed * (k_d * ly);
            hz = -speed * (k_z * lz);
            mx = mx - k_flap * speed * ly;
            my = my + k_flap * speed * lx;
        }
        fi = thrust + hz;
        fx = fx + hx;
        fy = fy + hy;
        fz = fz + fi;
        mx = mx + ry * fi;
        my = my - rx * fi;
        mz = mz + (rx * hy - ry * hx) + p[MR_DIRECTION + i] * torque;
    }
    if (aero) {
        double norm = sqrt(ax * ax + ay * ay + az * az);
        fx = fx - norm * (p[MR_C_D] * ax);
        fy = fy - norm * (p[MR_C_D + 1] * ay);
        fz = fz - norm * (p[MR_C_D + 2] * az);
    }
    f[0] = fx;
    f[1] = fy;
    f[2] = fz;
    m[0] = mx;
    m[1] = my;
    m[2] = mz;
}

void astf_multirotor_rates(const double s[17], const double cmd[4],
                           const double wind[3], const double d2[3], const double *p,
                           double ds[17])
{
    double r[9], a[3], f[3], m[3], rel[3], mass = p[MR_MASS], g = p[MR_G];
    double Ixx = p[MR_IXX], Iyy = p[MR_IYY], Izz = p[MR_IZZ], hx, hy, hz, rate;
    const double *w = s + 10;
    int i;
    rotation_matrix(s[6], s[7], s[8], s[9], r);
    rel[0] = s[3] - wind[0];
    rel[1] = s[4] - wind[1];
    rel[2] = s[5] - wind[2];
    a[0] = r[0] * rel[0] + r[3] * rel[1] + r[6] * rel[2];
    a[1] = r[1] * rel[0] + r[4] * rel[1] + r[7] * rel[2];
    a[2] = r[2] * rel[0] + r[5] * rel[1] + r[8] * rel[2];
    body_wrench(w, s + 13, a, p, f, m);
    ds[0] = s[3];
    ds[1] = s[4];
    ds[2] = s[5];
    ds[3] = (r[0] * f[0] + r[1] * f[1] + r[2] * f[2]) / mass;
    ds[4] = (r[3] * f[0] + r[4] * f[1] + r[5] * f[2]) / mass;
    ds[5] = (-(mass * g) + (r[6] * f[0] + r[7] * f[1] + r[8] * f[2])) / mass;
    quaternion_rate(s + 6, w, ds + 6);
    hx = Ixx * w[0];
    hy = Iyy * w[1];
    hz = Izz * w[2];
    ds[10] = (m[0] - (w[1] * hz - w[2] * hy)) / Ixx + d2[0];
    ds[11] = (m[1] - (w[2] * hx - w[0] * hz)) / Iyy + d2[1];
    ds[12] = (m[2] - (w[0] * hy - w[1] * hx)) / Izz + d2[2];
    rate = 1.0 / p[MR_TAU_M];
    for (i = 0; i < 4; i++) ds[13 + i] = rate * (cmd[i] - s[13 + i]);
}

/* multirotor.clipped: Python's comparisons, so a nan stays nan */
static double clipped(double value, double low, double high)
{
    value = low > value ? low : value;
    return high < value ? high : value;
}

typedef struct {
    const double *cmd, *wind, *d2, *p;
} multirotor_ctx;

static void multirotor_rates_fn(const void *ctx, double t, const double *x, double *dx)
{
    const multirotor_ctx *c = (const multirotor_ctx *)ctx;
    (void)t;
    astf_multirotor_rates(x, c->cmd, c->wind, c->d2, c->p, dx);
}

void astftsmc_multirotor_step(double x[17], double angles[3], const double cmd[4],
                              const double wind[3], const double d2[3],
                              const double *params, double step, double internal_step)
{
    double low = params[MR_SPEED_MIN], high = params[MR_SPEED_MAX], c[4], q[4];
    long long n = astf_substeps(step, internal_step), k;
    double h = step / (double)n;
    multirotor_ctx ctx;
    int i;
    for (i = 0; i < 4; i++) c[i] = clipped(cmd[i], low, high);
    ctx.cmd = c;
    ctx.wind = wind;
    ctx.d2 = d2;
    ctx.p = params;
    for (k = 0; k < n; k++) astf_rk4_step(multirotor_rates_fn, &ctx, 0.0, x, 17, h);
    astf_normalized(x + 6);
    for (i = 13; i < 17; i++) x[i] = clipped(x[i], low, high);
    q[0] = x[9];
    q[1] = x[6];
    q[2] = x[7];
    q[3] = x[8];
    astf_unwrapped_angles(q, angles);
}

void astftsmc_multirotor_outputs(const double x[17], const double angles[3],
                                 double out[23])
{
    int i;
    for (i = 0; i < 6; i++) out[i] = x[i];
    for (i = 0; i < 3; i++) out[6 + i] = angles[i];
    astf_euler_rates(angles[0], angles[1], x[10], x[11], x[12], out + 9);
    for (i = 0; i < 3; i++) out[12 + i] = x[10 + i];
    for (i = 0; i < 4; i++) out[15 + i] = x[6 + i];
    for (i = 0; i < 4; i++) out[19 + i] = x[13 + i];
}

void astftsmc_multirotor_step_io(const double *params, double *io)
{
    astftsmc_multirotor_step(io + 15, io + 12, io + 2, io + 6, io + 9, params, io[0],
                             io[1]);
}

void astftsmc_multirotor_outputs_io(double *io)
{
    astftsmc_multirotor_outputs(io + 26, io + 23, io);
}
