#include <math.h>

#include "fmath.h"

#include "gait.h"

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

/* Targets for motion m with tripod `raised` swinging, of the grounded legs (part 0) or the raised
 * ones (part 1), and how far inside its own pieces each foot's path is (leg_region_own); 1 when
 * all of them are allowed. The same arithmetic as vec2_rotate_cs and friends, written out (no calls); with no
 * rotation the rotation by cos 1, sin 0 (fm_sincos(0): +0 and 1) is left out, which gives the
 * same values (a zero's sign aside, which nothing downstream looks at). */
static uint8_t targets_part(const leg_regions_t *reg, const vec2_t feet[LEGS], uint8_t raised,
                            body_motion_t m, uint8_t part, vec2_t out[LEGS], float margin[LEGS][REGION_MARGINS])
{
    float c = 1.0f, s = 0.0f;
    uint8_t leg, ok = 1, turn = (uint8_t)(m.rot != 0.0f);
    if (turn)
        fm_sincos(part ? 0.5f * m.rot : m.rot, &s, &c);
    for (leg = 0; leg < LEGS; leg++) {
        vec2_t mount, a;
        float qx, qy;
        if ((leg_tripod(leg) == raised) != (part != 0))
            continue;
        mount = leg_mount(leg);
        if (part) {
            /* land half a step ahead of neutral: the next push then carries it to half behind */
            a = leg_neutral(leg);
            a.x = a.x + mount.x;
            a.y = a.y + mount.y;
            if (turn) {
                qx = c * a.x - s * a.y;
                qy = s * a.x + c * a.y;
            } else {
                qx = a.x;
                qy = a.y;
            }
            qx = qx + 0.5f * m.x;
            qy = qy + 0.5f * m.y;
        } else {
            a.x = (feet[leg].x + mount.x) - m.x;
            a.y = (feet[leg].y + mount.y) - m.y;
            if (turn) {
                qx = c * a.x - (-s) * a.y;
                qy = (-s) * a.x + c * a.y;
            } else {
                qx = a.x;
                qy = a.y;
            }
        }
        out[leg].x = qx - mount.x;
        out[leg].y = qy - mount.y;
        if (!leg_region_own(reg, leg, feet[leg], out[leg], margin[leg]))
            ok = 0;
    }
    return ok;
}

/* parts 2 and 3: the neighbours' pieces at the step's end, half of the pairs in each. The end
 * alone: a pair's feet go straight and never pass each other within a step (neighbours are in
 * opposite tripods, each foot on its own side of the other's line), so their lines are closest
 * at an end, and the start was the end of the step before (test_motor_gait checks every sub-step
 * of random walks; on the chip a middle as well made each step's planning 50 ms longer). */
#define PAIRS_HALF ((HW_GAIT_NEIGHBOUR_COUNT + 1u) / 2u)
#define PROBE_PARTS 4u
static uint8_t pairs_part(const leg_regions_t *reg, const vec2_t target[LEGS], uint8_t part,
                          float margin[LEGS][REGION_MARGINS])
{
    return leg_regions_pairs(reg, target, margin, (uint8_t)(part == 2u ? 0u : PAIRS_HALF), PAIRS_HALF);
}

static body_motion_t scaled(body_motion_t m, float k)
{
    return motion(m.x * k, m.y * k, m.rot * k);
}

#define GRID 1024u  /* scales are searched to 1/GRID */
#define BISECT_AFTER 6u  /* probes of a search after which every other one bisects */

enum { S_ZERO, S_FULL, S_SEARCH, S_PICK, S_FINAL, S_DONE_NONE, S_DONE_STEP };

void gait_planner_begin(gait_planner_t *p, const leg_regions_t *reg, const vec2_t feet[LEGS],
                        body_motion_t request, uint8_t last_raised)
{
    uint8_t leg;
    p->reg = reg;
    for (leg = 0; leg < LEGS; leg++)
        p->feet[leg] = feet[leg];
    p->request = request;
    p->last_raised = last_raised;
    p->want = progress(request);
    p->tripod = 0;
    p->probing = 0;
    p->ok[0] = p->ok[1] = p->tgt_ok[0] = p->tgt_ok[1] = 0;
    p->stage = p->want <= 0.0f ? S_DONE_NONE : S_ZERO;
}

