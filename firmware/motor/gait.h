/* The tripod gait planner (reference 4.3), pure: current feet and a requested body motion in,
 * one step out. Each step lifts one tripod ({LF, RM, LB} or {RF, LM, RB}) and swings it to
 * where it lands half a step ahead of neutral, while the grounded tripod pushes the body by the
 * step's motion. Both tripods are planned and the one whose grounded legs carry the body further
 * is taken (near-ties alternate). The motion is scaled down until every foot's path is inside
 * its leg region (leg_region.h: its own pieces, and its neighbours' legs at the step's end):
 * first the translation alone, then translation and rotation together, so a rotation is
 * not scaled away with a blocked translation (2016's rule). */
#ifndef GAIT_H
#define GAIT_H

#include <stdint.h>
#include "leg_region.h"

typedef struct {
    float x, y;  /* translation, metres, in the body frame at the start of the step */
    float rot;   /* counter-clockwise, radians */
} body_motion_t;

typedef struct {
    uint8_t raised;           /* the tripod that swings (0 or 1) */
    vec2_t start[LEGS];       /* feet before the step, joint-relative */
    vec2_t target[LEGS];      /* feet after it */
    body_motion_t body;       /* what the step moves the body by */
    float fraction;           /* achieved share of the requested motion, 0..1 */
} step_plan_t;

/* A walk command in hundredths of [-1, 1]: (x, y) clipped to the unit disk times
 * HW_GAIT_MAX_STEP_TRANSLATION, rotation times HW_GAIT_MAX_STEP_ROTATION. */
body_motion_t gait_request_from_command(int8_t x, int8_t y, int8_t rot);
uint8_t gait_request_is_zero(body_motion_t m);

/* One step toward the request. Returns 1 and the plan, or 0 when neither tripod can achieve at
 * least HW_GAIT_MIN_STEP_FRACTION of it (then reposition, see below). last_raised breaks ties.
 * The whole planner at once: gait_planner_begin and gait_planner_poll until it is done. */
uint8_t gait_plan_step(const leg_regions_t *reg, const vec2_t feet[LEGS], body_motion_t request,
                       uint8_t last_raised, step_plan_t *out);

/* The same plan a probe at a time, for a main loop that must not block: each gait_planner_poll
 * does a quarter of a probe of one candidate motion: it places one tripod's feet and tests their
 * paths against their own pieces of the regions (the grounded tripod in one call, the raised one
 * in the next), or tests half of the neighbour pairs at the step's end (each of the last two),
 * and a step takes about 12 probes on average (at most about 35). Each
 * scale is searched on the grid of 1/1024 as a bisection would find it (the largest k whose
 * motion is allowed, with k + 1/1024 not), but the probes are placed where the regions' margins,
 * interpolated per piece, put the edge (Illinois rule; after six probes every other one bisects,
 * so a search always ends). */
#define GAIT_PLANNING 2u
typedef struct {
    const leg_regions_t *reg;
    vec2_t feet[LEGS];
    body_motion_t request, base, got[2];
    vec2_t tgt[LEGS];                  /* the feet of the current tripod's last allowed probe */
    vec2_t target[2][LEGS];            /* each tripod's result */
    float m_zero[LEGS][REGION_MARGINS], m_lo[LEGS][REGION_MARGINS], m_hi[LEGS][REGION_MARGINS];
    float want;
    uint16_t lo, hi, g;                /* the bracket, in 1/1024: lo allowed, hi not; the probe */
    body_motion_t pm;                  /* the probe under way: its motion, feet, margins */
    vec2_t pq[LEGS];
    float pmg[LEGS][REGION_MARGINS];
    uint8_t probing, ppart, pok, last_pok;
    uint8_t stage, tripod, last_raised, ok[2], tgt_ok[2], probes;
    float k_move;
    step_plan_t plan;
} gait_planner_t;

void gait_planner_begin(gait_planner_t *p, const leg_regions_t *reg, const vec2_t feet[LEGS],
                        body_motion_t request, uint8_t last_raised);
/* one probe; GAIT_PLANNING while under way, then 1 (the step in p->plan) or 0 as gait_plan_step */
uint8_t gait_planner_poll(gait_planner_t *p);
/* A step that swings one tripod's feet to neutral while the body stays put. */
void gait_plan_reposition(const vec2_t feet[LEGS], uint8_t tripod, step_plan_t *out);
/* the tripod whose feet are furthest from neutral (summed distance); tripod 0 when the sums are
 * within 0.5 mm of each other */
uint8_t gait_tripod_furthest_from_neutral(const vec2_t feet[LEGS]);
/* 1 when every foot of the tripod is within tol metres of neutral */
uint8_t gait_tripod_at_neutral(const vec2_t feet[LEGS], uint8_t tripod, float tol);

/* where a ground-fixed point (body frame) is in the body frame after the motion */
vec2_t gait_after_motion(vec2_t body_point, body_motion_t m);

#endif
