/* The FMI 2.0 co-simulation API of every native FMU of this project, around the
 * compiled kernels of astftsmc/csrc/ (astftsmc_kernels.h).
 *
 * One generic wrapper: what differs between the models is the table NM_MODEL
 * (native_model.h) that fmus/native.py generates from the pythonfmu slave's
 * declarations, and the model kind, which picks the kernel (plant, quaternion plant,
 * controller law, disturbance, reference, multirotor; the vehicle sets are presets
 * in the table; the vehicle stack's mixer, position loop and trajectory are in
 * vehicle_models.c, on the instance of nm_instance.h). Each function repeats what
 * the pythonfmu FMU of the same model does (the scripts in fmus/,
 * astftsmc/fmu_controller.py): the same kernel calls with the same arguments, the
 * same parameter checks with the same messages (Python's repr of the refused values, pyformat.c), the gimbal-lock
 * discard.
 *
 * No globals: every instance is one calloc'ed struct; its FMU state (fmi2GetFMUstate)
 * is a copy of the plain-data part, nm_data, and serializes as its bytes.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "astftsmc_kernels.h"
#include "native_model.h"
#include "pyformat.h"
#include "nm_instance.h"

enum { LOG_WARNING = 1, LOG_DISCARD = 2, LOG_ERROR = 4, LOG_FATAL = 8, LOG_ALL = 16 };

static const char *const AXES[3] = {"phi", "theta", "psi"};
static const char *const PLANT_STATES[6] = {"phi", "theta", "psi", "dphi", "dtheta",
                                            "dpsi"};
static const char *const OUTPUTS[6] = {"d1_phi", "d1_theta", "d1_psi", "d2_phi",
                                       "d2_theta", "d2_psi"};
static const char *const PROFILE_FIELDS[8] = {"offset", "amplitude", "omega", "phase",
                                              "step_time", "step_height", "noise_std",
                                              "noise_sample_time"};
static const char *const HARMONIC_FIELDS[4] = {"offset", "amplitude", "omega", "phase"};
/* fmus/multirotor.py: _STATE_DOCS and _INPUTS */
static const char *const MR_STATES[16] = {"x0", "y0", "z0", "vx0", "vy0", "vz0", "phi0",
                                          "theta0", "psi0", "p0", "q0", "r0",
                                          "rotor_speed0_1", "rotor_speed0_2",
                                          "rotor_speed0_3", "rotor_speed0_4"};
static const char *const MR_INPUTS[10] = {"rotor_speed_cmd_1", "rotor_speed_cmd_2",
                                          "rotor_speed_cmd_3", "rotor_speed_cmd_4",
                                          "wind_x", "wind_y", "wind_z", "d2_phi",
                                          "d2_theta", "d2_psi"};

/* -- logging ------------------------------------------------------------------------ */

static int category_of(fmi2Status status)
{
    switch (status) {
    case fmi2Warning: return LOG_WARNING;
    case fmi2Discard: return LOG_DISCARD;
    case fmi2Error: return LOG_ERROR;
    case fmi2Fatal: return LOG_FATAL;
    default: return LOG_ALL;
    }
}

static const char *category_name(int category)
{
    switch (category) {
    case LOG_WARNING: return "logStatusWarning";
    case LOG_DISCARD: return "logStatusDiscard";
    case LOG_ERROR: return "logStatusError";
    case LOG_FATAL: return "logStatusFatal";
    default: return "logAll";
    }
}

/* The message reaches the host's logger as its format string (hosts such as FMPy
 * print it as is), with any '%' doubled. */
static void nm_log(nm_instance *c, fmi2Status status, const char *fmt, ...)
{
    char text[MESSAGE_SIZE], escaped[2 * MESSAGE_SIZE];
    va_list ap;
    size_t i, k = 0;
    int category = category_of(status);
    if (!c->logging_on || !c->callbacks.logger ||
            !(c->categories & (category | LOG_ALL)))
        return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    for (i = 0; text[i] && k + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[k++] = '%';
        escaped[k++] = text[i];
    }
    escaped[k] = '\0';
    c->callbacks.logger(c->callbacks.componentEnvironment, c->name, status,
                        category_name(category), escaped);
}

/* -- variables ---------------------------------------------------------------------- */

static int find(const char *name)
{
    int i;
    for (i = 0; i < NM_MODEL.n_variables; i++)
        if (strcmp(NM_MODEL.variables[i].name, name) == 0) return i;
    return -1;
}

static int findf(const char *fmt, const char *a, const char *b)
{
    char name[128];
    snprintf(name, sizeof name, fmt, a, b);
    return find(name);
}

static double R(const nm_instance *c, int i) { return c->d.real[i]; }

static void set_start_values(nm_instance *c)
{
    int i;
    for (i = 0; i < NM_MODEL.n_variables; i++) {
        const nm_variable *v = &NM_MODEL.variables[i];
        switch (v->type) {
        case NM_REAL: c->d.real[i] = v->start_real; break;
        case NM_INTEGER: case NM_BOOLEAN: c->d.integer[i] = v->start_int; break;
        case NM_STRING:
            snprintf(c->d.string[v->string_slot], NM_STRING_CAPACITY, "%s",
                     v->start_string ? v->start_string : "");
            break;
        }
    }
}

/* 0 if every name the kind reads is declared (the table is generated, so this only
 * catches a generator out of step with this file). */