/* where the next probe goes: on the grid below the nearest edge the margins at lo and hi put,
 * interpolated piece by piece (exact for a plane crossed on a straight path), or every other
 * time after the first two, the bisection's midpoint */
static uint16_t next_probe(const gait_planner_t *p)
{
    uint16_t lo = p->lo, hi = p->hi, g;
    if (p->probes >= BISECT_AFTER && (p->probes & 1u)) {
        g = (uint16_t)((lo + hi) / 2u);
    } else {
        /* the smallest lo + (hi - lo) * a / (a - b) over the pieces allowed at lo (a >= 0) and not
         * at hi (b < 0), kept as the fraction num / den */
        float num = 1.0f, den = 1.0f, span = (float)(hi - lo);
        uint8_t leg, i;
        for (leg = 0; leg < LEGS; leg++)
            for (i = 0; i < REGION_MARGINS; i++) {
                float a = p->m_lo[leg][i], b = p->m_hi[leg][i];
                if (b < 0.0f && a >= 0.0f && a * den < num * (a - b)) {
                    num = a;
                    den = a - b;
                }
            }
        g = (uint16_t)(lo + (uint16_t)(span * (num / den)));
    }
    if (g <= lo)
        g = (uint16_t)(lo + 1u);
    if (g >= hi)
        g = (uint16_t)(hi - 1u);
    return g;
}

/* a search has ended at scale lo / GRID */
static void search_done(gait_planner_t *p)
{
    float k = (float)p->lo * (1.0f / (float)GRID);
    uint8_t t = p->tripod, valid = (uint8_t)(p->lo > 0u);
    if (p->base.rot == 0.0f) { /* the translation alone */
        p->k_move = k;
        p->base = motion(p->request.x * k, p->request.y * k, p->request.rot);
        p->tgt_ok[t] = valid;
        if (p->request.rot != 0.0f) {
            p->stage = S_FULL;
            return;
        }
        /* no rotation: the motion just found is allowed as it is */
        k = 1.0f;
    } else {
        p->tgt_ok[t] = valid;
    }
    p->got[t] = scaled(p->base, k);
    p->ok[t] = 1;
    if (p->tgt_ok[t]) {
        uint8_t leg;
        for (leg = 0; leg < LEGS; leg++)
            p->target[t][leg] = p->tgt[leg];
    }
    p->tripod++;
    p->stage = p->tripod < 2u ? S_ZERO : S_PICK;
}

static void pick(gait_planner_t *p)
{
    float p0 = p->ok[0] ? progress(p->got[0]) : -1.0f, p1 = p->ok[1] ? progress(p->got[1]) : -1.0f;
    uint8_t t = (uint8_t)(p->last_raised ? 0u : 1u), leg; /* alternate unless the other is clearly better */
    if (t == 0 && p1 > p0 * NEAR_TIE && p1 > 0.0f)
        t = 1;
    else if (t == 1 && p0 > p1 * NEAR_TIE && p0 > 0.0f)
        t = 0;
    if (!p->ok[t] || progress(p->got[t]) < HW_GAIT_MIN_STEP_FRACTION * p->want) {
        p->stage = S_DONE_NONE;
        return;
    }
    p->plan.raised = t;
    p->plan.body = p->got[t];
    p->plan.fraction = progress(p->got[t]) / p->want;
    if (p->plan.fraction > 1.0f)
        p->plan.fraction = 1.0f;
    for (leg = 0; leg < LEGS; leg++) {
        p->plan.start[leg] = p->feet[leg];
        p->plan.target[leg] = p->target[t][leg];
    }
    p->stage = p->tgt_ok[t] ? S_DONE_STEP : S_FINAL;
}

static void copy_margins(float to[LEGS][REGION_MARGINS], float from[LEGS][REGION_MARGINS])
{
    uint8_t leg, i;
    for (leg = 0; leg < LEGS; leg++)
        for (i = 0; i < REGION_MARGINS; i++)
            to[leg][i] = from[leg][i];
}

static void copy_feet(vec2_t to[LEGS], const vec2_t from[LEGS])
{
    uint8_t leg;
    for (leg = 0; leg < LEGS; leg++)
        to[leg] = from[leg];
}

static void halve_margins(float m[LEGS][REGION_MARGINS])
{
    uint8_t leg, i;
    for (leg = 0; leg < LEGS; leg++)
        for (i = 0; i < REGION_MARGINS; i++)
            m[leg][i] = 0.5f * m[leg][i];
}

