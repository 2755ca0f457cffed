/* baselines.py: ASTSMC, ASTNTSMC (literature form) and the cascaded PID. */
#include <math.h>

#include "astftsmc_kernels.h"

static void astsmc_axis(double x1, double x2, double ref, double dref, double ddref,
                        double w, double K1, double c, const astf_astsmc_gains *g,
                        double out[4])
{
    double ed = x2 - dref;
    double s = ed + c * (x1 - ref);
    double sig_s, sig_s_rho2;
    astf_sig_pair(s, g->rho1, &sig_s, &sig_s_rho2);           /* super_twisting_powers */
    out[0] = ddref - c * ed - K1 * sig_s - w;
    out[1] = s;
    out[2] = astf_super_twisting_rate(sig_s_rho2, K1, g->rho1, g->eps);
    out[3] = astf_gain_adaptation_rate_f(s, K1, g->adaptation, g->mu, g->Km, g->eta);
}

static void astntsmc_axis(double x1, double x2, double ref, double dref, double ddref,
                          double nu, double alpha, double beta,
                          const astf_astntsmc_gains *g, double out[4])
{
    double ed = x2 - dref;
    double s = (x1 - ref) + astf_sig(ed, g->p_over_q) / beta;
    out[0] = ddref - beta / g->p_over_q * astf_sig(ed, 2.0 - g->p_over_q)
        - alpha * astf_sig_sqrt(s) + nu;
    out[1] = s;
    out[2] = -2.0 * g->eps * alpha * astf_sign(s);
    out[3] = astf_gain_adaptation_rate_f(s, alpha, g->adaptation, g->mu, g->Km,
                                         g->eta);
}

/* _model_based: three axes with (a, s, two rates) each, U = N x2 + J Psi a */
static void model_based_torque(const double meas[6], const double out[3][4],
                               double Jxx, double Jyy, double Jzz, double u[3],
                               double s[3], double *dstate)
{
    int i;
    astf_torque_for_acceleration(meas[0], meas[1], meas[3], meas[4], meas[5],
                                 out[0][0], out[1][0], out[2][0], Jxx, Jyy, Jzz, u);
    for (i = 0; i < 3; i++) {
        s[i] = out[i][1];
        dstate[2 * i] = out[i][2];
        dstate[2 * i + 1] = out[i][3];
    }
}

void astf_astsmc_law(const double meas[6], const double ref[9], const double *state,
                     const astf_astsmc_gains *g, double Jxx, double Jyy, double Jzz,
                     double u[3], double s[3], double *dstate)
{
    double out[3][4];
    int i;
    for (i = 0; i < 3; i++)
        astsmc_axis(meas[i], meas[3 + i], ref[i], ref[3 + i], ref[6 + i],
                    state[2 * i], state[2 * i + 1], g->c[i], g, out[i]);
    model_based_torque(meas, (const double (*)[4])out, Jxx, Jyy, Jzz, u, s, dstate);
}

void astf_astntsmc_law(const double meas[6], const double ref[9], const double *state,
                       const astf_astntsmc_gains *g, double Jxx, double Jyy,
                       double Jzz, double u[3], double s[3], double *dstate)
{
    double out[3][4];
    int i;
    for (i = 0; i < 3; i++)
        astntsmc_axis(meas[i], meas[3 + i], ref[i], ref[3 + i], ref[6 + i],
                      state[2 * i], state[2 * i + 1], g->beta[i], g, out[i]);
    model_based_torque(meas, (const double (*)[4])out, Jxx, Jyy, Jzz, u, s, dstate);
}

void astf_pid_law(const double meas[6], const double ref[9], const double *state,
                  const astf_pid_gains *g, double Jxx, double Jyy, double Jzz,
                  double u[3], double er[3], double *dstate)
{
    const double J[3] = {Jxx, Jyy, Jzz};
    int i;
    for (i = 0; i < 3; i++) {
        er[i] = ref[3 + i] + g->Ka[i] * (ref[i] - meas[i]) - meas[3 + i];
        u[i] = J[i] * (ref[6 + i] + g->Kr[i] * er[i] + g->Ki[i] * state[i]);
        dstate[i] = er[i];
    }
}
