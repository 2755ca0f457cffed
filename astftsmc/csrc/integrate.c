/* integrate.py: classical RK4 and the substep count. */
#include "astftsmc_kernels.h"

void astf_rk4_step(astf_rates_fn f, const void *ctx, double t, double *x, int n,
                   double h)
{
    double k1[ASTF_MAX_STATE], k2[ASTF_MAX_STATE], k3[ASTF_MAX_STATE];
    double k4[ASTF_MAX_STATE], y[ASTF_MAX_STATE];
    double half = 0.5 * h, sixth;
    int i;
    f(ctx, t, x, k1);
    for (i = 0; i < n; i++) y[i] = x[i] + half * k1[i];
    f(ctx, t + half, y, k2);
    for (i = 0; i < n; i++) y[i] = x[i] + half * k2[i];
    f(ctx, t + half, y, k3);
    for (i = 0; i < n; i++) y[i] = x[i] + h * k3[i];
    f(ctx, t + h, y, k4);
    sixth = h / 6.0;
    for (i = 0; i < n; i++)
        x[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

long long astf_substeps(double step_size, double internal_step)
{
    /* Python's int() truncates toward zero, as the conversion does */
    long long n = (long long)(step_size / internal_step);
    if ((double)n * internal_step < step_size * (1.0 - 1e-12)) n += 1;
    return n > 1 ? n : 1;
}
