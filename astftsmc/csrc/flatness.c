/* flatness.py and step_kernels.position_loop_*: the position loop's references by
 * differential flatness or through the command filter, with the Python operations in
 * their order. params: mass, kp[3], kd[3], mode (0 flatness, 1 filter), omega, zeta;
 * inputs: x, y, z, vx, vy, vz, then trajectories.OUTPUTS (18). */
#include <math.h>
#include <string.h>

#include "astftsmc_kernels.h"

/* flatness.G */
static const double gravity = 9.81;

/* flatness.desired_force: F, F', F'' (world) */
static void desired_force(const double *p, const double *in, const double *ref,
                          double f[3], double df[3], double ddf[3])
{
    double mass = p[0];
    int i;
    for (i = 0; i < 3; i++) {
        double kp = p[1 + i], kd = p[4 + i];
        double e_p = ref[i] - in[i];
        double e_v = ref[3 + i] - in[3 + i];
        double de_v = -(kp * e_p + kd * e_v);
        double dde_v = -(kp * e_v + kd * de_v);
        f[i] = mass * (ref[6 + i] + kp * e_p + kd * e_v + (i == 2 ? gravity : 0.0));
        df[i] = mass * (ref[9 + i] + kp * e_v + kd * de_v);
        ddf[i] = mass * (ref[12 + i] + kp * de_v + kd * dde_v);
    }
}

/* flatness._yaw_frame: f = Rz(-psi) F and its derivatives */
static void yaw_frame(double psi, double dpsi, double ddpsi, const double F[3],
                      const double dF[3], const double ddF[3], double f[3],
                      double df[3], double ddf[3])
{
    double c = cos(psi), s = sin(psi), rdf[3], rddf[3], kf[3], kdf[3], krdf[3];
    int i;
    f[0] = c * F[0] + s * F[1];
    f[1] = -s * F[0] + c * F[1];
    f[2] = F[2];
    rdf[0] = c * dF[0] + s * dF[1];
    rdf[1] = -s * dF[0] + c * dF[1];
    rdf[2] = dF[2];
    rddf[0] = c * ddF[0] + s * ddF[1];
    rddf[1] = -s * ddF[0] + c * ddF[1];
    rddf[2] = ddF[2];
    kf[0] = f[1], kf[1] = -f[0], kf[2] = 0.0;
    for (i = 0; i < 3; i++) df[i] = dpsi * kf[i] + rdf[i];
    kdf[0] = df[1], kdf[1] = -df[0], kdf[2] = 0.0;
    krdf[0] = rdf[1], krdf[1] = -rdf[0], krdf[2] = 0.0;
    for (i = 0; i < 3; i++)
        ddf[i] = ddpsi * kf[i] + dpsi * kdf[i] + dpsi * krdf[i] + rddf[i];
}

/* flatness.tilt_angles: (phi, theta), their rates and accelerations */
static void tilt_angles(const double f[3], const double df[3], const double ddf[3],
                        double angles[2], double rates[2], double acc[2])
{
    double fx = f[0], fy = f[1], fz = f[2], dfx = df[0], dfy = df[1], dfz = df[2];
    double ddfx = ddf[0], ddfy = ddf[1], ddfz = ddf[2];
    double n = fx * fx + fz * fz;
    double num = fz * dfx - fx * dfz;
    double dn = 2.0 * (fx * dfx + fz * dfz);
    double h, dh, ddh, q, dq;
    rates[1] = num / n;
    acc[1] = ((fz * ddfx - fx * ddfz) * n - num * dn) / (n * n);
    h = sqrt(n);
    dh = (fx * dfx + fz * dfz) / h;
    ddh = (dfx * dfx + fx * ddfx + dfz * dfz + fz * ddfz - dh * dh) / h;
    q = n + fy * fy;
    num = fy * dh - h * dfy;
    dq = dn + 2.0 * fy * dfy;
    rates[0] = num / q;
    acc[0] = ((fy * ddh - h * ddfy) * q - num * dq) / (q * q);
    angles[0] = atan2(-fy, h);
    angles[1] = atan2(fx, fz);
}

