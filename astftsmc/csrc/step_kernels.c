/* step_kernels.py: each FMU kind's whole communication step, and its outputs, as one
 * function called once per fmi2DoStep (or per output evaluation). */
#include <math.h>
#include <string.h>

#include "astftsmc_kernels.h"

#ifndef ASTFTSMC_KERNELS_SOURCE_HASH
#define ASTFTSMC_KERNELS_SOURCE_HASH "unknown"   /* the build passes the real one */
#endif

enum { ASTFTSMC_LAW = 0, ASTSMC_LAW = 1, ASTNTSMC_LAW = 2, PID_LAW = 3 };
enum { HOLD = 0, RAMP_FROM_PREVIOUS = 1, EXTRAPOLATE = 2 };
#define N_INPUTS 15

int astftsmc_kernels_abi_version(void) { return ASTFTSMC_KERNELS_ABI_VERSION; }

const char *astftsmc_kernels_source_hash(void) { return ASTFTSMC_KERNELS_SOURCE_HASH; }

int astftsmc_law_state_size(int law)
{
    switch (law) {
    case ASTFTSMC_LAW: return 24;      /* 21 states, then d2_hold[3] (not integrated) */
    case ASTSMC_LAW: return 6;
    case ASTNTSMC_LAW: return 6;
    case PID_LAW: return 3;
    default: return -1;
    }
}

/* step_kernels.law_parameters: the gains in their NamedTuple's order, J, and for
 * ASTFTSMC the observer feedback switch */
int astftsmc_law_parameter_count(int law)
{
    switch (law) {
    case ASTFTSMC_LAW: return 19 + 3 + 2;
    case ASTSMC_LAW: return 10 + 3;
    case ASTNTSMC_LAW: return 10 + 3;
    case PID_LAW: return 9 + 3;
    default: return -1;
    }
}

/* step_kernels.law_function: a law with its parameters unpacked once */
typedef struct {
    int law;
    double Jxx, Jyy, Jzz;
    int observer_feedback, observer_applied;
    astf_astftsmc_gains astftsmc;
    astf_astsmc_gains astsmc;
    astf_astntsmc_gains astntsmc;
    astf_pid_gains pid;
} law_t;

static int law_unpack(int law, const double *p, law_t *L)
{
    int i, n;
    memset(L, 0, sizeof *L);
    L->law = law;
    switch (law) {
    case ASTFTSMC_LAW: {
        astf_astftsmc_gains *g = &L->astftsmc;
        g->lam = p[0]; g->a = p[1]; g->q_phi = p[2]; g->q_theta = p[3];
        g->q_psi = p[4]; g->rho1 = p[5]; g->om1 = p[6]; g->l1 = p[7]; g->mu = p[8];
        g->Km = p[9]; g->eta = p[10]; g->eps = p[11]; g->l10 = p[12];
        g->l11 = p[13]; g->l12 = p[14]; g->l20 = p[15]; g->l21 = p[16];
        g->L1 = p[17]; g->L2 = p[18];
        astf_prepare_astftsmc_gains(g);
        n = 19;
        L->observer_feedback = p[22] != 0.0;
        L->observer_applied = p[23] != 0.0;
        break;
    }
    case ASTSMC_LAW: {
        astf_astsmc_gains *g = &L->astsmc;
        for (i = 0; i < 3; i++) g->c[i] = p[i];
        g->rho1 = p[3]; g->om1 = p[4]; g->l1 = p[5]; g->mu = p[6]; g->Km = p[7];
        g->eta = p[8]; g->eps = p[9];
        g->adaptation = g->om1 * pow(g->l1 / 2.0, 0.5);   /* as eq. 10 forms it */
        n = 10;
        break;
    }
    case ASTNTSMC_LAW: {
        astf_astntsmc_gains *g = &L->astntsmc;
        for (i = 0; i < 3; i++) g->beta[i] = p[i];
        g->p_over_q = p[3]; g->om1 = p[4]; g->l1 = p[5]; g->mu = p[6];
        g->Km = p[7]; g->eta = p[8]; g->eps = p[9];
        g->adaptation = g->om1 * pow(g->l1 / 2.0, 0.5);
        n = 10;
        break;
    }
    case PID_LAW: {
        astf_pid_gains *g = &L->pid;
        for (i = 0; i < 3; i++) {
            g->Ka[i] = p[i];
            g->Kr[i] = p[3 + i];
            g->Ki[i] = p[6 + i];
        }
        n = 9;
        break;
    }
    default:
        return -1;
    }
    L->Jxx = p[n];
    L->Jyy = p[n + 1];
    L->Jzz = p[n + 2];
    return 0;
}

