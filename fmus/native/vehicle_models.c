/* The vehicle stack's model kinds of the native FMUs: Mixer, PositionLoop and
 * Trajectory. Each does what its pythonfmu FMU does (fmus/mixer.py,
 * fmus/position_loop.py, fmus/trajectory.py) around the same kernels (csrc/mixer.c,
 * flatness.c, trajectories.c): the same tables built from the parameters with the
 * Python operations in their order (astftsmc.mixer.Mixer.table, the flat parameters
 * of PositionLoop._parameters, trajectories.table), the same refusals with the same
 * messages, the same outputs before initialization ends (from the parameters as set,
 * the vehicle's set applied).
 *
 * Trajectory's kind "minsnap" is not here: its minimum-snap solver
 * (trajectories.MinSnap, an active-set QP solved when initialization ends) is Python
 * only; the native Trajectory refuses it and says to use the pythonfmu one.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "nm_instance.h"
#include "pyformat.h"

/* Mixer: vx slots */
enum { MX_X = 0, MX_Y = 4, MX_D = 8, MX_CURVE = 12, MX_KETA = 13, MX_KM = 14,
       MX_THRUST = 15, MX_TORQUE = 18, MX_SMIN = 21, MX_SMAX = 22, MX_IN = 23,
       MX_END = 27 };
/* PositionLoop: vx slots; inputs x .. vz, then trajectories.OUTPUTS */
enum { PL_MASS = 0, PL_KP = 1, PL_KD = 4, PL_DERIVATIVES = 7, PL_OMEGA = 8,
       PL_ZETA = 9, PL_STEP = 10, PL_IN = 11, PL_END = 35 };
/* Trajectory: vx slots */
enum { TR_KIND = 0, TR_YAW = 1, TR_HOVER = 2, TR_STEP_TIME = 5, TR_STEP0 = 6,
       TR_STEP1 = 9, TR_CENTER = 12, TR_RADIUS = 15, TR_FREQ = 18, TR_LISSAJOUS = 21,
       TR_END = 29 };
/* PositionLoop's flat parameters: params[7] is the mode (step_kernels.POSITION_*) */
enum { PL_N_PARAMS = 10, PL_MODE = 7 };

static const char *const PL_INPUTS[24] = {
    "x", "y", "z", "vx", "vy", "vz", "x_ref", "y_ref", "z_ref", "vx_ref", "vy_ref",
    "vz_ref", "ax_ref", "ay_ref", "az_ref", "jx_ref", "jy_ref", "jz_ref", "sx_ref",
    "sy_ref", "sz_ref", "yaw_ref", "dyaw_ref", "ddyaw_ref"};
/* fmus/trajectory.py KINDS and _LISSAJOUS */
static const char *const KINDS[5] = {"hover", "step", "circle", "lissajous", "minsnap"};
static const char *const LISSAJOUS[8] = {"A", "B", "a", "b", "delta", "x_offset",
                                         "y_offset", "height"};
static const char *const XYZ[3] = {"x", "y", "z"};
/* vehicles.RPM_PER_RAD_S; mixer.PIVOT_MIN */
static const double rpm_per_rad_s = 60.0 / (2.0 * ASTF_PI);
static const double pivot_min = 1e-12;

static double R(const nm_instance *c, int i) { return c->d.real[i]; }

static const char *rd(double v, char *buf)      /* repr(v), buf of 40 chars */
{
    py_repr_double(v, buf, 40);
    return buf;
}

/* 1 if the variable fmt % (a, k) is missing, else its index in *slot */
static int put(int *slot, const char *fmt, const char *a, int k)
{
    char name[64];
    snprintf(name, sizeof name, fmt, a, k);
    *slot = nm_find(name);
    return *slot < 0;
}