static double norm3(const double v[3])
{
    /* Python's sum() of the squares: 0 + v0^2 + v1^2 + v2^2 */
    return sqrt(0.0 + v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

static double finite_or_zero(double v)
{
    return isfinite(v) ? v : 0.0;
}

/* flatness.tilt_commands: (thrust, phi_c, theta_c) */
static void tilt_commands(const double *p, const double *in, double out[3])
{
    double ref[15], F[3], dF[3], ddF[3], f[3], df[3], ddf[3];
    static const double zero[3] = {0.0, 0.0, 0.0};
    int i;
    for (i = 0; i < 15; i++) ref[i] = i < 9 ? in[6 + i] : 0.0;
    desired_force(p, in, ref, F, dF, ddF);
    yaw_frame(in[21], 0.0, 0.0, F, zero, zero, f, df, ddf);
    out[0] = norm3(F);
    out[1] = atan2(-f[1], sqrt(f[0] * f[0] + f[2] * f[2]));
    out[2] = atan2(f[0], f[2]);
}

/* flatness.filter_rates with the commands held */
typedef struct {
    double commands[2], omega, zeta;
} filter_ctx;

static void filter_rates(const void *ctx, double t, const double *x, double *dx)
{
    const filter_ctx *c = (const filter_ctx *)ctx;
    int i;
    (void)t;
    for (i = 0; i < 2; i++) {
        double a = x[2 * i], da = x[2 * i + 1];
        dx[2 * i] = da;
        dx[2 * i + 1] = c->omega * c->omega * (c->commands[i] - a)
            - 2.0 * c->zeta * c->omega * da;
    }
}

void astftsmc_position_loop_start(const double *params, const double inputs[24],
                                  double x[4])
{
    double cmd[3];
    tilt_commands(params, inputs, cmd);
    x[0] = cmd[1];
    x[1] = 0.0;
    x[2] = cmd[2];
    x[3] = 0.0;
}

/* flatness.references */
static void references(const double *p, const double *in, double out[10])
{
    const double *yaw = in + 21;
    double F[3], dF[3], ddF[3], f[3], df[3], ddf[3];
    double angles[2], rates[2] = {0.0, 0.0}, acc[2] = {0.0, 0.0};
    int i;
    desired_force(p, in, in + 6, F, dF, ddF);
    yaw_frame(yaw[0], yaw[1], yaw[2], F, dF, ddF, f, df, ddf);
    if (f[0] * f[0] + f[2] * f[2] > 0.0) {
        tilt_angles(f, df, ddf, angles, rates, acc);
    } else {
        angles[0] = atan2(-f[1], 0.0);
        angles[1] = 0.0;
    }
    out[0] = norm3(F);
    out[1] = angles[0], out[2] = angles[1], out[3] = yaw[0];
    out[4] = rates[0], out[5] = rates[1], out[6] = yaw[1];
    out[7] = acc[0], out[8] = acc[1], out[9] = yaw[2];
    for (i = 0; i < 10; i++) out[i] = finite_or_zero(out[i]);
}

void astftsmc_position_loop_outputs(const double *params, const double inputs[24],
                                    const double x[4], double out[10])
{
    const double *yaw = inputs + 21;
    double cmd[3], dx[4];
    filter_ctx ctx;
    int i;
    if (params[7] == 0.0) {
        references(params, inputs, out);
        return;
    }
    tilt_commands(params, inputs, cmd);
    ctx.commands[0] = cmd[1];
    ctx.commands[1] = cmd[2];
    ctx.omega = params[8];
    ctx.zeta = params[9];
    filter_rates(&ctx, 0.0, x, dx);
    out[0] = cmd[0], out[1] = x[0], out[2] = x[2], out[3] = yaw[0];
    out[4] = x[1], out[5] = x[3], out[6] = yaw[1];
    out[7] = dx[1], out[8] = dx[3], out[9] = yaw[2];
    for (i = 0; i < 10; i++) out[i] = finite_or_zero(out[i]);
}

void astftsmc_position_loop_step(const double *params, const double inputs[24],
                                 double x[4], double t, double step,
                                 double internal_step)
{
    double cmd[3];
    long long n = astf_substeps(step, internal_step), k;
    filter_ctx ctx;
    tilt_commands(params, inputs, cmd);
    ctx.commands[0] = cmd[1];
    ctx.commands[1] = cmd[2];
    ctx.omega = params[8];
    ctx.zeta = params[9];
    for (k = 0; k < n; k++)
        astf_rk4_step(filter_rates, &ctx, t + (double)k * step / (double)n, x, 4,
                      step / (double)n);
}

/* io: params[10], then inputs[24], x[4], t, step, internal_step; out at 0 */
void astftsmc_position_loop_start_io(double *io)
{
    astftsmc_position_loop_start(io, io + 10, io + 34);
    memmove(io, io + 34, 4 * sizeof(double));
}

void astftsmc_position_loop_outputs_io(double *io)
{
    double out[10];
    astftsmc_position_loop_outputs(io, io + 10, io + 34, out);
    memcpy(io, out, sizeof out);
}

void astftsmc_position_loop_step_io(double *io)
{
    astftsmc_position_loop_step(io, io + 10, io + 34, io[38], io[39], io[40]);
    memmove(io, io + 34, 4 * sizeof(double));
}