static int build_index(nm_instance *c)
{
    nm_index *ix = &c->ix;
    int i, k, bad = 0;
    char name[64];
    memset(ix, -1, sizeof *ix);
    ix->J[0] = find("Jxx"); ix->J[1] = find("Jyy"); ix->J[2] = find("Jzz");
    ix->kernel = find("kernel");
    ix->internal_step = find("internal_step");
    switch (NM_MODEL.kind) {
    case NM_PLANT: case NM_QUATERNION:
        for (i = 0; i < 6; i++) bad |= (ix->x0[i] = findf("%s0", PLANT_STATES[i], "")) < 0;
        for (i = 0; i < 3; i++) {
            bad |= (ix->plant_inputs[i] = findf("u_%s", AXES[i], "")) < 0;
            bad |= (ix->plant_inputs[3 + i] = findf("d1_%s", AXES[i], "")) < 0;
            bad |= (ix->plant_inputs[6 + i] = findf("d2_%s", AXES[i], "")) < 0;
        }
        if (NM_MODEL.kind == NM_PLANT) bad |= (ix->cos_theta_min = find("cos_theta_min")) < 0;
        bad |= ix->J[0] < 0 || ix->J[1] < 0 || ix->J[2] < 0 || ix->internal_step < 0;
        break;
    case NM_CONTROLLER:
        for (i = 0; i < 6; i++) bad |= (ix->inputs[i] = find(PLANT_STATES[i])) < 0;
        for (k = 0; k < 3; k++)
            for (i = 0; i < 3; i++)
                bad |= (ix->inputs[6 + 3 * k + i] =
                            findf(k == 0 ? "%s_ref" : k == 1 ? "d%s_ref" : "dd%s_ref",
                                  AXES[i], "")) < 0;
        for (i = 0; i < NM_MODEL.n_gains; i++) {
            bad |= (ix->gains[i] = find(NM_MODEL.gains[i])) < 0;
            if (strcmp(NM_MODEL.gains[i], "rho1") == 0) ix->rho1 = i;
            if (strcmp(NM_MODEL.gains[i], "eps") == 0) ix->eps = i;
        }
        if (NM_MODEL.start_gains)
            for (i = 0; i < 3; i++)
                bad |= (ix->start_gains[i] = find(NM_MODEL.start_gains[i])) < 0;
        ix->interpolation = find("input_interpolation");
        ix->feedback = find("observer_feedback");
        ix->observer_torque = find("observer_torque");
        bad |= ix->interpolation < 0 || ix->internal_step < 0 || ix->J[0] < 0;
        bad |= NM_MODEL.law == 0 && (ix->feedback < 0 || ix->observer_torque < 0);
        break;
    case NM_DISTURBANCE:
        for (i = 0; i < 6; i++) {
            for (k = 0; k < 8; k++)
                bad |= (ix->profile[i][k] = findf("%s_%s", OUTPUTS[i],
                                                  PROFILE_FIELDS[k])) < 0;
            bad |= (ix->profile[i][8] = findf("%s_%s", OUTPUTS[i], "noise_seed")) < 0;
            bad |= (ix->profile[i][9] = findf("%s_%s", OUTPUTS[i], "schedule_n")) < 0;
            for (k = 1; k <= 4; k++) {
                snprintf(name, sizeof name, "schedule_t%d", k);
                bad |= (ix->profile[i][8 + 2 * k] = findf("%s_%s", OUTPUTS[i], name)) < 0;
                snprintf(name, sizeof name, "schedule_A%d", k);
                bad |= (ix->profile[i][9 + 2 * k] = findf("%s_%s", OUTPUTS[i], name)) < 0;
            }
        }
        break;
    case NM_REFERENCE:
        for (i = 0; i < 3; i++)
            for (k = 0; k < 4; k++)
                bad |= (ix->harmonic[4 * i + k] = findf("%s_%s", AXES[i],
                                                        HARMONIC_FIELDS[k])) < 0;
        break;
    case NM_MULTIROTOR:
        bad |= NM_MODEL.n_gains != ASTF_MULTIROTOR_PARAMETERS || ix->internal_step < 0;
        for (i = 0; !bad && i < ASTF_MULTIROTOR_PARAMETERS; i++)
            bad |= (ix->mr_params[i] = find(NM_MODEL.gains[i])) < 0;
        for (i = 0; i < 16; i++) bad |= (ix->mr_x0[i] = find(MR_STATES[i])) < 0;
        for (i = 0; i < 10; i++) bad |= (ix->mr_inputs[i] = find(MR_INPUTS[i])) < 0;
        bad |= NM_MODEL.preset_variable < 0;
        break;
    case NM_MIXER: case NM_POSITION_LOOP: case NM_TRAJECTORY:
        bad = nm_vehicle_index(c);
        break;
    default:
        bad = 1;
    }
    return bad || ix->kernel < 0;
}

/* -- what the kernels take, read from the variables ----------------------------------- */

static void read_J(const nm_instance *c, double J[3])
{
    int i;
    for (i = 0; i < 3; i++) J[i] = R(c, c->ix.J[i]);
}

static const char *observer_torque(const nm_instance *c)
{
    return c->d.string[NM_MODEL.variables[c->ix.observer_torque].string_slot];
}

/* step_kernels.law_parameters: the gains, Jxx, Jyy, Jzz, for ASTFTSMC the switch
 * and observer_torque (1.0 "applied", else 0.0). */
static void read_law_parameters(const nm_instance *c, double *params)
{
    int i, n = NM_MODEL.n_gains;
    for (i = 0; i < n; i++) params[i] = R(c, c->ix.gains[i]);
    for (i = 0; i < 3; i++) params[n + i] = R(c, c->ix.J[i]);
    if (NM_MODEL.law == 0) {
        params[n + 3] = c->d.integer[c->ix.feedback] ? 1.0 : 0.0;
        params[n + 4] = strcmp(observer_torque(c), "applied") == 0 ? 1.0 : 0.0;
    }
}

static void read_controller_inputs(const nm_instance *c, double v[N_CONTROLLER_INPUTS])
{
    int i;
    for (i = 0; i < N_CONTROLLER_INPUTS; i++) v[i] = R(c, c->ix.inputs[i]);
}

/* The law's start state from the measurement (each FMU script's start_state). */
static void controller_start_state(const nm_instance *c, const double meas[6], double *x)
{
    int i;
    const int *g = c->ix.start_gains;
    switch (NM_MODEL.law) {
    case 0:     /* control.initial_state: z10 = x1(0), z20 = x2(0), K1 */
        for (i = 0; i < 3; i++) {
            double *a = x + 7 * i;
            a[0] = meas[i]; a[1] = 0.0; a[2] = 0.0; a[3] = meas[3 + i]; a[4] = 0.0;
            a[5] = 0.0; a[6] = R(c, g[i]);
            x[21 + i] = 0.0;                /* d2_hold: no step held yet */
        }
        break;
    case 1: case 2:
        for (i = 0; i < 3; i++) { x[2 * i] = 0.0; x[2 * i + 1] = R(c, g[i]); }
        break;
    default:
        for (i = 0; i < 3; i++) x[i] = 0.0;
    }
}

