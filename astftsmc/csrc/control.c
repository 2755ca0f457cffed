/* control.py: sliding surface, control law, super-twisting and gain adaptation,
 * paper eqs. 7-11 (spec section 3), with the observer of eq. 6. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "astftsmc_kernels.h"

void astf_surface_terms(double e, double lam, double a, double q, double terms[3])
{
    double power, slope_power;
    astf_sig_and_slope(e, 1.0 / a, &power, &slope_power);
    terms[0] = lam * power;
    terms[1] = q * e;
    /* |e|^(2/9), not sig(e)^(2/9): the derivative of an odd power is even */
    terms[2] = lam / a * slope_power + q;
}

double astf_commanded_acceleration(double xt2, double slope, double sig_s, double w,
                                   double K1, double d2_hat, double dd1_hat,
                                   double dd_ref)
{
    /* the braces of eq. 8 without -f */
    return -d2_hat - dd1_hat + dd_ref - slope * xt2 - K1 * sig_s - w;
}

double astf_super_twisting_gain(double K1, double rho1, double eps)
{
    return 2.0 * rho1 * eps * K1;                                          /* (11) */
}

double astf_super_twisting_rate(double sig_s_rho2, double K1, double rho1, double eps)
{
    return astf_super_twisting_gain(K1, rho1, eps) * sig_s_rho2;            /* (9) */
}

double astf_gain_adaptation_rate_f(double s, double K1, double adaptation, double mu,
                                   double Km, double eta)
{
    if (K1 > Km)                                                           /* (10) */
        return adaptation * astf_sign(fabs(s) - mu);
    return eta;
}

double astf_gain_adaptation_rate(double s, double K1, double om1, double l1, double mu,
                                 double Km, double eta)
{
    return astf_gain_adaptation_rate_f(s, K1, om1 * pow(l1 / 2.0, 0.5), mu, Km, eta);
}

void astf_prepare_astftsmc_gains(astf_astftsmc_gains *g)
{
    astf_observer_factors(g->l10, g->l11, g->l12, g->l20, g->l21, g->L1, g->L2,
                          &g->observer);
    g->adaptation = g->om1 * pow(g->l1 / 2.0, 0.5);
}

void astf_axis_law(double x1, double x2, double ref, double dref, double ddref,
                   const double st[7], double q, const astf_astftsmc_gains *g,
                   int observer_feedback, const double *applied_acceleration,
                   const double *surface, double *acc, double *s, double rates[7])
{
    double z10 = st[0], z11 = st[1], z12 = st[2], z20 = st[3], z21 = st[4];
    double w = st[5], K1 = st[6];
    double d1_hat, dd1_hat, d2_hat, xt2, slope, sig_s, sig_s_rho2, dz2[2], terms[3];
    astf_mismatched_observer_rates_f(z10, z11, z12, x1, x2, &g->observer, rates);
    if (observer_feedback) {
        d1_hat = z11;
        dd1_hat = rates[1];
        d2_hat = z21;
    } else {
        d1_hat = dd1_hat = d2_hat = 0.0;
    }
    xt2 = x2 + d1_hat - dref;
    if (!surface) {
        astf_surface_terms(x1 - ref, g->lam, g->a, q, terms);
        surface = terms;
    }
    *s = xt2 + surface[0] + surface[1];      /* (7): xt2 + lam sig(e)^(1/a) + q e */
    slope = surface[2];
    astf_sig_pair(*s, g->rho1, &sig_s, &sig_s_rho2);          /* super_twisting_powers */
    *acc = astf_commanded_acceleration(xt2, slope, sig_s, w, K1, d2_hat, dd1_hat, ddref);
    /* f + g U equals acc by construction of U, so channel 2 gets it directly */
    astf_matched_observer_rates_f(z20, z21, x2,
                                  applied_acceleration ? *applied_acceleration : *acc,
                                  &g->observer, dz2);
    rates[3] = dz2[0];
    rates[4] = dz2[1];
    rates[5] = astf_super_twisting_rate(sig_s_rho2, K1, g->rho1, g->eps);
    rates[6] = astf_gain_adaptation_rate_f(*s, K1, g->adaptation, g->mu, g->Km, g->eta);
}

void astf_astftsmc_law(const double meas[6], const double ref[9], const double *state,
                       const astf_astftsmc_gains *g, double Jxx, double Jyy, double Jzz,
                       int observer_feedback, double u[3], double s[3], double *dstate)
{
    double acc[3];
    const double q[3] = {g->q_phi, g->q_theta, g->q_psi};
    int i;
    for (i = 0; i < 3; i++)
        astf_axis_law(meas[i], meas[3 + i], ref[i], ref[3 + i], ref[6 + i],
                      state + 7 * i, q[i], g, observer_feedback, NULL, NULL, &acc[i],
                      &s[i], dstate + 7 * i);
    astf_torque_for_acceleration(meas[0], meas[1], meas[3], meas[4], meas[5],
                                 acc[0], acc[1], acc[2], Jxx, Jyy, Jzz, u);
}

void astf_held_torque_rates(const double meas[6], const double ref[9],
                            const double *state, const astf_astftsmc_gains *g,
                            double Jxx, double Jyy, double Jzz, int observer_feedback,
                            int applied, const double u_held[3], astf_input_terms *memo,
                            double *dstate)
{
    astf_input_terms here;
    astf_input_terms *m = memo ? memo : &here;
    double acc, s;
    const double q[3] = {g->q_phi, g->q_theta, g->q_psi};
    int i;
    if (!memo || !m->valid || memcmp(m->meas, meas, sizeof m->meas) != 0
        || memcmp(m->ref, ref, sizeof m->ref) != 0) {
        astf_attitude_acceleration(meas[0], meas[1], meas[3], meas[4], meas[5],
                                   u_held[0], u_held[1], u_held[2], Jxx, Jyy, Jzz,
                                   m->a_held);
        for (i = 0; i < 3; i++)
            astf_surface_terms(meas[i] - ref[i], g->lam, g->a, q[i], m->surface[i]);
        memcpy(m->meas, meas, sizeof m->meas);
        memcpy(m->ref, ref, sizeof m->ref);
        m->valid = 1;
    }
    for (i = 0; i < 3; i++) {
        astf_axis_law(meas[i], meas[3 + i], ref[i], ref[3 + i], ref[6 + i],
                      state + 7 * i, q[i], g, observer_feedback,
                      applied ? &m->a_held[i] : NULL, m->surface[i], &acc, &s,
                      dstate + 7 * i);
        dstate[21 + i] = m->a_held[i] - (applied ? m->a_held[i] : acc);
    }
}