static int index_mixer(int *v)
{
    static const char *const single[5] = {"thrust_curve", "k_eta", "k_m",
                                          "rotor_speed_min", "rotor_speed_max"};
    static const int slots[5] = {MX_CURVE, MX_KETA, MX_KM, MX_SMIN, MX_SMAX};
    static const char *const inputs[4] = {"thrust", "u_phi", "u_theta", "u_psi"};
    int i, bad = 0;
    for (i = 0; i < 4; i++) {
        bad |= put(v + MX_X + i, "%s_%d", "rotor_x", i + 1);
        bad |= put(v + MX_Y + i, "%s_%d", "rotor_y", i + 1);
        bad |= put(v + MX_D + i, "%s_%d", "rotor_direction", i + 1);
        bad |= put(v + MX_IN + i, "%s", inputs[i], 0);
    }
    for (i = 0; i < 3; i++) {
        bad |= put(v + MX_THRUST + i, "%s_%d", "rpm2thrust", i);
        bad |= put(v + MX_TORQUE + i, "%s_%d", "rpm2torque", i);
    }
    for (i = 0; i < 5; i++) bad |= put(v + slots[i], "%s", single[i], 0);
    return bad;
}

static int index_position_loop(int *v)
{
    int i, bad = 0;
    bad |= put(v + PL_MASS, "%s", "mass", 0);
    for (i = 0; i < 3; i++) {
        bad |= put(v + PL_KP + i, "kp_%s", XYZ[i], 0);
        bad |= put(v + PL_KD + i, "kd_%s", XYZ[i], 0);
    }
    bad |= put(v + PL_DERIVATIVES, "%s", "derivatives", 0);
    bad |= put(v + PL_OMEGA, "%s", "filter_omega", 0);
    bad |= put(v + PL_ZETA, "%s", "filter_zeta", 0);
    bad |= put(v + PL_STEP, "%s", "internal_step", 0);
    for (i = 0; i < 24; i++) bad |= put(v + PL_IN + i, "%s", PL_INPUTS[i], 0);
    return bad;
}

static int index_trajectory(int *v)
{
    int i, bad = 0;
    bad |= put(v + TR_KIND, "%s", "kind", 0);
    bad |= put(v + TR_YAW, "%s", "yaw", 0);
    bad |= put(v + TR_STEP_TIME, "%s", "step_time", 0);
    for (i = 0; i < 3; i++) {
        bad |= put(v + TR_HOVER + i, "hover_%s", XYZ[i], 0);
        bad |= put(v + TR_STEP0 + i, "step_%s0", XYZ[i], 0);
        bad |= put(v + TR_STEP1 + i, "step_%s1", XYZ[i], 0);
        bad |= put(v + TR_CENTER + i, "circle_center_%s", XYZ[i], 0);
        bad |= put(v + TR_RADIUS + i, "circle_radius_%s", XYZ[i], 0);
        bad |= put(v + TR_FREQ + i, "circle_freq_%s", XYZ[i], 0);
    }
    for (i = 0; i < 8; i++) bad |= put(v + TR_LISSAJOUS + i, "lissajous_%s", LISSAJOUS[i], 0);
    return bad;
}

int nm_vehicle_index(nm_instance *c)
{
    switch (NM_MODEL.kind) {
    case NM_MIXER: return index_mixer(c->ix.vx) || NM_MODEL.preset_variable < 0;
    case NM_POSITION_LOOP:
        return index_position_loop(c->ix.vx) || NM_MODEL.preset_variable < 0;
    case NM_TRAJECTORY: return index_trajectory(c->ix.vx);
    default: return 1;
    }
}

/* A copy of the instance that logs nothing, with the vehicle's set applied (what the
 * twins' vehicle_constants() give before initialization ends); 0 if the set is
 * unknown (the copy keeps the values as they stand). */
static int silent_copy(const nm_instance *c, nm_instance *tmp, problems *q)
{
    *tmp = *c;
    tmp->logging_on = 0;
    q->c = tmp;
    q->count = 0;
    return NM_MODEL.preset_variable < 0 || nm_apply_preset(q, tmp);
}

/* -- Mixer: astftsmc.mixer ------------------------------------------------------------ */

typedef struct {
    double x[4], y[4], d[4], k_eta, k_m, speed_min, speed_max, thrust[3], torque[3];
    int polynomial;                      /* arguments(): thrust_curve "rpm_polynomial" */
} mixer_constants;

static void mixer_read(const nm_instance *c, mixer_constants *m)
{
    const int *v = c->ix.vx;
    int i;
    for (i = 0; i < 4; i++) {
        m->x[i] = R(c, v[MX_X + i]);
        m->y[i] = R(c, v[MX_Y + i]);
        m->d[i] = R(c, v[MX_D + i]);
    }
    for (i = 0; i < 3; i++) {
        m->thrust[i] = R(c, v[MX_THRUST + i]);
        m->torque[i] = R(c, v[MX_TORQUE + i]);
    }
    m->k_eta = R(c, v[MX_KETA]);
    m->k_m = R(c, v[MX_KM]);
    m->speed_min = R(c, v[MX_SMIN]);
    m->speed_max = R(c, v[MX_SMAX]);
    m->polynomial = strcmp(nm_string_of(c, v[MX_CURVE]), "rpm_polynomial") == 0;
}