static void read_profiles(const nm_instance *c, double *profiles)
{
    int i, k, n;
    for (i = 0; i < 6; i++) {
        double *p = profiles + ASTF_PROFILE_SIZE * i;
        const int *ix = c->ix.profile[i];
        for (k = 0; k < 8; k++) p[k] = R(c, ix[k]);
        p[8] = (double)c->d.integer[ix[8]];
        n = c->d.integer[ix[9]];
        n = n < 0 ? 0 : n > 4 ? 4 : n;
        p[9] = (double)n;
        for (k = 1; k <= 4; k++) {
            p[8 + 2 * k] = k <= n ? R(c, ix[8 + 2 * k]) : 0.0;
            p[9 + 2 * k] = k <= n ? R(c, ix[9 + 2 * k]) : 0.0;
        }
    }
}

static void read_harmonics(const nm_instance *c, double *h)
{
    int i;
    for (i = 0; i < 12; i++) h[i] = R(c, c->ix.harmonic[i]);
}

/* rigid_body.quaternion_from_euler: (w, x, y, z) */
static void quaternion_from_euler(double phi, double theta, double psi, double q[4])
{
    double cr = cos(phi / 2), sr = sin(phi / 2), cp = cos(theta / 2), sp = sin(theta / 2);
    double cy = cos(psi / 2), sy = sin(psi / 2);
    q[0] = cr * cp * cy + sr * sp * sy;
    q[1] = sr * cp * cy - cr * sp * sy;
    q[2] = cr * sp * cy + sr * cp * sy;
    q[3] = cr * cp * sy - sr * sp * cy;
}

/* rigid_body.quaternion_from_euler and _euler_map: the quaternion plant's start. */
static void quaternion_start(const nm_instance *c, double x[7], double angles[3])
{
    const int *i = c->ix.x0;
    double phi = R(c, i[0]), theta = R(c, i[1]), psi = R(c, i[2]);
    double a0 = R(c, i[3]), a1 = R(c, i[4]), a2 = R(c, i[5]);
    double sph = sin(phi), cph = cos(phi), sth = sin(theta), cth = cos(theta);
    quaternion_from_euler(phi, theta, psi, x);
    x[4] = a0 - sth * a2;
    x[5] = cph * a1 + sph * cth * a2;
    x[6] = -sph * a1 + cph * cth * a2;
    angles[0] = phi; angles[1] = theta; angles[2] = psi;
}

/* fmus/multirotor.py Multirotor._start: the 17 states and the angles of the start
 * values */
static void multirotor_start(const nm_instance *c, double x[17], double angles[3])
{
    const int *i = c->ix.mr_x0;
    double q[4];
    int k;
    for (k = 0; k < 6; k++) x[k] = R(c, i[k]);
    for (k = 0; k < 3; k++) angles[k] = R(c, i[6 + k]);
    quaternion_from_euler(angles[0], angles[1], angles[2], q);
    x[6] = q[1];
    x[7] = q[2];
    x[8] = q[3];
    x[9] = q[0];
    for (k = 0; k < 3; k++) x[10 + k] = R(c, i[9 + k]);
    for (k = 0; k < 4; k++) x[13 + k] = R(c, i[12 + k]);
}

static const char *string_of(const nm_instance *c, int i)
{
    return c->d.string[NM_MODEL.variables[i].string_slot];
}

/* multirotor.parameter_vector of the variables: thrust_curve by its number in
 * vehicles.THRUST_CURVES (checked before), aero 1.0 or 0.0 */
static void read_multirotor_parameters(const nm_instance *c, double *params)
{
    int i;
    for (i = 0; i < ASTF_MULTIROTOR_PARAMETERS; i++) {
        int v = c->ix.mr_params[i];
        switch (NM_MODEL.variables[v].type) {
        case NM_STRING:
            params[i] = strcmp(string_of(c, v), "quadratic") == 0 ? 0.0 : 1.0;
            break;
        case NM_BOOLEAN: params[i] = c->d.integer[v] ? 1.0 : 0.0; break;
        default: params[i] = R(c, v);
        }
    }
}

/* -- outputs -------------------------------------------------------------------------- */

static void controller_vector(const nm_instance *c, const double *params, const double *x,
                              double *out)
{
    double inputs[N_CONTROLLER_INPUTS], u[3], s[3];
    int i, k = 0;
    read_controller_inputs(c, inputs);
    astftsmc_controller_outputs(NM_MODEL.law, params, x, inputs, u, s);
    for (i = 0; i < 3; i++) out[k++] = u[i];
    if (NM_MODEL.sliding)
        for (i = 0; i < 3; i++) out[k++] = s[i];
    for (i = 0; i < NM_MODEL.n_state_outputs; i++) {
        const nm_state_output *so = &NM_MODEL.state_outputs[i];
        double v = x[so->state_index];
        if (so->transform == NM_SUPER_TWISTING_GAIN)
            v = astf_super_twisting_gain(v, params[c->ix.rho1], params[c->ix.eps]);
        else if (so->transform == NM_TWICE_EPS)
            v = 2.0 * params[c->ix.eps] * v;
        out[k++] = v;
    }
}

/* The output vector (each FMU's output_vector()): before initialization ends, from
 * the parameters and start values as they are; after, from the state, cached until
 * an input, the state or the time changes. */
static const double *outputs(nm_instance *c)
{
    nm_data *d = &c->d;
    double x[ASTF_MAX_STATE], angles[3], params[ASTFTSMC_MAX_PARAMETERS];
    double profiles[6 * ASTF_PROFILE_SIZE], h[12];
    int i;
    if (d->initialized && d->out_valid) return d->out;
    switch (NM_MODEL.kind) {
    case NM_PLANT:
        if (d->initialized) astftsmc_plant_outputs(d->x, d->out);
        else {
            for (i = 0; i < 6; i++) x[i] = R(c, c->ix.x0[i]);
            astftsmc_plant_outputs(x, d->out);
        }
        break;
    case NM_QUATERNION:
        if (d->initialized) astftsmc_quaternion_outputs(d->x, d->angles, d->out);
        else {
            quaternion_start(c, x, angles);
            astftsmc_quaternion_outputs(x, angles, d->out);
        }
        break;
    case NM_CONTROLLER:
        if (d->initialized) {
            controller_vector(c, d->params, d->x, d->out);
            memcpy(d->torque_out, d->out, sizeof d->torque_out);
            d->torque_out_valid = 1;
        } else {
            double meas[N_CONTROLLER_INPUTS];
            read_law_parameters(c, params);
            read_controller_inputs(c, meas);
            controller_start_state(c, meas, x);
            controller_vector(c, params, x, d->out);
        }
        break;
    case NM_DISTURBANCE:
        if (d->initialized) astftsmc_disturbance_outputs(d->time, d->profiles, d->out);
        else {
            read_profiles(c, profiles);
            astftsmc_disturbance_outputs(d->time, profiles, d->out);
        }
        break;
    case NM_REFERENCE:
        if (d->initialized) astftsmc_reference_outputs(d->time, d->harmonics, d->out);
        else {
            read_harmonics(c, h);
            astftsmc_reference_outputs(d->time, h, d->out);
        }
        break;
    case NM_MULTIROTOR:
        if (d->initialized) astftsmc_multirotor_outputs(d->x, d->angles, d->out);
        else {
            multirotor_start(c, x, angles);
            astftsmc_multirotor_outputs(x, angles, d->out);
        }
        break;
    case NM_MIXER: case NM_POSITION_LOOP: case NM_TRAJECTORY:
        nm_vehicle_outputs(c, d->out);
        break;
    }
    d->out_valid = d->initialized;
    return d->out;
}

