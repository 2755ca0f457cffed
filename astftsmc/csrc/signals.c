/* signals.py: reference and disturbance signals as pure functions of time. */
#include <math.h>

#include "astftsmc_kernels.h"

void astf_harmonic(double t, const double h[4], double out[3])
{
    double offset = h[0], amplitude = h[1], omega = h[2], phase = h[3];
    double arg = omega * t + phase;
    double s = sin(arg), c = cos(arg);
    out[0] = offset + amplitude * s;
    out[1] = amplitude * omega * c;
    out[2] = -amplitude * omega * omega * s;
}

/* SplitMix64 finaliser: a counter-based hash, so noise at t needs no history */
uint64_t astf_splitmix64(uint64_t x)
{
    x = x + UINT64_C(0x9E3779B97F4A7C15);
    x = (x ^ (x >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    x = (x ^ (x >> 27)) * UINT64_C(0x94D049BB133111EB);
    return x ^ (x >> 31);
}

double astf_gaussian_knot(int64_t seed, int64_t k)
{
    /* Python's ints are two's complement without end: & and << on the unsigned
     * 64-bit pattern give the same low 64 bits */
    uint64_t base = (((uint64_t)seed & UINT64_C(0xFFFFFFFF)) << 33)
        ^ ((uint64_t)2 * (uint64_t)k);
    double u1 = (double)((astf_splitmix64(base) >> 11) + 1)
        * (1.0 / 9007199254740992.0);                                /* (0, 1] */
    double u2 = (double)(astf_splitmix64(base ^ 1) >> 11)
        * (1.0 / 9007199254740992.0);                                /* [0, 1) */
    return sqrt(-2.0 * log(u1)) * cos(2.0 * ASTF_PI * u2);
}

double astf_band_limited_noise(double t, double sample_time, int64_t seed)
{
    double x = t / sample_time;
    double kf = floor(x);
    double frac = x - kf;
    int64_t k = (int64_t)kf;
    return (1.0 - frac) * astf_gaussian_knot(seed, k)
        + frac * astf_gaussian_knot(seed, k + 1);
}

static double scheduled_amplitude(double t, double amplitude, const double *schedule,
                                  int n)
{
    int k;
    for (k = 0; k < n; k++) {                    /* the last breakpoint reached wins */
        if (t >= schedule[2 * k]) amplitude = schedule[2 * k + 1];
        else break;
    }
    return amplitude;
}

double astf_disturbance(double t, const double p[ASTF_PROFILE_SIZE])
{
    double offset = p[0], amplitude = p[1], omega = p[2], phase = p[3];
    double step_time = p[4], step_height = p[5], noise_std = p[6];
    double noise_sample_time = p[7];
    int64_t noise_seed = (int64_t)p[8];
    int n = (int)p[9];
    double value = offset;
    if (n < 0) n = 0;
    if (n > 4) n = 4;
    if (step_height != 0.0 && t >= step_time) value += step_height;
    amplitude = scheduled_amplitude(t, amplitude, p + 10, n);
    if (amplitude != 0.0) value += amplitude * sin(omega * t + phase);
    if (noise_std != 0.0)
        value += noise_std * astf_band_limited_noise(t, noise_sample_time, noise_seed);
    return value;
}