/* mixer.solve: Gaussian elimination with partial pivoting, Python's operations in
 * their order (max() keeps the first of equal pivots; "if f:" skips a zero factor;
 * sum() starts from 0); -1 if a pivot is not above pivot_min times the largest
 * entry. */
static int solve4(const double m[4][4], const double rhs[4], double x[4])
{
    double a[4][5], scale = 0.0, tmp[5];
    int i, j, col, r, pivot;
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++) {
            a[i][j] = m[i][j];
            if (fabs(a[i][j]) > scale) scale = fabs(a[i][j]);
        }
        a[i][4] = rhs[i];
    }
    if (scale == 0.0) scale = 1.0;
    for (col = 0; col < 4; col++) {
        for (pivot = col, r = col + 1; r < 4; r++)
            if (fabs(a[r][col]) > fabs(a[pivot][col])) pivot = r;
        if (!(fabs(a[pivot][col]) > pivot_min * scale)) return -1;
        memcpy(tmp, a[col], sizeof tmp);
        memcpy(a[col], a[pivot], sizeof tmp);
        memcpy(a[pivot], tmp, sizeof tmp);
        for (r = col + 1; r < 4; r++) {
            double f = a[r][col] / a[col][col];
            if (f != 0.0)
                for (j = col; j < 5; j++) a[r][j] -= f * a[col][j];
        }
    }
    for (r = 3; r >= 0; r--) {
        double s = 0.0;
        for (j = r + 1; j < 4; j++) s = s + a[r][j] * x[j];
        x[r] = (a[r][4] - s) / a[r][r];
    }
    return 0;
}

/* mixer.inverse_columns(mixer.wrench_matrix(x, y, d, k_eta, k_m)) */
static int inverse_columns(const mixer_constants *m, double k_eta, double k_m,
                           double columns[4][4])
{
    double a[4][4], e[4];
    int i, k;
    for (i = 0; i < 4; i++) {
        a[0][i] = k_eta;
        a[1][i] = k_eta * m->y[i];
        a[2][i] = -k_eta * m->x[i];
        a[3][i] = k_m * m->d[i];
    }
    for (k = 0; k < 4; k++) {
        for (i = 0; i < 4; i++) e[i] = i == k ? 1.0 : 0.0;
        if (solve4((const double (*)[4])a, e, columns[k])) return -1;
    }
    return 0;
}

static double polynomial(const double c[3], double n)
{
    return c[0] + c[1] * n + c[2] * (n * n);
}

/* mixer._polynomial_problems */
static void polynomial_problems(problems *p, const mixer_constants *m)
{
    char b[3][40];
    int i;
    for (i = 0; i < 3; i++)
        if (!isfinite(m->thrust[i]) || !isfinite(m->torque[i])) {
            nm_problem(p, "the rpm2thrust and rpm2torque coefficients must be finite");
            return;
        }
    if (!(m->thrust[2] > 0 &&
          m->thrust[1] + 2.0 * m->thrust[2] * m->speed_min * rpm_per_rad_s > 0)) {
        for (i = 0; i < 3; i++) py_repr_double(m->thrust[i], b[i], 40);
        nm_problem(p, "rpm2thrust = (%s, %s, %s) must increase from rotor_speed_min on "
                   "(rpm2thrust_2 > 0, rpm2thrust_1 + 2 rpm2thrust_2 n_min > 0): the "
                   "mixer inverts it", b[0], b[1], b[2]);
    }
}