/* -- parameter checks: the pythonfmu FMUs' messages, word for word ----------------- */

static void vproblem(problems *p, const char *fmt, va_list ap)
{
    char text[MESSAGE_SIZE];
    vsnprintf(text, sizeof text, fmt, ap);
    /* DeclaredSlave.refuse: each reason at error level, prefixed by the instance */
    nm_log(p->c, fmi2Error, "%s: %s", p->c->name, text);
    p->count++;
}

static void problem(problems *p, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vproblem(p, fmt, ap);
    va_end(ap);
}

static const char *rd(double v, char *buf)      /* repr(v), buf of 40 chars */
{
    py_repr_double(v, buf, 40);
    return buf;
}

static void check_positive_inertia(problems *p, nm_instance *c)
{
    static const char *const names[3] = {"Jxx", "Jyy", "Jzz"};
    char b[40];
    int i;
    for (i = 0; i < 3; i++)
        if (!(R(c, c->ix.J[i]) > 0.0))
            problem(p, "%s=%s must be a positive inertia", names[i], rd(R(c, c->ix.J[i]), b));
}

static void check_internal_step(problems *p, nm_instance *c)
{
    char b[40];
    double h = R(c, c->ix.internal_step);
    if (!(h > 0.0)) problem(p, "internal_step=%s must be positive", rd(h, b));
}

static void check_kernel(problems *p, nm_instance *c)
{
    /* "python" names the readable Python reference in the pythonfmu FMUs; a native
     * FMU has no Python and runs its C kernels for either value (they give the same
     * numbers, bit for bit where measured). */
    const char *k = c->d.string[NM_MODEL.variables[c->ix.kernel].string_slot];
    char b[NM_STRING_CAPACITY + 8];
    if (strcmp(k, "compiled") != 0 && strcmp(k, "python") != 0) {
        py_repr_string(k, b, sizeof b);
        problem(p, "kernel=%s must be 'compiled' or 'python'", b);
    }
}

static void gimbal_lock_message(nm_instance *c, double t, double theta, char *out,
                                size_t size)
{
    double cmin = R(c, c->ix.cos_theta_min);
    snprintf(out, size, "%s: gimbal lock at t=%.9g s: theta=%.9g rad, |cos(theta)|=%.6g "
             "< cos_theta_min=%.6g; the Euler-angle model is singular there", c->name, t,
             theta, fabs(cos(theta)), cmin);
}

static void check_plant(problems *p, nm_instance *c)
{
    char b[40], lock[MESSAGE_SIZE];
    double cmin, theta0;
    check_positive_inertia(p, c);
    check_internal_step(p, c);
    if (NM_MODEL.kind == NM_PLANT) {
        cmin = R(c, c->ix.cos_theta_min);
        if (!(0.0 <= cmin && cmin < 1.0))
            problem(p, "cos_theta_min=%s must be in [0, 1)", rd(cmin, b));
        theta0 = R(c, c->ix.x0[1]);
        if (fabs(cos(theta0)) < cmin) {
            gimbal_lock_message(c, 0.0, theta0, lock, sizeof lock);
            problem(p, "%s", lock);
        }
    }
    check_kernel(p, c);
}

static void check_non_negative(problems *p, nm_instance *c, int i)
{
    char b[40];
    double v = R(c, i);
    if (!(v >= 0.0))
        problem(p, "%s=%s must be a non-negative gain", NM_MODEL.variables[i].name, rd(v, b));
}

static void check_controller(problems *p, nm_instance *c)
{
    char b[40];
    int i, interpolation;
    const int *g = c->ix.gains;
    switch (NM_MODEL.law) {
    case 0: {   /* ASTFTSMC: control.gain_problems, then K1_*0 */
        double rho1 = R(c, find("rho1")), a = R(c, find("a"));
        if (!(0.5 < rho1 && rho1 < 1.0))
            problem(p, "rho1=%s must lie in (0.5, 1) so that rho2 = 2 rho1 - 1 is in (0, 1)",
                    rd(rho1, b));
        if (!(0.0 < a && a < 1.0))
            problem(p, "a=%s must lie in (0, 1) so that the surface exponent 1/a > 1",
                    rd(a, b));
        for (i = 0; i < NM_MODEL.n_gains; i++)
            if (strcmp(NM_MODEL.gains[i], "rho1") && strcmp(NM_MODEL.gains[i], "a"))
                check_non_negative(p, c, g[i]);
        check_positive_inertia(p, c);
        for (i = 0; i < 3; i++) check_non_negative(p, c, c->ix.start_gains[i]);
        if (strcmp(observer_torque(c), "commanded") != 0 &&
                strcmp(observer_torque(c), "applied") != 0) {
            char t[NM_STRING_CAPACITY + 8];
            py_repr_string(observer_torque(c), t, sizeof t);
            problem(p, "observer_torque=%s must be 'commanded' or 'applied'", t);
        }
        break;
    }
    case 1: {   /* ASTSMC */
        double rho1 = R(c, find("rho1"));
        if (!(0.5 < rho1 && rho1 < 1.0)) problem(p, "rho1=%s must lie in (0.5, 1)", rd(rho1, b));
        for (i = 0; i < NM_MODEL.n_gains; i++)
            if (strcmp(NM_MODEL.gains[i], "rho1")) check_non_negative(p, c, g[i]);
        for (i = 0; i < 3; i++) check_non_negative(p, c, c->ix.start_gains[i]);
        break;
    }
    case 2: {   /* ASTNTSMC: gains beta_*, p_over_q, then the adaptation */
        double pq = R(c, find("p_over_q"));
        if (!(1.0 < pq && pq < 2.0)) problem(p, "p_over_q=%s must lie in (1, 2)", rd(pq, b));
        for (i = 0; i < 3; i++) {
            double beta = R(c, g[i]);
            if (!(beta > 0.0))
                problem(p, "%s=%s must be positive", NM_MODEL.gains[i], rd(beta, b));
        }
        for (i = 4; i < NM_MODEL.n_gains; i++) check_non_negative(p, c, g[i]);
        for (i = 0; i < 3; i++) check_non_negative(p, c, c->ix.start_gains[i]);
        break;
    }
    default:    /* CascadedPID */
        for (i = 0; i < NM_MODEL.n_gains; i++) check_non_negative(p, c, g[i]);
    }
    /* ControllerSlave.exit_initialization_mode */
    check_positive_inertia(p, c);
    check_internal_step(p, c);
    interpolation = c->d.integer[c->ix.interpolation];
    if (interpolation < 0 || interpolation > 2)
        problem(p, "input_interpolation=%d must be 0, 1 or 2", interpolation);
    check_kernel(p, c);
}

