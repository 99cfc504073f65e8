#include <math.h>

#include "fmath.h"

#include "gait.h"

#define BISECTIONS 10u
#define NEAR_TIE 1.01f
#define NEUTRAL_TIE_M 0.0005f  /* summed distances from neutral this close are a tie */  /* the other tripod must carry the body 1 % further to break alternation */

static body_motion_t motion(float x, float y, float rot)
{
    body_motion_t m;
    m.x = x;
    m.y = y;
    m.rot = rot;
    return m;
}

body_motion_t gait_request_from_command(int8_t x, int8_t y, int8_t rot)
{
    float fx = (float)x / 100.0f, fy = (float)y / 100.0f, n = sqrtf(fx * fx + fy * fy);
    if (n > 1.0f) {
        fx /= n;
        fy /= n;
    }
    return motion(fx * HW_GAIT_MAX_STEP_TRANSLATION, fy * HW_GAIT_MAX_STEP_TRANSLATION,
                  (float)rot / 100.0f * HW_GAIT_MAX_STEP_ROTATION);
}

uint8_t gait_request_is_zero(body_motion_t m)
{
    return (uint8_t)(m.x == 0.0f && m.y == 0.0f && m.rot == 0.0f);
}

vec2_t gait_after_motion(vec2_t q, body_motion_t m)
{
    float s, c;
    fm_sincos(m.rot, &s, &c);
    return vec2_rotate_cs(vec2_sub(q, vec2(m.x, m.y)), c, -s);
}

static float progress(body_motion_t m)
{
    return sqrtf(m.x * m.x + m.y * m.y) + HW_GAIT_ROTATION_LEVER * fabsf(m.rot);
}

/* Targets of every foot for motion m with tripod `raised` swinging; 1 when all are allowed. */
static uint8_t targets(const leg_regions_t *reg, const vec2_t feet[LEGS], uint8_t raised,
                       body_motion_t m, vec2_t out[LEGS])
{
    float c, s, ch, sh;
    uint8_t leg, ok = 1;
    fm_sincos(m.rot, &s, &c);
    fm_sincos(0.5f * m.rot, &sh, &ch);
    for (leg = 0; leg < LEGS; leg++) {
        vec2_t mount = leg_mount(leg), q;
        if (leg_tripod(leg) == raised) {
            /* land half a step ahead of neutral: the next push then carries it to half behind */
            q = vec2_rotate_cs(vec2_add(leg_neutral(leg), mount), ch, sh);
            q = vec2_add(q, vec2(0.5f * m.x, 0.5f * m.y));
        } else {
            q = vec2_rotate_cs(vec2_sub(vec2_add(feet[leg], mount), vec2(m.x, m.y)), c, -s);
        }
        out[leg] = vec2_sub(q, mount);
        if (!leg_region_contains(reg, leg, out[leg], 0.0f))
            ok = 0;
    }
    return ok;
}

static body_motion_t scaled(body_motion_t m, float k)
{
    return motion(m.x * k, m.y * k, m.rot * k);
}

/* the largest k in [0, 1] (to 1/1024) for which motion m*k is allowed; -1 if not even k = 0 */
static float largest_scale(const leg_regions_t *reg, const vec2_t feet[LEGS], uint8_t raised, body_motion_t m)
{
    vec2_t t[LEGS];
    float lo = 0.0f, hi = 1.0f;
    uint8_t i;
    if (targets(reg, feet, raised, m, t))
        return 1.0f;
    if (!targets(reg, feet, raised, scaled(m, 0.0f), t))
        return -1.0f;
    for (i = 0; i < BISECTIONS; i++) {
        float mid = 0.5f * (lo + hi);
        if (targets(reg, feet, raised, scaled(m, mid), t))
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

/* the motion tripod `raised` can achieve; 0 if none */
static uint8_t plan_for(const leg_regions_t *reg, const vec2_t feet[LEGS], body_motion_t request,
                        uint8_t raised, body_motion_t *achieved)
{
    float k_move = largest_scale(reg, feet, raised, motion(request.x, request.y, 0.0f)), k;
    body_motion_t both;
    if (k_move < 0.0f)
        return 0;
    both = motion(request.x * k_move, request.y * k_move, request.rot);
    k = largest_scale(reg, feet, raised, both);
    if (k < 0.0f)
        return 0;
    *achieved = scaled(both, k);
    return 1;
}

uint8_t gait_plan_step(const leg_regions_t *reg, const vec2_t feet[LEGS], body_motion_t request,
                       uint8_t last_raised, step_plan_t *out)
{
    body_motion_t got[2];
    uint8_t ok[2], t, pick, leg;
    float want = progress(request), p0, p1;
    if (want <= 0.0f)
        return 0;
    for (t = 0; t < 2; t++)
        ok[t] = plan_for(reg, feet, request, t, &got[t]);
    p0 = ok[0] ? progress(got[0]) : -1.0f;
    p1 = ok[1] ? progress(got[1]) : -1.0f;
    pick = (uint8_t)(last_raised ? 0u : 1u); /* alternate unless the other is clearly better */
    if (pick == 0 && p1 > p0 * NEAR_TIE && p1 > 0.0f)
        pick = 1;
    else if (pick == 1 && p0 > p1 * NEAR_TIE && p0 > 0.0f)
        pick = 0;
    if (!ok[pick] || progress(got[pick]) < HW_GAIT_MIN_STEP_FRACTION * want)
        return 0;
    out->raised = pick;
    out->body = got[pick];
    out->fraction = progress(got[pick]) / want;
    if (out->fraction > 1.0f)
        out->fraction = 1.0f;
    (void)targets(reg, feet, pick, got[pick], out->target);
    for (leg = 0; leg < LEGS; leg++)
        out->start[leg] = feet[leg];
    return 1;
}

void gait_plan_reposition(const vec2_t feet[LEGS], uint8_t tripod, step_plan_t *out)
{
    uint8_t leg;
    out->raised = tripod;
    out->body = motion(0.0f, 0.0f, 0.0f);
    out->fraction = 0.0f;
    for (leg = 0; leg < LEGS; leg++) {
        out->start[leg] = feet[leg];
        out->target[leg] = leg_tripod(leg) == tripod ? leg_neutral(leg) : feet[leg];
    }
}

static float distance_from_neutral(const vec2_t feet[LEGS], uint8_t tripod, float *worst)
{
    uint8_t i;
    float sum = 0.0f;
    *worst = 0.0f;
    for (i = 0; i < TRIPOD_LEGS; i++) {
        uint8_t leg = tripod_legs[tripod][i];
        float d = vec2_len(vec2_sub(feet[leg], leg_neutral(leg)));
        sum += d;
        if (d > *worst)
            *worst = d;
    }
    return sum;
}

uint8_t gait_tripod_furthest_from_neutral(const vec2_t feet[LEGS])
{
    float w0, w1, d0 = distance_from_neutral(feet, 0, &w0), d1 = distance_from_neutral(feet, 1, &w1);
    /* a near-tie (a pure rotation leaves both tripods equally far, to the rounding) is tripod 0's:
     * the choice never hangs on the last bits of the sums */
    return (uint8_t)(d1 > d0 + NEUTRAL_TIE_M ? 1u : 0u);
}

uint8_t gait_tripod_at_neutral(const vec2_t feet[LEGS], uint8_t tripod, float tol)
{
    float worst;
    (void)distance_from_neutral(feet, tripod, &worst);
    return (uint8_t)(worst <= tol);
}
