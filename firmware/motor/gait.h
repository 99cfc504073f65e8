/* The tripod gait planner (reference 4.3), pure: current feet and a requested body motion in,
 * one step out. Each step lifts one tripod ({LF, RM, LB} or {RF, LM, RB}) and swings it to
 * where it lands half a step ahead of neutral, while the grounded tripod pushes the body by the
 * step's motion. Both tripods are planned and the one whose grounded legs carry the body further
 * is taken (near-ties alternate). The motion is scaled down until every foot's target is inside
 * its leg region (leg_region.h): first the translation alone, then translation and rotation
 * together, so a rotation is not scaled away with a blocked translation (2016's rule). */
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
 * least HW_GAIT_MIN_STEP_FRACTION of it (then reposition, see below). last_raised breaks ties. */
uint8_t gait_plan_step(const leg_regions_t *reg, const vec2_t feet[LEGS], body_motion_t request,
                       uint8_t last_raised, step_plan_t *out);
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