static void law_eval(const law_t *L, const double v[N_INPUTS], const double *x,
                     double u[3], double s[3], double *dx)
{
    switch (L->law) {
    case ASTFTSMC_LAW:
        astf_astftsmc_law(v, v + 6, x, &L->astftsmc, L->Jxx, L->Jyy, L->Jzz,
                          L->observer_feedback, u, s, dx);
        break;
    case ASTSMC_LAW:
        astf_astsmc_law(v, v + 6, x, &L->astsmc, L->Jxx, L->Jyy, L->Jzz, u, s, dx);
        break;
    case ASTNTSMC_LAW:
        astf_astntsmc_law(v, v + 6, x, &L->astntsmc, L->Jxx, L->Jyy, L->Jzz, u, s, dx);
        break;
    default:
        astf_pid_law(v, v + 6, x, &L->pid, L->Jxx, L->Jyy, L->Jzz, u, s, dx);
        break;
    }
}

typedef struct {
    law_t law;
    double start[N_INPUTS], slope[N_INPUTS];
    int held;
    double u_held[3];                          /* ASTFTSMC: the torque held */
    astf_input_terms *memo;                    /* ASTFTSMC: this step's input terms */
} controller_ctx;

/* the law's state derivative at tau (time since the step's start) */
static void controller_rates(const void *ctx, double tau, const double *x, double *dx)
{
    const controller_ctx *c = (const controller_ctx *)ctx;
    double v[N_INPUTS], u[3], s[3];
    const double *vp = c->start;
    int i;
    if (!c->held) {
        for (i = 0; i < N_INPUTS; i++) v[i] = c->start[i] + tau * c->slope[i];
        vp = v;
    }
    law_eval(&c->law, vp, x, u, s, dx);
}

/* ASTFTSMC under the held torque: 21 derivatives and d2_hold (held_rates of
 * step_kernels.controller_step) */
static void held_torque_rates_fn(const void *ctx, double tau, const double *x,
                                 double *dx)
{
    const controller_ctx *c = (const controller_ctx *)ctx;
    double v[N_INPUTS];
    const double *vp = c->start;
    int i;
    if (!c->held) {
        for (i = 0; i < N_INPUTS; i++) v[i] = c->start[i] + tau * c->slope[i];
        vp = v;
    }
    astf_held_torque_rates(vp, vp + 6, x, &c->law.astftsmc, c->law.Jxx, c->law.Jyy,
                           c->law.Jzz, c->law.observer_feedback, c->law.observer_applied,
                           c->u_held, c->memo, dx);
}

/* step_kernels.input_ramp */
static void input_ramp(int mode, double t, double step, double t_last,
                       const double *last, const double *current, double *start,
                       double *slope)
{
    int i;
    if (mode == RAMP_FROM_PREVIOUS) {
        for (i = 0; i < N_INPUTS; i++) {
            start[i] = last[i];
            slope[i] = (current[i] - last[i]) / step;
        }
    } else if (mode == EXTRAPOLATE && t > t_last) {
        for (i = 0; i < N_INPUTS; i++) {
            start[i] = current[i];
            slope[i] = (current[i] - last[i]) / (t - t_last);
        }
    } else {
        for (i = 0; i < N_INPUTS; i++) {
            start[i] = current[i];
            slope[i] = 0.0;
        }
    }
}

