/* sig.py: sig(y)^p = |y|^p sign(y) and sign with sign(0) = 0. */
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
