/* C99 twin of astftsmc/ (the Python package is the readable reference).
 *
 * Each function mirrors the Python function of the same name (prefix astf_) one to
 * one: the same floating-point operations in the same order and the same libm calls
 * (Python's x ** p is pow(x, p), also for p = 0.5), so that compiled without
 * contraction (-ffp-contract=off) and without fast-math the results are those of the
 * Python kernels bit for bit. Plain C99 and libm, no CPython: the same sources are
 * meant to become the core of native FMUs.
 *
 * Exported API (astftsmc_*): one function per FMU kind's communication step and per
 * output evaluation, as in astftsmc/step_kernels.py.
 */
#ifndef ASTFTSMC_KERNELS_H
#define ASTFTSMC_KERNELS_H

#include <stdint.h>

/* Raised whenever a signature or a parameter layout of the exported API changes. */
#define ASTFTSMC_KERNELS_ABI_VERSION 2

#ifdef _WIN32
#define ASTFTSMC_API __declspec(dllexport)
#else
#define ASTFTSMC_API
#endif

#define ASTF_PI 3.141592653589793   /* math.pi */
#define ASTF_MAX_STATE 24   /* ASTFTSMC: 21 states, then d2_hold[3] */

/* sig.c: the odd power of the paper */
double astf_sign(double y);
double astf_sig(double y, double p);
double astf_sig_sqrt(double y);
void astf_sig_pair(double y, double p, double *sig_p, double *sig_2p_1);
void astf_sig_and_slope(double y, double p, double *sig_p, double *abs_p_1);

/* integrate.c: classical RK4, the project's one integrator */
typedef void (*astf_rates_fn)(const void *ctx, double t, const double *x, double *dx);
void astf_rk4_step(astf_rates_fn f, const void *ctx, double t, double *x, int n,
                   double h);
long long astf_substeps(double step_size, double internal_step);

/* dynamics.c: paper eqs. 1-5 */
void astf_body_rates(double phi, double theta, double dphi, double dtheta, double dpsi,
                     double w[3]);
void astf_euler_matrix_rate_product(double phi, double theta, double dphi,
                                    double dtheta, double dpsi, double a[3]);
void astf_coupling_torque(double phi, double theta, double dphi, double dtheta,
                          double dpsi, double Jxx, double Jyy, double Jzz, double n[3]);
void astf_attitude_acceleration(double phi, double theta, double dphi, double dtheta,
                                double dpsi, double u_phi, double u_theta,
                                double u_psi, double Jxx, double Jyy, double Jzz,
                                double acc[3]);
void astf_torque_for_acceleration(double phi, double theta, double dphi, double dtheta,
                                  double dpsi, double a_phi, double a_theta,
                                  double a_psi, double Jxx, double Jyy, double Jzz,
                                  double u[3]);
void astf_plant_rates(const double x[6], const double u[3], const double d1[3],
                      const double d2[3], double Jxx, double Jyy, double Jzz,
                      double dx[6]);

/* observer.c: eq. 6, n = 2 */
typedef struct {
    double k10, k11, k12, k20, k21;   /* -l10 L1^(1/3), -l11 L1^(1/2), -l12 L1, ... */
} astf_observer_k;
void astf_observer_factors(double l10, double l11, double l12, double l20, double l21,
                           double L1, double L2, astf_observer_k *k);
void astf_mismatched_observer_rates_f(double z10, double z11, double z12, double x1,
                                      double x2, const astf_observer_k *k,
                                      double dz[3]);
void astf_matched_observer_rates_f(double z20, double z21, double x2,
                                   double nominal_acceleration,
                                   const astf_observer_k *k, double dz[2]);
void astf_mismatched_observer_rates(double z10, double z11, double z12, double x1,
                                    double x2, double l10, double l11, double l12,
                                    double L1, double dz[3]);
void astf_matched_observer_rates(double z20, double z21, double x2,
                                 double nominal_acceleration, double l20, double l21,
                                 double L2, double dz[2]);