int astftsmc_controller_step(int law, const double *params, double *x,
                             const double last[15], const double current[15], int mode,
                             double t, double t_last, double step, double internal_step,
                             const double *u_held)
{
    controller_ctx c;
    int n_state = astftsmc_law_state_size(law), i;
    long long n, k;
    double h;
    if (n_state < 0 || law_unpack(law, params, &c.law) != 0) return -1;
    n = astf_substeps(step, internal_step);
    h = step / (double)n;
    input_ramp(mode, t, step, t_last, last, current, c.start, c.slope);
    c.memo = NULL;
    c.held = 1;                                /* not any(slope): nan counts as set */
    for (i = 0; i < N_INPUTS; i++)
        if (c.slope[i] != 0.0) c.held = 0;
    if (law == ASTFTSMC_LAW) {
        /* the torque output at the communication point, held; d2_hold integrated
         * from 0 alongside the state, then its mean over the step */
        double s[3], dx[ASTF_MAX_STATE];
        astf_input_terms memo;
        memo.valid = 0;
        c.memo = &memo;
        if (u_held)
            memcpy(c.u_held, u_held, sizeof c.u_held);
        else
            law_eval(&c.law, current, x, c.u_held, s, dx);
        for (i = 21; i < 24; i++) x[i] = 0.0;
        for (k = 0; k < n; k++)
            astf_rk4_step(held_torque_rates_fn, &c, (double)k * h, x, n_state, h);
        for (i = 21; i < 24; i++) x[i] = x[i] / step;
        return 0;
    }
    for (k = 0; k < n; k++)
        astf_rk4_step(controller_rates, &c, (double)k * h, x, n_state, h);
    return 0;
}

int astftsmc_controller_outputs(int law, const double *params, const double *x,
                                const double inputs[15], double u[3], double s[3])
{
    law_t L;
    double dx[ASTF_MAX_STATE];
    if (law_unpack(law, params, &L) != 0) return -1;
    law_eval(&L, inputs, x, u, s, dx);
    return 0;
}

typedef struct {
    const double *u, *d1, *d2, *J;
} plant_ctx;

static void plant_rates_fn(const void *ctx, double t, const double *x, double *dx)
{
    const plant_ctx *c = (const plant_ctx *)ctx;
    (void)t;
    astf_plant_rates(x, c->u, c->d1, c->d2, c->J[0], c->J[1], c->J[2], dx);
}

int astftsmc_plant_step(double x[6], const double u[3], const double d1[3],
                        const double d2[3], const double J[3], double t0, double step,
                        double internal_step, double cos_theta_min, double lock[2])
{
    plant_ctx c;
    double y[6];
    long long n = astf_substeps(step, internal_step), k;
    double h = step / (double)n;
    c.u = u;
    c.d1 = d1;
    c.d2 = d2;
    c.J = J;
    memcpy(y, x, sizeof y);
    for (k = 0; k < n; k++) {
        astf_rk4_step(plant_rates_fn, &c, 0.0, y, 6, h);
        if (fabs(cos(y[1])) < cos_theta_min) {
            /* gimbal lock: the whole step is discarded, x stays */
            lock[0] = t0 + (double)(k + 1) * h;
            lock[1] = y[1];
            return 1;
        }
    }
    memcpy(x, y, sizeof y);
    return 0;
}

void astftsmc_plant_outputs(const double x[6], double out[9])
{
    memcpy(out, x, 6 * sizeof(double));
    astf_body_rates(x[0], x[1], x[3], x[4], x[5], out + 6);
}

static void quaternion_rates_fn(const void *ctx, double t, const double *x, double *dx)
{
    const plant_ctx *c = (const plant_ctx *)ctx;
    (void)t;
    astf_rigid_body_rates(x, c->u, c->d1, c->d2, c->J[0], c->J[1], c->J[2], dx);
}

