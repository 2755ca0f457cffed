/* trajectories.py and step_kernels.trajectory_outputs: the flat outputs at t of a
 * trajectory table (trajectories.table: the kind, then its arguments; a min-snap's
 * segments with their coefficients, solved in Python when initialization ends), with
 * the Python operations in their order (Python's x ** k is libm's pow). */
#include <math.h>

#include "astftsmc_kernels.h"

enum { HOVER = 0, STEP = 1, CIRCLE = 2, LISSAJOUS = 3, MINSNAP = 4, DEGREE = 7 };

static void hover(const double *point, double yaw, double out[18])
{
    int i;
    for (i = 0; i < 18; i++) out[i] = 0.0;
    for (i = 0; i < 3; i++) out[i] = point[i];
    out[15] = yaw;
}

static void circle(const double *a, double t, double out[18])
{
    const double *c = a, *r = a + 3, *f = a + 6;
    double w[3], sn[3], cs[3];
    int i;
    for (i = 0; i < 3; i++) {
        w[i] = 2 * ASTF_PI * f[i];
        sn[i] = sin(w[i] * t);
        cs[i] = cos(w[i] * t);
    }
    out[0] = c[0] + r[0] * cs[0];
    out[1] = c[1] + r[1] * sn[1];
    out[2] = c[2] + r[2] * sn[2];
    out[3] = -r[0] * w[0] * sn[0];
    out[4] = r[1] * w[1] * cs[1];
    out[5] = r[2] * w[2] * cs[2];
    out[6] = -r[0] * pow(w[0], 2.0) * cs[0];
    out[7] = -r[1] * pow(w[1], 2.0) * sn[1];
    out[8] = -r[2] * pow(w[2], 2.0) * sn[2];
    out[9] = r[0] * pow(w[0], 3.0) * sn[0];
    out[10] = -r[1] * pow(w[1], 3.0) * cs[1];
    out[11] = -r[2] * pow(w[2], 3.0) * cs[2];
    out[12] = r[0] * pow(w[0], 4.0) * cs[0];
    out[13] = r[1] * pow(w[1], 4.0) * sn[1];
    out[14] = r[2] * pow(w[2], 4.0) * sn[2];
    out[15] = a[9];
    out[16] = 0.0;
    out[17] = 0.0;
}

/* a: A, B, a, b, delta, x_offset, y_offset, height, yaw */
static void lissajous(const double *p, double t, double out[18])
{
    double A = p[0], B = p[1], a = p[2], b = p[3];
    double sx = sin(a * t + p[4]), cx = cos(a * t + p[4]);
    double sy = sin(b * t), cy = cos(b * t);
    int i;
    for (i = 0; i < 18; i++) out[i] = 0.0;
    out[0] = p[5] + A * sx;
    out[1] = p[6] + B * sy;
    out[2] = p[7];
    out[3] = a * A * cx;
    out[4] = b * B * cy;
    out[6] = -pow(a, 2.0) * A * sx;
    out[7] = -pow(b, 2.0) * B * sy;
    out[9] = -pow(a, 3.0) * A * cx;
    out[10] = -pow(b, 3.0) * B * cy;
    out[12] = pow(a, 4.0) * A * sx;
    out[13] = pow(b, 4.0) * B * sy;
    out[15] = p[8];
}

/* trajectories._evaluate: d^k x/dt^k at tau by Horner, with j!/(j-k)! */
static double evaluate(const double *c, int k, double tau, double dt)
{
    double value = 0.0;
    int j, m;
    for (j = DEGREE; j >= k; j--) {
        double ratio = 1.0;
        for (m = j - k + 1; m <= j; m++) ratio *= (double)m;
        value = value * tau + c[j] * ratio;
    }
    return value / pow(dt, (double)k);
}

/* trajectories.MinSnap.__call__: the time clipped, RotorPy's segment */
static void minsnap(const double *p, double t, double out[18])
{
    int m = (int)p[0], i = 0, k, a, n = DEGREE + 1;
    const double *starts = p + 1, *durations = p + 2 + m, *c = p + 2 + 2 * m;
    double dt, tau;
    t = starts[0] > t ? starts[0] : t;
    t = starts[m] < t ? starts[m] : t;
    while (i < m - 1 && starts[i] + durations[i] < t) i++;
    dt = durations[i];
    tau = (t - starts[i]) / dt;
    for (k = 0; k < 5; k++)
        for (a = 0; a < 3; a++)
            out[3 * k + a] = evaluate(c + n * (m * a + i), k, tau, dt);
    for (k = 0; k < 3; k++) out[15 + k] = evaluate(c + n * (m * 3 + i), k, tau, dt);
}

void astftsmc_trajectory_outputs(const double *table, double t, double out[18])
{
    const double *a = table + 1;
    switch ((int)table[0]) {
    case HOVER: hover(a, a[3], out); break;
    case STEP: hover(t >= a[6] ? a + 3 : a, a[7], out); break;
    case CIRCLE: circle(a, t, out); break;
    case LISSAJOUS: lissajous(a, t, out); break;
    default: minsnap(a, t, out); break;
    }
}

/* io: t in, the 18 outputs at 0 */
void astftsmc_trajectory_outputs_io(const double *table, double *io)
{
    astftsmc_trajectory_outputs(table, io[0], io);
}