/* control.c: eqs. 7-11 */
typedef struct {
    double lam, a, q_phi, q_theta, q_psi, rho1, om1, l1, mu, Km, eta, eps;
    double l10, l11, l12, l20, l21, L1, L2;
    /* formed once from the above by astf_prepare_astftsmc_gains: the left-most
     * factors of Python's products, so using them changes no bit */
    astf_observer_k observer;
    double adaptation;                /* om1 * (l1 / 2) ** 0.5 of eq. 10 */
} astf_astftsmc_gains;               /* the fields of ASTFTSMCGains, in order */

void astf_prepare_astftsmc_gains(astf_astftsmc_gains *g);
double astf_gain_adaptation_rate_f(double s, double K1, double adaptation, double mu,
                                   double Km, double eta);

/* the parts of eq. 7 and its slope that depend on e alone: lam sig(e)^(1/a), q e and
 * lam/a |e|^(1/a - 1) + q; s = (xt2 + terms[0]) + terms[1] (control.surface_and_slope) */
void astf_surface_terms(double e, double lam, double a, double q, double terms[3]);
double astf_commanded_acceleration(double xt2, double slope, double sig_s, double w,
                                   double K1, double d2_hat, double dd1_hat,
                                   double dd_ref);
double astf_super_twisting_gain(double K1, double rho1, double eps);
double astf_super_twisting_rate(double sig_s_rho2, double K1, double rho1, double eps);
double astf_gain_adaptation_rate(double s, double K1, double om1, double l1, double mu,
                                 double Km, double eta);
/* applied_acceleration: NULL for the commanded acceleration (Python's None);
 * surface: astf_surface_terms of e = x1 - ref, or NULL to compute them here */
void astf_axis_law(double x1, double x2, double ref, double dref, double ddref,
                   const double st[7], double q, const astf_astftsmc_gains *g,
                   int observer_feedback, const double *applied_acceleration,
                   const double *surface, double *acc, double *s, double rates[7]);
void astf_astftsmc_law(const double meas[6], const double ref[9], const double *state,
                       const astf_astftsmc_gains *g, double Jxx, double Jyy, double Jzz,
                       int observer_feedback, double u[3], double s[3], double *dstate);
/* What held_torque_rates computes from its inputs alone, and the inputs it was
 * computed from (bit for bit). Within one communication step the gains, J and the held
 * torque are fixed, and RK4's two middle stages see the same inputs (and its last
 * stage often the next substep's first): a step kernel keeps one of these per step. */
typedef struct {
    int valid;
    double meas[6], ref[9];
    double a_held[3], surface[3][3];
} astf_input_terms;
/* control.held_torque_rates: 21 state derivatives, then d2_hold[3]; memo: NULL, or
 * the terms of the previous call of this step (reused if the inputs are the same) */
void astf_held_torque_rates(const double meas[6], const double ref[9],
                            const double *state, const astf_astftsmc_gains *g,
                            double Jxx, double Jyy, double Jzz, int observer_feedback,
                            int applied, const double u_held[3], astf_input_terms *memo,
                            double *dstate);

/* baselines.c: spec section 4 */
typedef struct {
    double c[3], rho1, om1, l1, mu, Km, eta, eps;
    double adaptation;                /* om1 * (l1 / 2) ** 0.5, formed once */
} astf_astsmc_gains;
typedef struct {
    double beta[3], p_over_q, om1, l1, mu, Km, eta, eps;
    double adaptation;                /* om1 * (l1 / 2) ** 0.5, formed once */
} astf_astntsmc_gains;
typedef struct {
    double Ka[3], Kr[3], Ki[3];
} astf_pid_gains;

void astf_astsmc_law(const double meas[6], const double ref[9], const double *state,
                     const astf_astsmc_gains *g, double Jxx, double Jyy, double Jzz,
                     double u[3], double s[3], double *dstate);
void astf_astntsmc_law(const double meas[6], const double ref[9], const double *state,
                       const astf_astntsmc_gains *g, double Jxx, double Jyy,
                       double Jzz, double u[3], double s[3], double *dstate);
void astf_pid_law(const double meas[6], const double ref[9], const double *state,
                  const astf_pid_gains *g, double Jxx, double Jyy, double Jzz,
                  double u[3], double er[3], double *dstate);

/* rigid_body.c: the independently formulated plant */
void astf_euler_from_quaternion(double q0, double q1, double q2, double q3,
                                double angles[3]);
void astf_euler_rates(double phi, double theta, double p, double q, double r,
                      double x2[3]);