/* step_kernels.unwrapped_angles: q = (w, x, y, z) */
void astf_unwrapped_angles(const double q[4], double angles[3])
{
    double a[3];
    int i;
    astf_euler_from_quaternion(q[0], q[1], q[2], q[3], a);
    for (i = 0; i < 3; i++) {
        /* Python's round() is to nearest, ties to even: nearbyint in the default
         * rounding mode */
        a[i] += 2.0 * ASTF_PI * nearbyint((angles[i] - a[i]) / (2.0 * ASTF_PI));
        angles[i] = a[i];
    }
}

void astftsmc_quaternion_step(double x[7], double angles[3], const double u[3],
                              const double d1[3], const double d2[3], const double J[3],
                              double step, double internal_step)
{
    plant_ctx c;
    long long n = astf_substeps(step, internal_step), k;
    double h = step / (double)n;
    c.u = u;
    c.d1 = d1;
    c.d2 = d2;
    c.J = J;
    for (k = 0; k < n; k++) {
        astf_rk4_step(quaternion_rates_fn, &c, 0.0, x, 7, h);
        astf_normalized(x);
    }
    astf_unwrapped_angles(x, angles);
}

void astftsmc_quaternion_outputs(const double x[7], const double angles[3],
                                 double out[9])
{
    out[0] = angles[0];
    out[1] = angles[1];
    out[2] = angles[2];
    astf_euler_rates(angles[0], angles[1], x[4], x[5], x[6], out + 3);
    out[6] = x[4];
    out[7] = x[5];
    out[8] = x[6];
}

void astftsmc_disturbance_outputs(double t, const double *profiles, double out[6])
{
    int i;
    for (i = 0; i < 6; i++) out[i] = astf_disturbance(t, profiles + ASTF_PROFILE_SIZE * i);
}

void astftsmc_reference_outputs(double t, const double harmonics[12], double out[9])
{
    double v[3];
    int i;
    for (i = 0; i < 3; i++) {
        astf_harmonic(t, harmonics + 4 * i, v);
        out[i] = v[0];
        out[3 + i] = v[1];
        out[6 + i] = v[2];
    }
}

/* -- the same kernels on one block of doubles (layouts in astftsmc_kernels.h) ------- */

int astftsmc_controller_step_io(int law, const double *params, double *io)
{
    int n = astftsmc_law_state_size(law);
    if (n < 0) return -1;
    return astftsmc_controller_step(law, params, io + 35, io + 5, io + 20, (int)io[4],
                                    io[0], io[1], io[2], io[3],
                                    io[35 + n] != 0.0 ? io + 36 + n : NULL);
}

int astftsmc_controller_outputs_io(int law, const double *params, double *io)
{
    return astftsmc_controller_outputs(law, params, io + 21, io + 6, io, io + 3);
}

int astftsmc_plant_step_io(double *io)
{
    double t0 = io[0], step = io[1], internal_step = io[2], cos_theta_min = io[3];
    return astftsmc_plant_step(io + 16, io + 4, io + 7, io + 10, io + 13, t0, step,
                               internal_step, cos_theta_min, io);
}

void astftsmc_plant_outputs_io(double *io)
{
    astftsmc_plant_outputs(io + 9, io);
}

void astftsmc_quaternion_step_io(double *io)
{
    astftsmc_quaternion_step(io + 17, io + 14, io + 2, io + 5, io + 8, io + 11, io[0],
                             io[1]);
}

void astftsmc_quaternion_outputs_io(double *io)
{
    astftsmc_quaternion_outputs(io + 12, io + 9, io);
}

void astftsmc_disturbance_outputs_io(const double *profiles, double *io)
{
    astftsmc_disturbance_outputs(io[0], profiles, io + 1);
}

void astftsmc_reference_outputs_io(const double *harmonics, double *io)
{
    astftsmc_reference_outputs(io[0], harmonics, io + 1);
}