static void check_disturbance(problems *p, nm_instance *c)
{
    int i, k, n;
    char list[MESSAGE_SIZE], b[40];
    for (i = 0; i < 6; i++) {
        const int *ix = c->ix.profile[i];
        n = c->d.integer[ix[9]];
        if (!(0 <= n && n <= 4)) {
            problem(p, "%s_schedule_n=%d must be in 0..4", OUTPUTS[i], n);
            continue;
        }
        for (k = 1; k < n; k++)
            if (R(c, ix[8 + 2 * (k + 1)]) <= R(c, ix[8 + 2 * k])) break;
        if (n > 1 && k < n) {
            size_t len = 0;
            len += (size_t)snprintf(list + len, sizeof list - len, "[");
            for (k = 1; k <= n; k++)
                len += (size_t)snprintf(list + len, sizeof list - len, "%s%s",
                                        k > 1 ? ", " : "", rd(R(c, ix[8 + 2 * k]), b));
            snprintf(list + len, sizeof list - len, "]");
            problem(p, "%s_schedule_t1..t%d=%s must increase", OUTPUTS[i], n, list);
        }
        if (R(c, ix[6]) != 0.0 && !(R(c, ix[7]) > 0.0))
            problem(p, "%s_noise_sample_time must be positive when %s_noise_std is not 0",
                    OUTPUTS[i], OUTPUTS[i]);
    }
    check_kernel(p, c);
}

/* Multirotor.exit_initialization_mode: the vehicle's preset, except what the host
 * set; 0 if there is no such vehicle (refused, with the reason logged). */
static int apply_preset(problems *p, nm_instance *c)
{
    const char *vehicle = string_of(c, NM_MODEL.preset_variable);
    char list[MESSAGE_SIZE], b[NM_STRING_CAPACITY + 8];
    size_t len = 0;
    int k, i;
    for (k = 0; k < NM_MODEL.n_presets; k++)
        if (strcmp(vehicle, NM_MODEL.preset_names[k]) == 0) break;
    if (k == NM_MODEL.n_presets) {
        for (i = 0; i < NM_MODEL.n_presets; i++) {
            py_repr_string(NM_MODEL.preset_names[i], b, sizeof b);
            len += (size_t)snprintf(list + len, sizeof list - len, "%s%s", i ? ", " : "", b);
        }
        py_repr_string(vehicle, b, sizeof b);
        problem(p, "vehicle=%s must be one of %s", b, list);
        return 0;
    }
    for (i = 0; i < NM_MODEL.n_preset_values; i++) {
        const nm_preset_value *pv = &NM_MODEL.preset_values[k * NM_MODEL.n_preset_values + i];
        const nm_variable *v = &NM_MODEL.variables[pv->variable];
        if (c->d.given[pv->variable]) continue;
        switch (v->type) {
        case NM_STRING:
            snprintf(c->d.string[v->string_slot], NM_STRING_CAPACITY, "%s", pv->string);
            break;
        case NM_REAL: c->d.real[pv->variable] = pv->real; break;
        default: c->d.integer[pv->variable] = pv->real != 0.0;
        }
    }
    return 1;
}

/* fmus/multirotor.py parameter_problems: the same checks in the same order */
static void check_multirotor(problems *p, nm_instance *c)
{
    static const char *const positive[6] = {"mass", "Ixx", "Iyy", "Izz", "tau_m",
                                            "internal_step"};
    static const char *const non_negative[9] = {"g", "c_Dx", "c_Dy", "c_Dz", "k_d", "k_z",
                                                "k_h", "k_flap", "rotor_speed_min"};
    char b[40], b2[40], b3[40], s[NM_STRING_CAPACITY + 8];
    int i, v, finite = 1;
    double low, high, x;
    const char *curve;
    for (i = 0; i < ASTF_MULTIROTOR_PARAMETERS + 17; i++) {
        v = i < ASTF_MULTIROTOR_PARAMETERS ? c->ix.mr_params[i]
            : i < ASTF_MULTIROTOR_PARAMETERS + 16 ? c->ix.mr_x0[i - ASTF_MULTIROTOR_PARAMETERS]
            : c->ix.internal_step;
        if (NM_MODEL.variables[v].type != NM_REAL || isfinite(R(c, v))) continue;
        problem(p, "%s=%s must be finite", NM_MODEL.variables[v].name, rd(R(c, v), b));
        finite = 0;
    }
    if (finite) {
        for (i = 0; i < 6; i++)
            if (!((x = R(c, find(positive[i]))) > 0.0))
                problem(p, "%s=%s must be positive", positive[i], rd(x, b));
        for (i = 0; i < 9; i++)
            if (!((x = R(c, find(non_negative[i]))) >= 0.0))
                problem(p, "%s=%s must be non-negative", non_negative[i], rd(x, b));
        low = R(c, find("rotor_speed_min"));
        high = R(c, find("rotor_speed_max"));
        if (!(high >= low))
            problem(p, "rotor_speed_max=%s must be at least rotor_speed_min=%s",
                    rd(high, b), rd(low, b2));
        for (i = 1; i <= 4; i++) {
            char name[32];
            snprintf(name, sizeof name, "rotor_direction_%d", i);
            x = R(c, find(name));
            if (!(x == 1.0 || x == -1.0)) problem(p, "%s=%s must be 1 or -1", name, rd(x, b));
            x = R(c, c->ix.mr_x0[11 + i]);
            if (!(low <= x && x <= high))
                problem(p, "rotor_speed0_%d=%s must be in [rotor_speed_min, "
                        "rotor_speed_max] = [%s, %s]", i, rd(x, b), rd(low, b2), rd(high, b3));
        }
        curve = string_of(c, find("thrust_curve"));
        if (strcmp(curve, "quadratic") != 0 && strcmp(curve, "rpm_polynomial") != 0) {
            py_repr_string(curve, s, sizeof s);
            problem(p, "thrust_curve=%s must be 'quadratic' or 'rpm_polynomial'", s);
        } else if (strcmp(curve, "quadratic") == 0 && !((x = R(c, find("k_eta"))) > 0.0))
            problem(p, "k_eta=%s must be positive (quadratic curve)", rd(x, b));
    }
    check_kernel(p, c);
}