void astf_rigid_body_rates(const double x[7], const double u[3], const double d1[3],
                           const double d2[3], double Jxx, double Jyy, double Jzz,
                           double dx[7]);
void astf_normalized(double q[4]);

/* multirotor.c: the 6-DOF multirotor in RotorPy's terms (astftsmc/multirotor.py).
 * State s[17]: x[3], v[3], q[4] (qx, qy, qz, qw), w[3], rotor speeds[4]; params: the
 * ASTF_MULTIROTOR_PARAMETERS doubles of astftsmc.multirotor.PARAMETERS. */
#define ASTF_MULTIROTOR_STATES 17
#define ASTF_MULTIROTOR_PARAMETERS 37
#define ASTF_MULTIROTOR_OUTPUTS 23
void astf_multirotor_rates(const double s[17], const double cmd[4],
                           const double wind[3], const double d2[3], const double *p,
                           double ds[17]);

/* mixer.c: astftsmc.mixer.Mixer's allocation by its table (Mixer.table) */
#define ASTF_MIXER_TABLE 31

/* signals.c */
uint64_t astf_splitmix64(uint64_t x);
double astf_gaussian_knot(int64_t seed, int64_t k);
double astf_band_limited_noise(double t, double sample_time, int64_t seed);
/* A disturbance profile as 18 doubles: offset, amplitude, omega, phase, step_time,
 * step_height, noise_std, noise_sample_time, noise_seed, schedule_n, then
 * (t_k, A_k) for k = 1..4. */
#define ASTF_PROFILE_SIZE 18
double astf_disturbance(double t, const double profile[ASTF_PROFILE_SIZE]);
/* A harmonic as 4 doubles: offset, amplitude, omega, phase. */
void astf_harmonic(double t, const double h[4], double out[3]);

/* step_kernels.unwrapped_angles of a quaternion (w, x, y, z); angles: the previous
 * angles in, the new ones out */
void astf_unwrapped_angles(const double q[4], double angles[3]);

/* step_kernels.c, multirotor.c, mixer.c, flatness.c, trajectories.c: the exported
 * API */
ASTFTSMC_API int astftsmc_kernels_abi_version(void);
ASTFTSMC_API const char *astftsmc_kernels_source_hash(void);
ASTFTSMC_API int astftsmc_law_state_size(int law);
ASTFTSMC_API int astftsmc_law_parameter_count(int law);
/* u_held: ASTFTSMC's torque held over the step (the one last output), or NULL for
 * u(x, current) */
ASTFTSMC_API int astftsmc_controller_step(int law, const double *params, double *x,
                                          const double last[15],
                                          const double current[15], int mode,
                                          double t, double t_last, double step,
                                          double internal_step, const double *u_held);
ASTFTSMC_API int astftsmc_controller_outputs(int law, const double *params,
                                             const double *x, const double inputs[15],
                                             double u[3], double s[3]);
ASTFTSMC_API int astftsmc_plant_step(double x[6], const double u[3], const double d1[3],
                                     const double d2[3], const double J[3], double t0,
                                     double step, double internal_step,
                                     double cos_theta_min, double lock[2]);
ASTFTSMC_API void astftsmc_plant_outputs(const double x[6], double out[9]);
ASTFTSMC_API void astftsmc_quaternion_step(double x[7], double angles[3],
                                           const double u[3], const double d1[3],
                                           const double d2[3], const double J[3],
                                           double step, double internal_step);
ASTFTSMC_API void astftsmc_quaternion_outputs(const double x[7], const double angles[3],
                                              double out[9]);
ASTFTSMC_API void astftsmc_multirotor_step(double x[17], double angles[3],
                                           const double cmd[4], const double wind[3],
                                           const double d2[3], const double *params,
                                           double step, double internal_step);
ASTFTSMC_API void astftsmc_multirotor_outputs(const double x[17], const double angles[3],
                                              double out[23]);
ASTFTSMC_API void astftsmc_mixer_outputs(const double *table, const double command[4],
                                         double out[5]);
ASTFTSMC_API void astftsmc_position_loop_start(const double *params,
                                               const double inputs[24], double x[4]);
ASTFTSMC_API void astftsmc_position_loop_outputs(const double *params,
                                                 const double inputs[24],
                                                 const double x[4], double out[10]);
