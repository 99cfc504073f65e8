#include <math.h>
#include <stdint.h>

#include "fmath.h"

#define PI_F 3.14159274f       /* binary32 nearest pi */
#define HALF_PI_F 1.57079637f
#define QUARTER_PI_F 0.785398185f
#define TWO_OVER_PI_F 0.636619747f
#define TAN_PI_8_F 0.414213568f
/* pi/2 = P1 + P2 + P3: P1 has 8 significant bits and P2 12, so k * P1 and k * P2 are exact for
 * |k| < 4096 (|x| < 6400 rad) and the reduction loses nothing there */
#define P1 1.5703125f
#define P2 4.838705062866211e-4f
#define P3 (-4.371138828673793e-8f)
#define MAX_ARG 1e6f

/* on [-pi/4, pi/4] (a little beyond after rounding): Taylor to r^9 and r^10, truncation below
 * 2e-9 */
static float sin_poly(float r)
{
    float z = r * r;
    return r + r * z * (-1.0f / 6.0f + z * (1.0f / 120.0f + z * (-1.0f / 5040.0f + z * (1.0f / 362880.0f))));
}

static float cos_poly(float r)
{
    float z = r * r;
    return 1.0f - 0.5f * z +
           z * z * (1.0f / 24.0f + z * (-1.0f / 720.0f + z * (1.0f / 40320.0f + z * (-1.0f / 3628800.0f))));
}

/* x = r + k pi/2 with |r| <= pi/4 (a little beyond after rounding); returns k mod 4, or 4 for an
 * x out of range */
static uint8_t reduce(float x, float *r)
{
    float q, kf;
    int32_t k;
    if (!(x >= -MAX_ARG && x <= MAX_ARG))  /* NaN too */
        return 4;
    q = x * TWO_OVER_PI_F;
    k = (int32_t)(q >= 0.0f ? q + 0.5f : q - 0.5f);
    kf = (float)k;
    *r = ((x - kf * P1) - kf * P2) - kf * P3;
    return (uint8_t)((uint32_t)k & 3u);
}

void fm_sincos(float x, float *s, float *c)
{
    float r = 0.0f, sr, cr;
    uint8_t n = reduce(x, &r);
    if (n == 4u) {
        *s = *c = NAN;
        return;
    }
    sr = sin_poly(r);
    cr = cos_poly(r);
    switch (n) {
    case 0: *s = sr; *c = cr; break;
    case 1: *s = cr; *c = -sr; break;
    case 2: *s = -sr; *c = -cr; break;
    default: *s = -cr; *c = sr; break;
    }
}

float fm_sin(float x)
{
    float r = 0.0f;
    uint8_t n = reduce(x, &r);
    if (n == 4u)
        return NAN;
    return n == 0u ? sin_poly(r) : n == 1u ? cos_poly(r) : n == 2u ? -sin_poly(r) : -cos_poly(r);
}

float fm_cos(float x)
{
    float r = 0.0f;
    uint8_t n = reduce(x, &r);
    if (n == 4u)
        return NAN;
    return n == 0u ? cos_poly(r) : n == 1u ? -sin_poly(r) : n == 2u ? -cos_poly(r) : sin_poly(r);
}

/* atan on [-tan(pi/8), tan(pi/8)]: Taylor to u^19, truncation below 1e-8 relative */
static float atan_poly(float u)
{
    float z = u * u;
    return u - u * z * (1.0f / 3.0f - z * (1.0f / 5.0f - z * (1.0f / 7.0f - z * (1.0f / 9.0f - z * (1.0f / 11.0f -
           z * (1.0f / 13.0f - z * (1.0f / 15.0f - z * (1.0f / 17.0f - z * (1.0f / 19.0f)))))))));
}

/* atan of t in [0, 1] */
static float atan_unit(float t)
{
    if (t > TAN_PI_8_F)
        return QUARTER_PI_F + atan_poly((t - 1.0f) / (t + 1.0f));
    return atan_poly(t);
}

float fm_atan2(float y, float x)
{
    float ax = fabsf(x), ay = fabsf(y), a;
    if (isnan(x) || isnan(y))
        return NAN;
    if (ax == 0.0f && ay == 0.0f)
        return 0.0f;
    if (isinf(ax) && isinf(ay))
        a = QUARTER_PI_F;
    else if (ay <= ax)
        a = atan_unit(ay / ax);
    else
        a = HALF_PI_F - atan_unit(ax / ay);
    if (x < 0.0f)
        a = PI_F - a;
    return y < 0.0f ? -a : a;
}

float fm_acos(float v)
{
    if (isnan(v))
        return NAN;
    if (v > 1.0f)
        v = 1.0f;
    if (v < -1.0f)
        v = -1.0f;
    /* (1 - v)(1 + v): no cancellation near |v| = 1, where acos is steepest */
    return fm_atan2(sqrtf((1.0f - v) * (1.0f + v)), v);
}