/* -- for the vehicle kinds (vehicle_models.c, through nm_instance.h) --------------- */

int nm_find(const char *name) { return find(name); }
const char *nm_string_of(const nm_instance *c, int i) { return string_of(c, i); }
void nm_check_kernel(problems *p, nm_instance *c) { check_kernel(p, c); }
int nm_apply_preset(problems *p, nm_instance *c) { return apply_preset(p, c); }

void nm_problem(problems *p, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vproblem(p, fmt, ap);
    va_end(ap);
}

/* -- the FMI 2.0 API ---------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[])
{
    nm_instance *c = (nm_instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    c->logging_on = loggingOn ? 1 : 0;
    if (n == 0) {
        c->categories = LOG_WARNING | LOG_DISCARD | LOG_ERROR | LOG_FATAL | LOG_ALL;
        return fmi2OK;
    }
    c->categories = 0;
    for (i = 0; i < n; i++) {
        int k, found = 0;
        for (k = 1; k <= LOG_ALL; k <<= 1)
            if (categories[i] && strcmp(categories[i], category_name(k)) == 0) {
                c->categories |= k;
                found = 1;
            }
        if (!found) {
            c->categories |= LOG_ERROR;
            nm_log(c, fmi2Error, "%s: unknown log category %s", c->name,
                   categories[i] ? categories[i] : "(null)");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                              fmi2String fmuGUID, fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    nm_instance *c;
    (void)fmuResourceLocation;
    (void)visible;
    c = (nm_instance *)calloc(1, sizeof *c);
    if (!c) return NULL;
    c->name = (char *)malloc(strlen(instanceName ? instanceName : "") + 1);
    if (!c->name) { free(c); return NULL; }
    strcpy(c->name, instanceName ? instanceName : "");
    if (functions) c->callbacks = *functions;
    c->logging_on = loggingOn ? 1 : 0;
    c->categories = LOG_WARNING | LOG_DISCARD | LOG_ERROR | LOG_FATAL | LOG_ALL;
    if (fmuType != fmi2CoSimulation) {
        nm_log(c, fmi2Error, "%s: %s is a co-simulation FMU only", c->name,
               NM_MODEL.model_name);
        goto fail;
    }
    if (!fmuGUID || strcmp(fmuGUID, NM_MODEL.guid) != 0) {
        nm_log(c, fmi2Error, "%s: GUID %s is not this FMU's (%s)", c->name,
               fmuGUID ? fmuGUID : "(null)", NM_MODEL.guid);
        goto fail;
    }
    if (NM_MODEL.n_variables > NM_MAX_VARIABLES || build_index(c)) {
        nm_log(c, fmi2Fatal, "%s: the model table does not fit this wrapper", c->name);
        goto fail;
    }
    set_start_values(c);
    c->d.mode = MODE_INSTANTIATED;
    return c;
fail:
    free(c->name);
    free(c);
    return NULL;
}

void fmi2FreeInstance(fmi2Component comp)
{
    nm_instance *c = (nm_instance *)comp;
    if (!c) return;
    free(c->name);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    nm_instance *c = (nm_instance *)comp;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi2Error;
    if (c->d.mode != MODE_INSTANTIATED) {
        nm_log(c, fmi2Error, "%s: fmi2SetupExperiment is allowed only after "
               "fmi2Instantiate", c->name);
        return fmi2Error;
    }
    c->d.start_time = c->d.time = startTime;
    c->d.out_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    nm_instance *c = (nm_instance *)comp;
    if (!c) return fmi2Error;
    if (c->d.mode != MODE_INSTANTIATED) {
        nm_log(c, fmi2Error, "%s: fmi2EnterInitializationMode is allowed only after "
               "fmi2Instantiate or fmi2SetupExperiment", c->name);
        return fmi2Error;
    }
    c->d.mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    nm_instance *c = (nm_instance *)comp;
    nm_data *d;
    problems p;
    int i;
    if (!c) return fmi2Error;
    d = &c->d;
    if (d->mode != MODE_INITIALIZATION) {
        nm_log(c, fmi2Error, "%s: fmi2ExitInitializationMode outside initialization "
               "mode", c->name);
        return fmi2Error;
    }
    p.c = c;
    p.count = 0;
    switch (NM_MODEL.kind) {
    case NM_PLANT: case NM_QUATERNION: check_plant(&p, c); break;
    case NM_CONTROLLER: check_controller(&p, c); break;
    case NM_DISTURBANCE: check_disturbance(&p, c); break;
    case NM_MULTIROTOR:
        if (apply_preset(&p, c)) check_multirotor(&p, c);
        break;
    case NM_MIXER: case NM_POSITION_LOOP: case NM_TRAJECTORY:
        nm_vehicle_check(&p, c);
        break;
    default: check_kernel(&p, c);
    }
    if (p.count) {
        nm_log(c, fmi2Error, "%s: parameters refused (reasons logged)", c->name);
        d->mode = MODE_ERROR;
        return fmi2Error;
    }
    switch (NM_MODEL.kind) {
    case NM_PLANT:
        for (i = 0; i < 6; i++) d->x[i] = R(c, c->ix.x0[i]);
        read_J(c, d->J);
        break;
    case NM_QUATERNION:
        quaternion_start(c, d->x, d->angles);
        read_J(c, d->J);
        break;
    case NM_CONTROLLER: {
        double inputs[N_CONTROLLER_INPUTS];
        read_law_parameters(c, d->params);
        read_controller_inputs(c, inputs);
        controller_start_state(c, inputs, d->x);
        memcpy(d->last_inputs, inputs, sizeof inputs);
        d->t_last = d->start_time;
        break;
    }
    case NM_DISTURBANCE: read_profiles(c, d->profiles); break;
    case NM_REFERENCE: read_harmonics(c, d->harmonics); break;
    case NM_MULTIROTOR:
        read_multirotor_parameters(c, d->mr_params);
        multirotor_start(c, d->x, d->angles);
        break;
    case NM_MIXER: case NM_POSITION_LOOP: case NM_TRAJECTORY: nm_vehicle_start(c); break;
    }
    d->initialized = 1;
    d->out_valid = 0;
    d->mode = MODE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    nm_instance *c = (nm_instance *)comp;
    if (!c) return fmi2Error;
    c->d.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    nm_instance *c = (nm_instance *)comp;
    if (!c) return fmi2Error;
    memset(&c->d, 0, sizeof c->d);
    set_start_values(c);
    c->d.mode = MODE_INSTANTIATED;
    return fmi2OK;
}

/* -- get and set ---------------------------------------------------------------------- */