ASTFTSMC_API void astftsmc_position_loop_step(const double *params,
                                              const double inputs[24], double x[4],
                                              double t, double step,
                                              double internal_step);
ASTFTSMC_API void astftsmc_trajectory_outputs(const double *table, double t,
                                              double out[18]);
ASTFTSMC_API void astftsmc_disturbance_outputs(double t, const double *profiles,
                                               double out[6]);
ASTFTSMC_API void astftsmc_reference_outputs(double t, const double harmonics[12],
                                             double out[9]);

/* The same kernels with every array and scalar in one block of doubles, for callers
 * to whom each argument costs (ctypes: about 0.5 us per pointer argument). One call,
 * one pointer: ``io`` is read, then overwritten with the results, laid out as
 * (offsets in doubles):
 *   controller_step_io:    in  t, t_last, step, internal_step, mode, last[15],
 *                              current[15], x[n], given, u_held[3] (given 0.0:
 *                              u_held is u(x, current))  out x[n] at 35
 *   controller_outputs_io: in  -[6], inputs[15], x[n]  out u[3], s[3] at 0
 *   plant_step_io:         in  t0, step, internal_step, cos_theta_min, u[3], d1[3],
 *                              d2[3], J[3], x[6]      out x[6] at 16, and if locked
 *                              (returns 1) t, theta at 0
 *   plant_outputs_io:      in  -[9], x[6]              out [9] at 0
 *   quaternion_step_io:    in  step, internal_step, u[3], d1[3], d2[3], J[3],
 *                              angles[3], x[7]        out angles at 14, x at 17
 *   quaternion_outputs_io: in  -[9], angles[3], x[7]   out [9] at 0
 *   multirotor_step_io:    in  step, internal_step, cmd[4], wind[3], d2[3],
 *                              angles[3], x[17]       out angles at 12, x at 15
 *                              (params: ASTF_MULTIROTOR_PARAMETERS doubles)
 *   multirotor_outputs_io: in  -[23], angles[3], x[17] out [23] at 0
 *   mixer_outputs_io:      in  command[4]             out speeds[4], saturation at 0
 *                              (table: ASTF_MIXER_TABLE doubles)
 *   position_loop_*_io:    in  params[10], inputs[24], x[4], t, step, internal_step
 *                              out start: x[4], outputs: [10], step: x[4] at 0
 *   trajectory_outputs_io: in  t                        out [18] at 0
 *                              (table: trajectories.table, any length)
 *   disturbance_outputs_io: in t                        out [6] at 1
 *   reference_outputs_io:  in  t                        out [9] at 1
 * ``params`` has at most ASTFTSMC_MAX_PARAMETERS entries; ``profiles`` 6 x
 * ASTF_PROFILE_SIZE, ``harmonics`` 3 x 4. */
#define ASTFTSMC_MAX_PARAMETERS 24
#define ASTFTSMC_IO_SIZE 64
ASTFTSMC_API int astftsmc_controller_step_io(int law, const double *params, double *io);
ASTFTSMC_API int astftsmc_controller_outputs_io(int law, const double *params,
                                                double *io);
ASTFTSMC_API int astftsmc_plant_step_io(double *io);
ASTFTSMC_API void astftsmc_plant_outputs_io(double *io);
ASTFTSMC_API void astftsmc_quaternion_step_io(double *io);
ASTFTSMC_API void astftsmc_quaternion_outputs_io(double *io);
ASTFTSMC_API void astftsmc_multirotor_step_io(const double *params, double *io);
ASTFTSMC_API void astftsmc_multirotor_outputs_io(double *io);
ASTFTSMC_API void astftsmc_mixer_outputs_io(const double *table, double *io);
ASTFTSMC_API void astftsmc_position_loop_start_io(double *io);
ASTFTSMC_API void astftsmc_position_loop_outputs_io(double *io);
ASTFTSMC_API void astftsmc_position_loop_step_io(double *io);
ASTFTSMC_API void astftsmc_trajectory_outputs_io(const double *table, double *io);
ASTFTSMC_API void astftsmc_disturbance_outputs_io(const double *profiles, double *io);
ASTFTSMC_API void astftsmc_reference_outputs_io(const double *harmonics, double *io);

#endif
