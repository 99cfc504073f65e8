#include <math.h>

#include "fmath.h"

#include "leg_region.h"

static const uint8_t neighbours[HW_GAIT_NEIGHBOUR_COUNT][2] = HW_GAIT_NEIGHBOURS;

static void add_plane(leg_region_t *g, vec2_t n, float c)
{
    if (g->planes < REGION_MAX_PLANES) {
        g->n[g->planes] = n;
        g->c[g->planes] = c;
        g->planes++;
    }
}

/* half-plane keeping leg a's foot on its side of the bisector of a's and b's neutral feet */
static void add_bisector(leg_region_t *g, uint8_t a, uint8_t b)
{
    vec2_t pa = vec2_add(leg_mount(a), leg_neutral(a)), pb = vec2_add(leg_mount(b), leg_neutral(b));
    vec2_t d = vec2_sub(pa, pb), mid = vec2_scale(vec2_add(pa, pb), 0.5f);
    vec2_t n = vec2_scale(d, 1.0f / vec2_len(d));
    add_plane(g, n, HW_GAIT_NEIGHBOUR_MARGIN + vec2_dot(n, vec2_sub(mid, leg_mount(a))));
}

void leg_regions_build(leg_regions_t *r)
{
    uint8_t leg, i;
    for (leg = 0; leg < LEGS; leg++) {
        leg_region_t *g = &r->leg[leg];
        float c, s;
        fm_sincos(leg_mount_yaw(leg), &s, &c);
        g->planes = 0;
        add_plane(g, vec2(c, s), HW_GAIT_MIN_OUTWARD);
        for (i = 0; i < HW_GAIT_NEIGHBOUR_COUNT; i++) {
            if (neighbours[i][0] == leg)
                add_bisector(g, leg, neighbours[i][1]);
            else if (neighbours[i][1] == leg)
                add_bisector(g, leg, neighbours[i][0]);
        }
    }
}

uint8_t leg_region_contains(const leg_regions_t *r, uint8_t leg, vec2_t p, float eps)
{
    const leg_region_t *g = &r->leg[leg];
    uint8_t i;
    if (!isfinite(p.x) || !isfinite(p.y))
        return 0;
    if (vec2_dot(p, p) > (HW_MAX_REACH + eps) * (HW_MAX_REACH + eps))
        return 0;
    for (i = 0; i < g->planes; i++)
        if (vec2_dot(g->n[i], p) < g->c[i] - eps)
            return 0;
    return 1;
}

uint8_t leg_region_margins(const leg_regions_t *r, uint8_t leg, vec2_t p, float margin[REGION_MARGINS])
{
    const leg_region_t *g = &r->leg[leg];
    uint8_t i, ok = 1;
    float d;
    if (!isfinite(p.x) || !isfinite(p.y)) {
        for (i = 0; i < REGION_MARGINS; i++)
            margin[i] = -1.0f;
        return 0;
    }
    /* the same comparisons as leg_region_contains with eps = 0 */
    d = p.x * p.x + p.y * p.y;
    if (d > HW_MAX_REACH * HW_MAX_REACH)
        ok = 0;
    margin[REGION_MAX_PLANES] = HW_MAX_REACH - sqrtf(d);
    for (i = 0; i < REGION_MAX_PLANES; i++) {
        if (i < g->planes) {
            float v = g->n[i].x * p.x + g->n[i].y * p.y;
            if (v < g->c[i])
                ok = 0;
            margin[i] = v - g->c[i];
        } else {
            margin[i] = 1.0f;
        }
    }
    return ok;
}
