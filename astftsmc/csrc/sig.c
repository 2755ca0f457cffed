/* sig.py: sig(y)^p = |y|^p sign(y) and sign with sign(0) = 0, and the cheaper forms
 * of it (sqrt, pairs of powers from one pow), with sig.py's operations in
 * sig.py's order. */
#include <math.h>

#include "astftsmc_kernels.h"

double astf_sign(double y)
{
    if (y > 0.0) return 1.0;
    if (y < 0.0) return -1.0;
    return 0.0;                      /* also for nan, as in Python */
}

double astf_sig(double y, double p)
{
    if (y > 0.0) return pow(y, p);
    if (y < 0.0) return -pow(-y, p);
    return 0.0;
}

double astf_sig_sqrt(double y)
{
    if (y > 0.0) return sqrt(y);
    if (y < 0.0) return -sqrt(-y);
    return 0.0;
}

void astf_sig_pair(double y, double p, double *sig_p, double *sig_2p_1)
{
    double m, t;
    if (y > 0.0) {
        t = pow(y, p);
        *sig_p = t;
        *sig_2p_1 = t * (t / y);
    } else if (y < 0.0) {
        m = -y;
        t = pow(m, p);
        *sig_p = -t;
        *sig_2p_1 = -(t * (t / m));
    } else {
        *sig_p = *sig_2p_1 = 0.0;
    }
}

void astf_sig_and_slope(double y, double p, double *sig_p, double *abs_p_1)
{
    double r;
    if (y > 0.0) {
        r = pow(y, p - 1.0);
    } else if (y < 0.0) {
        r = pow(-y, p - 1.0);
    } else {
        *sig_p = *abs_p_1 = 0.0;
        return;
    }
    *sig_p = y * r;
    *abs_p_1 = r;
}