/* mixer.problems, in its order */
static void mixer_problems(problems *p, const mixer_constants *m)
{
    static const char *const names[2] = {"k_eta", "k_m"};
    double gains[2], columns[4][4];
    char b[4][40];
    int i, before = p->count;
    gains[0] = m->k_eta, gains[1] = m->k_m;
    for (i = 0; i < 2; i++)
        if (!(isfinite(gains[i]) && gains[i] > 0))
            nm_problem(p, "%s=%s must be positive", names[i], rd(gains[i], b[0]));
    if (!(isfinite(m->speed_min) && m->speed_min >= 0))
        nm_problem(p, "rotor_speed_min=%s must be >= 0", rd(m->speed_min, b[0]));
    if (!(isfinite(m->speed_max) && m->speed_max > m->speed_min))
        nm_problem(p, "rotor_speed_max=%s must be > rotor_speed_min", rd(m->speed_max, b[0]));
    for (i = 0; i < 4; i++)
        if (!(m->d[i] == 1.0 || m->d[i] == -1.0))
            nm_problem(p, "rotor_direction_%d=%s must be 1 or -1", i + 1, rd(m->d[i], b[0]));
    for (i = 0; i < 4; i++)
        if (!isfinite(m->x[i]) || !isfinite(m->y[i])) break;
    if (i < 4) nm_problem(p, "rotor positions must be finite");
    if (m->polynomial && p->count == before) polynomial_problems(p, m);
    if (p->count > before) return;
    if (inverse_columns(m, m->k_eta, m->k_m, columns)) {
        nm_problem(p, "the rotor positions and directions give no independent thrust, "
                   "roll, pitch and yaw (the allocation matrix is singular)");
        return;
    }
    for (i = 0; i < 4; i++) if (!(columns[0][i] > 0)) break;
    if (i < 4) {
        for (i = 0; i < 4; i++) py_repr_double(columns[0][i], b[i], 40);
        nm_problem(p, "pure collective thrust must speed up every rotor (A^-1's thrust "
                   "column is [%s, %s, %s, %s]): the priority rule needs it", b[0], b[1],
                   b[2], b[3]);
    }
}

/* mixer.Mixer(...).table(): ASTF_MIXER_TABLE doubles (checked constants) */
static void mixer_table(const mixer_constants *m, double *t)
{
    double columns[4][4], low, high;
    int i, k;
    if (!m->polynomial) {
        inverse_columns(m, m->k_eta, m->k_m, columns);
        low = pow(m->speed_min, 2.0);
        high = pow(m->speed_max, 2.0);
    } else {
        double n_min = m->speed_min * rpm_per_rad_s, n_max = m->speed_max * rpm_per_rad_s;
        low = polynomial(m->thrust, n_min);
        high = polynomial(m->thrust, n_max);
        inverse_columns(m, 1.0, (polynomial(m->torque, n_max) - polynomial(m->torque, n_min))
                        / (high - low), columns);
    }
    for (k = 0; k < 4; k++)
        for (i = 0; i < 4; i++) t[4 * k + i] = columns[k][i];
    t[16] = low, t[17] = high, t[18] = m->polynomial ? 1.0 : 0.0;
    for (i = 0; i < 3; i++) {
        t[19 + i] = m->polynomial ? m->thrust[i] : 0.0;
        t[22 + i] = m->polynomial ? m->torque[i] : 0.0;
    }
    for (i = 0; i < 4; i++) t[25 + i] = m->d[i];
    t[29] = m->speed_min, t[30] = m->speed_max;
}

/* Mixer.exit_initialization_mode: the vehicle set, the curve, then the rest */
static void check_mixer(problems *p, nm_instance *c)
{
    const char *curve = nm_string_of(c, c->ix.vx[MX_CURVE]);
    char b[NM_STRING_CAPACITY + 8];
    mixer_constants m;
    if (!nm_apply_preset(p, c)) return;
    if (strcmp(curve, "quadratic") != 0 && strcmp(curve, "rpm_polynomial") != 0) {
        py_repr_string(curve, b, sizeof b);
        nm_problem(p, "thrust_curve=%s must be 'quadratic' or 'rpm_polynomial'", b);
        return;
    }
    mixer_read(c, &m);
    mixer_problems(p, &m);
    nm_check_kernel(p, c);
}

static void mixer_outputs(nm_instance *c, double out[5])
{
    double command[4], table[ASTF_MIXER_TABLE];
    const double *t = c->d.table;
    int i;
    for (i = 0; i < 4; i++) command[i] = R(c, c->ix.vx[MX_IN + i]);
    if (!c->d.initialized) {             /* Mixer.output_vector: the parameters as set */
        nm_instance tmp;
        problems q;
        mixer_constants m;
        int known = silent_copy(c, &tmp, &q);
        mixer_read(&tmp, &m);
        if (known) mixer_problems(&q, &m);
        if (!known || q.count) {
            for (i = 0; i < 5; i++) out[i] = 0.0;
            return;
        }
        mixer_table(&m, table);
        t = table;
    }
    astftsmc_mixer_outputs(t, command, out);
}