static int check_vr(nm_instance *c, fmi2ValueReference vr, int type, const char *call)
{
    static const char *const types[4] = {"Real", "Integer", "Boolean", "String"};
    if (vr >= (fmi2ValueReference)NM_MODEL.n_variables) {
        nm_log(c, fmi2Error, "%s: %s: no variable has value reference %u", c->name, call,
               (unsigned)vr);
        return 0;
    }
    if (NM_MODEL.variables[vr].type != type) {
        nm_log(c, fmi2Error, "%s: %s: %s (value reference %u) is not a %s", c->name, call,
               NM_MODEL.variables[vr].name, (unsigned)vr, types[type]);
        return 0;
    }
    return 1;
}

static int settable(nm_instance *c, fmi2ValueReference vr, const char *call)
{
    const nm_variable *v = &NM_MODEL.variables[vr];
    int mode = c->d.mode;
    if (v->causality == NM_OUTPUT) {
        nm_log(c, fmi2Error, "%s: %s: %s is an output", c->name, call, v->name);
        return 0;
    }
    if (v->causality == NM_PARAMETER && mode != MODE_INSTANTIATED &&
            mode != MODE_INITIALIZATION) {
        nm_log(c, fmi2Error, "%s: %s: the fixed parameter %s can only be set before "
               "fmi2ExitInitializationMode", c->name, call, v->name);
        return 0;
    }
    if (mode == MODE_TERMINATED || mode == MODE_ERROR) {
        nm_log(c, fmi2Error, "%s: %s after the FMU %s", c->name, call,
               mode == MODE_ERROR ? "failed" : "terminated");
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    nm_instance *c = (nm_instance *)comp;
    const double *out = NULL;
    size_t i;
    if (!c) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const nm_variable *v;
        if (!check_vr(c, vr[i], NM_REAL, "fmi2GetReal")) return fmi2Error;
        v = &NM_MODEL.variables[vr[i]];
        if (v->output_index >= 0) {
            if (!out) out = outputs(c);
            value[i] = out[v->output_index];
        } else
            value[i] = c->d.real[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    nm_instance *c = (nm_instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!check_vr(c, vr[i], NM_INTEGER, "fmi2GetInteger")) return fmi2Error;
        value[i] = c->d.integer[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    nm_instance *c = (nm_instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!check_vr(c, vr[i], NM_BOOLEAN, "fmi2GetBoolean")) return fmi2Error;
        value[i] = c->d.integer[vr[i]] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    nm_instance *c = (nm_instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!check_vr(c, vr[i], NM_STRING, "fmi2GetString")) return fmi2Error;
        value[i] = c->d.string[NM_MODEL.variables[vr[i]].string_slot];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    nm_instance *c = (nm_instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!check_vr(c, vr[i], NM_REAL, "fmi2SetReal") || !settable(c, vr[i], "fmi2SetReal"))
            return fmi2Error;
        c->d.real[vr[i]] = value[i];
        c->d.given[vr[i]] = 1;
    }
    c->d.out_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    nm_instance *c = (nm_instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!check_vr(c, vr[i], NM_INTEGER, "fmi2SetInteger") ||
                !settable(c, vr[i], "fmi2SetInteger"))
            return fmi2Error;
        c->d.integer[vr[i]] = value[i];
        c->d.given[vr[i]] = 1;
    }
    c->d.out_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    nm_instance *c = (nm_instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!check_vr(c, vr[i], NM_BOOLEAN, "fmi2SetBoolean") ||
                !settable(c, vr[i], "fmi2SetBoolean"))
            return fmi2Error;
        c->d.integer[vr[i]] = value[i] ? 1 : 0;
        c->d.given[vr[i]] = 1;
    }
    c->d.out_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    nm_instance *c = (nm_instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const char *s = value[i] ? value[i] : "";
        if (!check_vr(c, vr[i], NM_STRING, "fmi2SetString") ||
                !settable(c, vr[i], "fmi2SetString"))
            return fmi2Error;
        if (strlen(s) >= NM_STRING_CAPACITY) {
            nm_log(c, fmi2Error, "%s: fmi2SetString: the value of %s is longer than %d "
                   "bytes", c->name, NM_MODEL.variables[vr[i]].name, NM_STRING_CAPACITY - 1);
            return fmi2Error;
        }
        strcpy(c->d.string[NM_MODEL.variables[vr[i]].string_slot], s);
        c->d.given[vr[i]] = 1;
    }
    c->d.out_valid = 0;
    return fmi2OK;
}