/* the probe of motion p->pm with tripod t raised: the grounded legs in one call, the raised ones
 * in the next, the neighbour pairs in two more (half of them in each, so that no call is much
 * longer than the others on the chip); 1 when done, its verdict in p->pok, the feet in
 * p->pq and the margins in p->pmg */
static uint8_t probe(gait_planner_t *p, uint8_t t)
{
    uint8_t ok;
    if (!p->probing) {
        p->probing = 1;
        p->ppart = 0;
        p->pok = 1;
    }
    if (p->ppart < 2u)
        ok = targets_part(p->reg, p->feet, t, p->pm, p->ppart, p->pq, p->pmg);
    else
        ok = pairs_part(p->reg, p->pq, p->ppart, p->pmg);
    if (!ok)
        p->pok = 0;
    if (++p->ppart < PROBE_PARTS)
        return 0;
    p->probing = 0;
    return 1;
}

uint8_t gait_planner_poll(gait_planner_t *p)
{
    for (;;) {
        uint8_t t = p->tripod;
        switch (p->stage) {
        case S_ZERO:
            /* no motion: the grounded feet where they are, the raised ones at neutral */
            if (!p->probing)
                p->pm = motion(0.0f, 0.0f, 0.0f);
            if (!probe(p, t))
                return GAIT_PLANNING;
            copy_margins(p->m_zero, p->pmg);
            copy_feet(p->tgt, p->pq);
            if (!p->pok) {
                p->tripod++;
                p->stage = p->tripod < 2u ? S_ZERO : S_PICK;
                return GAIT_PLANNING;
            }
            p->base = motion(p->request.x, p->request.y, 0.0f);
            if (p->request.x == 0.0f && p->request.y == 0.0f) { /* the translation is allowed: none */
                p->lo = GRID;
                search_done(p);
            } else {
                p->stage = S_FULL;
            }
            return GAIT_PLANNING;
        case S_FULL:
            if (!p->probing)
                p->pm = p->base;
            if (!probe(p, t))
                return GAIT_PLANNING;
            copy_feet(p->tgt, p->pq);
            if (p->pok) {
                p->lo = GRID;
                search_done(p);
                return GAIT_PLANNING;
            }
            copy_margins(p->m_hi, p->pmg);
            copy_margins(p->m_lo, p->m_zero);
            p->lo = 0;
            p->hi = GRID;
            p->probes = 0;
            p->stage = S_SEARCH;
            return GAIT_PLANNING;
        case S_SEARCH:
            if (!p->probing) {
                if ((uint16_t)(p->hi - p->lo) <= 1u) {
                    search_done(p);
                    continue;
                }
                p->g = next_probe(p);
                p->probes++;
                p->pm = scaled(p->base, (float)p->g * (1.0f / (float)GRID));
            }
            if (!probe(p, t))
                return GAIT_PLANNING;
            if (p->pok) {
                p->lo = p->g;
                copy_margins(p->m_lo, p->pmg);
                copy_feet(p->tgt, p->pq);
            } else {
                p->hi = p->g;
                copy_margins(p->m_hi, p->pmg);
            }
            /* the same end moved twice (the margins bend): the other end's margins halved, so
             * that the next estimate goes further toward it (the Illinois rule) */
            if (p->probes >= 2u && p->pok == p->last_pok)
                halve_margins(p->pok ? p->m_hi : p->m_lo);
            p->last_pok = p->pok;
            return GAIT_PLANNING;
        case S_PICK:
            pick(p);
            continue;
        case S_FINAL:
            if (!p->probing)
                p->pm = p->plan.body;
            if (!probe(p, p->plan.raised))
                return GAIT_PLANNING;
            copy_feet(p->plan.target, p->pq);
            p->stage = S_DONE_STEP;
            return GAIT_PLANNING;
        case S_DONE_STEP:
            return 1;
        default:
            return 0;
        }
    }
}

uint8_t gait_plan_step(const leg_regions_t *reg, const vec2_t feet[LEGS], body_motion_t request,
                       uint8_t last_raised, step_plan_t *out)
{
    gait_planner_t p;
    uint8_t r;
    gait_planner_begin(&p, reg, feet, request, last_raised);
    while ((r = gait_planner_poll(&p)) == GAIT_PLANNING)
        ;
    if (r)
        *out = p.plan;
    return r;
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
