/* observer.py: the finite-time disturbance observer, paper eq. 6 with n = 2. */
#include <math.h>

#include "astftsmc_kernels.h"

/* The gain products are left-most in Python's products (-l10 * L1 ** (1/3) * sig(..)
 * is (-l10 * L1 ** (1/3)) * sig(..)), so they can be formed once per law
 * (astf_observer_factors) without changing a bit: the *_f forms take them. */
void astf_observer_factors(double l10, double l11, double l12, double l20, double l21,
                           double L1, double L2, astf_observer_k *k)
{
    k->k10 = -l10 * pow(L1, 1.0 / 3.0);
    k->k11 = -l11 * pow(L1, 0.5);
    k->k12 = -l12 * L1;
    k->k20 = -l20 * pow(L2, 0.5);
    k->k21 = -l21 * L2;
}

void astf_mismatched_observer_rates_f(double z10, double z11, double z12, double x1,
                                      double x2, const astf_observer_k *k,
                                      double dz[3])
{
    double v10 = k->k10 * astf_sig(z10 - x1, 2.0 / 3.0) + z11;
    double v11 = k->k11 * astf_sig_sqrt(z11 - v10) + z12;
    dz[0] = v10 + x2;
    dz[1] = v11;
    dz[2] = k->k12 * astf_sign(z12 - v11);
}

void astf_matched_observer_rates_f(double z20, double z21, double x2,
                                   double nominal_acceleration,
                                   const astf_observer_k *k, double dz[2])
{
    double v20 = k->k20 * astf_sig_sqrt(z20 - x2) + z21;
    dz[0] = v20 + nominal_acceleration;
    dz[1] = k->k21 * astf_sign(z21 - v20);
}

void astf_mismatched_observer_rates(double z10, double z11, double z12, double x1,
                                    double x2, double l10, double l11, double l12,
                                    double L1, double dz[3])
{
    astf_observer_k k;
    astf_observer_factors(l10, l11, l12, 0.0, 0.0, L1, 0.0, &k);
    astf_mismatched_observer_rates_f(z10, z11, z12, x1, x2, &k, dz);
}

void astf_matched_observer_rates(double z20, double z21, double x2,
                                 double nominal_acceleration, double l20, double l21,
                                 double L2, double dz[2])
{
    astf_observer_k k;
    astf_observer_factors(0.0, 0.0, 0.0, l20, l21, 0.0, L2, &k);
    astf_matched_observer_rates_f(z20, z21, x2, nominal_acceleration, &k, dz);
}