/* -- PositionLoop: astftsmc.flatness --------------------------------------------------- */

static void position_inputs(const nm_instance *c, double in[24])
{
    int i;
    for (i = 0; i < 24; i++) in[i] = R(c, c->ix.vx[PL_IN + i]);
}

/* PositionLoop._parameters: mass, kp, kd, mode (1.0 "filter", else 0.0), omega, zeta */
static void position_parameters(const nm_instance *c, double params[PL_N_PARAMS])
{
    const int *v = c->ix.vx;
    int i;
    params[0] = R(c, v[PL_MASS]);
    for (i = 0; i < 3; i++) {
        params[1 + i] = R(c, v[PL_KP + i]);
        params[4 + i] = R(c, v[PL_KD + i]);
    }
    params[PL_MODE] = strcmp(nm_string_of(c, v[PL_DERIVATIVES]), "filter") == 0 ? 1.0 : 0.0;
    params[8] = R(c, v[PL_OMEGA]);
    params[9] = R(c, v[PL_ZETA]);
}

/* PositionLoop.exit_initialization_mode: the vehicle set, then flatness.gain_problems
 * and the rest */
static void check_position_loop(problems *p, nm_instance *c)
{
    static const char *const positive[3] = {"filter_omega", "filter_zeta", "internal_step"};
    static const int slots[3] = {PL_OMEGA, PL_ZETA, PL_STEP};
    const int *v = c->ix.vx;
    const char *mode = nm_string_of(c, v[PL_DERIVATIVES]);
    char b[NM_STRING_CAPACITY + 8];
    double x;
    int i, k;
    if (!nm_apply_preset(p, c)) return;
    if (!(isfinite(x = R(c, v[PL_MASS])) && x > 0))
        nm_problem(p, "mass=%s must be positive", rd(x, b));
    for (k = 0; k < 2; k++)
        for (i = 0; i < 3; i++)
            if (!(isfinite(x = R(c, v[(k ? PL_KD : PL_KP) + i])) && x >= 0))
                nm_problem(p, "%s_%s=%s must be finite and >= 0", k ? "kd" : "kp", XYZ[i],
                           rd(x, b));
    if (strcmp(mode, "flatness") != 0 && strcmp(mode, "filter") != 0) {
        py_repr_string(mode, b, sizeof b);
        nm_problem(p, "derivatives=%s must be 'flatness' or 'filter'", b);
    }
    for (i = 0; i < 3; i++)
        if (!(isfinite(x = R(c, v[slots[i]])) && x > 0))
            nm_problem(p, "%s=%s must be positive", positive[i], rd(x, b));
    nm_check_kernel(p, c);
}

static void start_position_loop(nm_instance *c)
{
    double in[24];
    position_parameters(c, c->d.table);
    position_inputs(c, in);
    if (c->d.table[PL_MODE] == 1.0) astftsmc_position_loop_start(c->d.table, in, c->d.x);
}

static void position_outputs(nm_instance *c, double out[10])
{
    double in[24], params[PL_N_PARAMS], x[4];
    position_inputs(c, in);
    if (c->d.initialized) {
        astftsmc_position_loop_outputs(c->d.table, in, c->d.x, out);
        return;
    }
    {                                    /* the parameters as set, the filter at rest */
        nm_instance tmp;
        problems q;
        silent_copy(c, &tmp, &q);
        position_parameters(&tmp, params);
    }
    memset(x, 0, sizeof x);
    if (params[PL_MODE] == 1.0) astftsmc_position_loop_start(params, in, x);
    astftsmc_position_loop_outputs(params, in, x, out);
}

/* -- Trajectory: astftsmc.trajectories -------------------------------------------------- */

static void triple(const nm_instance *c, int slot, double *out)
{
    int i;
    for (i = 0; i < 3; i++) out[i] = R(c, c->ix.vx[slot + i]);
}

