#include <math.h>

#include "fmath.h"

#include "leg_region.h"

static const uint8_t neighbours[HW_GAIT_NEIGHBOUR_COUNT][2] = HW_GAIT_NEIGHBOURS;

void leg_regions_build(leg_regions_t *r)
{
    uint8_t leg, i;
    for (leg = 0; leg < LEGS; leg++) {
        leg_region_t *g = &r->leg[leg];
        float c, s, yaw = leg_mount_yaw(leg);
        /* the ray at yaw + half is the counter-clockwise edge: inward is clockwise of it */
        fm_sincos(yaw + HW_GAIT_COXA_HALF_ANGLE, &s, &c);
        g->wedge[0] = vec2(s, -c);
        fm_sincos(yaw - HW_GAIT_COXA_HALF_ANGLE, &s, &c);
        g->wedge[1] = vec2(-s, c);
        g->neighbours = 0;
        for (i = 0; i < HW_GAIT_NEIGHBOUR_COUNT; i++) {
            uint8_t other = neighbours[i][0] == leg ? neighbours[i][1] : neighbours[i][1] == leg ? neighbours[i][0] : LEGS;
            if (other < LEGS && g->neighbours < REGION_NEIGHBOURS)
                g->neighbour[g->neighbours++] = other;
        }
    }
}

/* squared distance from p to the segment a -> b (a == b: to the point) */
static float point_segment_sq(vec2_t p, vec2_t a, vec2_t b)
{
    float dx = b.x - a.x, dy = b.y - a.y, px = p.x - a.x, py = p.y - a.y;
    float dd = dx * dx + dy * dy, t = dd > 0.0f ? (px * dx + py * dy) / dd : 0.0f;
    if (t < 0.0f)
        t = 0.0f;
    else if (t > 1.0f)
        t = 1.0f;
    px -= t * dx;
    py -= t * dy;
    return px * px + py * py;
}

uint8_t leg_region_own(const leg_regions_t *r, uint8_t leg, vec2_t a, vec2_t b, float margin[REGION_MARGINS])
{
    const leg_region_t *g = &r->leg[leg];
    uint8_t i, ok = 1;
    if (!isfinite(a.x) || !isfinite(a.y) || !isfinite(b.x) || !isfinite(b.y)) {
        for (i = 0; i < REGION_MARGINS; i++)
            margin[i] = -1.0f;
        return 0;
    }
    for (i = 0; i < 2u; i++) {
        margin[RM_WEDGE_CCW + i] = g->wedge[i].x * b.x + g->wedge[i].y * b.y;
        if (margin[RM_WEDGE_CCW + i] < 0.0f)
            ok = 0;
    }
    /* the reach as R - |b|, nearly straight along a path (an estimate the planner interpolates) */
    margin[RM_REACH] = HW_MAX_REACH - sqrtf(b.x * b.x + b.y * b.y);
    if (b.x * b.x + b.y * b.y > HW_MAX_REACH * HW_MAX_REACH)
        ok = 0;
    margin[RM_INNER] = sqrtf(point_segment_sq(vec2(0.0f, 0.0f), a, b)) - HW_GAIT_INNER_RADIUS;
    if (margin[RM_INNER] < 0.0f)
        ok = 0;
    return ok;
}

/* the cross product (b - o) x (c - o): its sign says on which side of o -> b the point c lies */
static float side(vec2_t o, vec2_t b, vec2_t c)
{
    return (b.x - o.x) * (c.y - o.y) - (b.y - o.y) * (c.x - o.x);
}

float leg_pair_margin(uint8_t a, vec2_t foot_a, uint8_t b, vec2_t foot_b)
{
    vec2_t ja = leg_mount(a), jb = leg_mount(b);
    vec2_t fa = vec2(ja.x + foot_a.x, ja.y + foot_a.y), fb = vec2(jb.x + foot_b.x, jb.y + foot_b.y);
    float d, e;
    if (!isfinite(fa.x) || !isfinite(fa.y) || !isfinite(fb.x) || !isfinite(fb.y))
        return -HW_GAIT_LEG_CLEARANCE;
    if ((side(ja, fa, jb) > 0.0f) != (side(ja, fa, fb) > 0.0f) && (side(jb, fb, ja) > 0.0f) != (side(jb, fb, fa) > 0.0f))
        return -HW_GAIT_LEG_CLEARANCE;
    /* apart: the least distance is from an end of one line to the other. The feet alone are
     * measured: within the wedges no line comes within the clearance and 2 cm of a neighbour's
     * joint (test_motor_ik), so where a joint is the closest the margin is positive all the same */
    d = point_segment_sq(fa, jb, fb);
    e = point_segment_sq(fb, ja, fa);
    return sqrtf(e < d ? e : d) - HW_GAIT_LEG_CLEARANCE;
}

static uint8_t slot(const leg_region_t *g, uint8_t other)
{
    return (uint8_t)(g->neighbour[0] == other ? RM_NEIGHBOUR_A : RM_NEIGHBOUR_B);
}

uint8_t leg_regions_pairs(const leg_regions_t *r, const vec2_t feet[LEGS], float margin[LEGS][REGION_MARGINS],
                          uint8_t first, uint8_t count)
{
    uint8_t i, ok = 1;
    for (i = first; i < HW_GAIT_NEIGHBOUR_COUNT && i < first + count; i++) {
        uint8_t a = neighbours[i][0], b = neighbours[i][1];
        float m = leg_pair_margin(a, feet[a], b, feet[b]);
        margin[a][slot(&r->leg[a], b)] = m;
        margin[b][slot(&r->leg[b], a)] = m;
        if (m < 0.0f)
            ok = 0;
    }
    return ok;
}

uint8_t leg_regions_hold(const leg_regions_t *r, const vec2_t feet[LEGS], float eps)
{
    uint8_t leg, i;
    for (leg = 0; leg < LEGS; leg++)
        if (!leg_region_contains(r, leg, feet[leg], eps))
            return 0;
    for (i = 0; i < HW_GAIT_NEIGHBOUR_COUNT; i++)
        if (!(leg_pair_margin(neighbours[i][0], feet[neighbours[i][0]], neighbours[i][1], feet[neighbours[i][1]]) >= -eps))
            return 0;
    return 1;
}

uint8_t leg_region_contains(const leg_regions_t *r, uint8_t leg, vec2_t p, float eps)
{
    float m[REGION_MARGINS];
    uint8_t i;
    (void)leg_region_own(r, leg, p, p, m);
    for (i = RM_WEDGE_CCW; i <= RM_INNER; i++)
        if (!(m[i] >= -eps))
            return 0;
    return 1;
}