/* -- stepping ------------------------------------------------------------------------ */

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    nm_instance *c = (nm_instance *)comp;
    nm_data *d;
    double t = currentCommunicationPoint, h = communicationStepSize;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    d = &c->d;
    if (d->mode != MODE_STEP) {
        nm_log(c, fmi2Error, "%s: fmi2DoStep outside step mode", c->name);
        return fmi2Error;
    }
    switch (NM_MODEL.kind) {
    case NM_PLANT: {
        double x[6], u[9], lock[2];
        int i;
        if (d->stopped) {
            nm_log(c, fmi2Error, "%s", d->stop_reason);
            return fmi2Discard;
        }
        for (i = 0; i < 9; i++) u[i] = R(c, c->ix.plant_inputs[i]);
        memcpy(x, d->x, sizeof x);
        if (astftsmc_plant_step(x, u, u + 3, u + 6, d->J, t, h, R(c, c->ix.internal_step),
                                R(c, c->ix.cos_theta_min), lock)) {
            /* discard the step: the outputs stay those of t, every later step is
             * refused */
            gimbal_lock_message(c, lock[0], lock[1], d->stop_reason, sizeof d->stop_reason);
            d->stopped = 1;
            nm_log(c, fmi2Error, "%s", d->stop_reason);
            return fmi2Discard;
        }
        memcpy(d->x, x, sizeof x);
        break;
    }
    case NM_QUATERNION: {
        double u[9];
        int i;
        for (i = 0; i < 9; i++) u[i] = R(c, c->ix.plant_inputs[i]);
        astftsmc_quaternion_step(d->x, d->angles, u, u + 3, u + 6, d->J, h,
                                 R(c, c->ix.internal_step));
        break;
    }
    case NM_CONTROLLER: {
        double current[N_CONTROLLER_INPUTS];
        read_controller_inputs(c, current);
        /* the torque held over the step: the one last output (ControllerSlave.do_step) */
        if (astftsmc_controller_step(NM_MODEL.law, d->params, d->x, d->last_inputs, current,
                                     d->integer[c->ix.interpolation], t, d->t_last, h,
                                     R(c, c->ix.internal_step),
                                     d->torque_out_valid ? d->torque_out : NULL)) {
            nm_log(c, fmi2Fatal, "%s: the controller kernel refused law %d", c->name,
                   NM_MODEL.law);
            d->mode = MODE_ERROR;
            return fmi2Fatal;
        }
        memcpy(d->last_inputs, current, sizeof current);
        d->t_last = t;
        d->torque_out_valid = 0;
        break;
    }
    case NM_MULTIROTOR: {
        double u[10];
        int i;
        for (i = 0; i < 10; i++) u[i] = R(c, c->ix.mr_inputs[i]);
        astftsmc_multirotor_step(d->x, d->angles, u, u + 4, u + 7, d->mr_params, h,
                                 R(c, c->ix.internal_step));
        break;
    }
    case NM_MIXER: case NM_POSITION_LOOP: case NM_TRAJECTORY: nm_vehicle_step(c, t, h); break;
    default:    /* signals of time */
        d->time = t + h;
    }
    d->out_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    nm_instance *c = (nm_instance *)comp;
    if (c) nm_log(c, fmi2Error, "%s: fmi2CancelStep: steps are synchronous", c->name);
    return fmi2Error;
}

static fmi2Status no_status(fmi2Component comp, const char *call)
{
    nm_instance *c = (nm_instance *)comp;
    if (c) nm_log(c, fmi2Discard, "%s: %s: no such status (steps are synchronous)",
                  c->name, call);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                fmi2Integer *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                fmi2Boolean *value)
{
    if (s == fmi2Terminated && value) {      /* this FMU never asks to terminate */
        *value = fmi2False;
        return fmi2OK;
    }
    return no_status(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                               fmi2String *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStringStatus");
}

static fmi2Status unsupported(fmi2Component comp, const char *call)
{
    nm_instance *c = (nm_instance *)comp;
    if (c) nm_log(c, fmi2Error, "%s: %s is not supported", c->name, call);
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vu[],
                                        size_t nu, const fmi2ValueReference vk[],
                                        size_t nk, const fmi2Real dvk[], fmi2Real dvu[])
{
    (void)vu; (void)nu; (void)vk; (void)nk; (void)dvk; (void)dvu;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* -- FMU state: a copy of nm_data ------------------------------------------------------ */

#define STATE_MAGIC "astftsmc-native-state-1"

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    nm_instance *c = (nm_instance *)comp;
    nm_data *copy;
    if (!c || !state) return fmi2Error;
    copy = (nm_data *)(*state ? *state : malloc(sizeof *copy));
    if (!copy) {
        nm_log(c, fmi2Error, "%s: fmi2GetFMUstate: out of memory", c->name);
        return fmi2Error;
    }
    memcpy(copy, &c->d, sizeof *copy);
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state)
{
    nm_instance *c = (nm_instance *)comp;
    if (!c || !state) return fmi2Error;
    memcpy(&c->d, state, sizeof c->d);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    (void)comp;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

static size_t serialized_size(void)
{
    return sizeof STATE_MAGIC + strlen(NM_MODEL.guid) + 1 + sizeof(nm_data);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size)
{
    (void)comp; (void)state;
    *size = serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state,
                                 fmi2Byte serialized[], size_t size)
{
    nm_instance *c = (nm_instance *)comp;
    size_t k = strlen(NM_MODEL.guid) + 1;
    if (!c || !state) return fmi2Error;
    if (size < serialized_size()) {
        nm_log(c, fmi2Error, "%s: fmi2SerializeFMUstate: %u bytes are too few", c->name,
               (unsigned)size);
        return fmi2Error;
    }
    memcpy(serialized, STATE_MAGIC, sizeof STATE_MAGIC);
    memcpy(serialized + sizeof STATE_MAGIC, NM_MODEL.guid, k);
    memcpy(serialized + sizeof STATE_MAGIC + k, state, sizeof(nm_data));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serialized[],
                                   size_t size, fmi2FMUstate *state)
{
    nm_instance *c = (nm_instance *)comp;
    size_t k = strlen(NM_MODEL.guid) + 1;
    nm_data *copy;
    if (!c || !state) return fmi2Error;
    if (size != serialized_size() || memcmp(serialized, STATE_MAGIC, sizeof STATE_MAGIC) ||
            memcmp(serialized + sizeof STATE_MAGIC, NM_MODEL.guid, k)) {
        nm_log(c, fmi2Error, "%s: fmi2DeSerializeFMUstate: not a state of this FMU (%s)",
               c->name, NM_MODEL.guid);
        return fmi2Error;
    }
    copy = (nm_data *)(*state ? *state : malloc(sizeof *copy));
    if (!copy) return fmi2Error;
    memcpy(copy, serialized + sizeof STATE_MAGIC + k, sizeof *copy);
    *state = copy;
    return fmi2OK;
}