/* Trajectory._build: 1 and the table (trajectories.table), else 0 with the reasons */
static int trajectory_table(problems *p, const nm_instance *c, double *t)
{
    const char *kind = nm_string_of(c, c->ix.vx[TR_KIND]);
    char b[NM_STRING_CAPACITY + 8];
    int k, i, before = p->count;
    for (k = 0; k < 5 && strcmp(kind, KINDS[k]) != 0; k++) {}
    if (k == 5) {
        py_repr_string(kind, b, sizeof b);
        nm_problem(p, "kind=%s must be one of 'hover', 'step', 'circle', 'lissajous', "
                   "'minsnap'", b);
        return 0;
    }
    for (i = 0; i < NM_MODEL.n_variables; i++) {    /* non_finite_parameters */
        const nm_variable *v = &NM_MODEL.variables[i];
        if (v->causality == NM_PARAMETER && v->type == NM_REAL && !isfinite(R(c, i)))
            nm_problem(p, "%s=%s must be finite", v->name, rd(R(c, i), b));
    }
    if (p->count > before) return 0;
    if (k == 4) {
        nm_problem(p, "kind='minsnap' has no native build (its minimum-snap solver is "
                   "Python): use the pythonfmu Trajectory.fmu");
        return 0;
    }
    t[0] = (double)k;
    switch (k) {
    case 0: triple(c, TR_HOVER, t + 1); t[4] = R(c, c->ix.vx[TR_YAW]); break;
    case 1:
        triple(c, TR_STEP0, t + 1);
        triple(c, TR_STEP1, t + 4);
        t[7] = R(c, c->ix.vx[TR_STEP_TIME]);
        t[8] = R(c, c->ix.vx[TR_YAW]);
        break;
    case 2:
        triple(c, TR_CENTER, t + 1);
        triple(c, TR_RADIUS, t + 4);
        triple(c, TR_FREQ, t + 7);
        t[10] = R(c, c->ix.vx[TR_YAW]);
        break;
    default:
        for (i = 0; i < 8; i++) t[1 + i] = R(c, c->ix.vx[TR_LISSAJOUS + i]);
        t[9] = R(c, c->ix.vx[TR_YAW]);
    }
    return 1;
}

static void trajectory_outputs(nm_instance *c, double out[18])
{
    double table[ASTF_MIXER_TABLE];
    int i;
    if (!c->d.initialized) {             /* Trajectory.output_vector: as set */
        nm_instance tmp;
        problems q;
        silent_copy(c, &tmp, &q);
        if (!trajectory_table(&q, &tmp, table)) {
            for (i = 0; i < 18; i++) out[i] = 0.0;
            return;
        }
        astftsmc_trajectory_outputs(table, c->d.time, out);
        return;
    }
    astftsmc_trajectory_outputs(c->d.table, c->d.time, out);
}

/* -- the kinds' entry points (nm_instance.h) ------------------------------------------ */

void nm_vehicle_check(problems *p, nm_instance *c)
{
    switch (NM_MODEL.kind) {
    case NM_MIXER: check_mixer(p, c); break;
    case NM_POSITION_LOOP: check_position_loop(p, c); break;
    default:
        trajectory_table(p, c, c->d.table);
        nm_check_kernel(p, c);
    }
}

void nm_vehicle_start(nm_instance *c)
{
    mixer_constants m;
    problems q;
    switch (NM_MODEL.kind) {
    case NM_MIXER:
        mixer_read(c, &m);
        mixer_table(&m, c->d.table);
        break;
    case NM_POSITION_LOOP: start_position_loop(c); break;
    default:
        q.c = c;
        q.count = 0;
        trajectory_table(&q, c, c->d.table);     /* checked: logs nothing */
    }
}

void nm_vehicle_outputs(nm_instance *c, double *out)
{
    switch (NM_MODEL.kind) {
    case NM_MIXER: mixer_outputs(c, out); break;
    case NM_POSITION_LOOP: position_outputs(c, out); break;
    default: trajectory_outputs(c, out);
    }
}

void nm_vehicle_step(nm_instance *c, double t, double h)
{
    double in[24];
    c->d.time = t + h;
    if (NM_MODEL.kind == NM_POSITION_LOOP && c->d.table[PL_MODE] == 1.0) {
        position_inputs(c, in);
        astftsmc_position_loop_step(c->d.table, in, c->d.x, t, h,
                                    R(c, c->ix.vx[PL_STEP]));
    }
}
