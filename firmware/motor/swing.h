/* A planned step as smooth sub-steps, pure, in one of two gaits. The normal gait: lift (the swing
 * tripod rises), carry (it moves to its targets at HW_GAIT_SWING_LIFT_HEIGHT while the grounded
 * tripod pushes the body in lock-step), lower (it comes down on its targets); the carry's shares
 * also go with the last lift sub-step and the first lower one, the feet off the ground there; the
 * first lift sub-step rises in place and the last lower one comes down in place. The obstacle gait
 * is a box step over a bar: every foot's ground HW_GAIT_OBSTACLE_BODY_RAISE lower (the body that
 * much higher, which the knees need for the lift), the swing tripod rising in place to
 * HW_GAIT_OBSTACLE_LIFT_HEIGHT over the lift sub-steps, carried at that height only, and coming
 * down in place: no foot moves sideways below the full lift. In both every foot moves on the
 * straight segment between its start and target, so the leg regions hold at every sub-step. */
#ifndef SWING_H
#define SWING_H

#include <stdint.h>
#include "gait.h"

typedef enum { PHASE_LIFT = 0, PHASE_CARRY, PHASE_LOWER } swing_phase_t;

/* the normal gait's sub-steps (the obstacle gait's: swing_gait_substeps) */
#define SWING_SUBSTEPS (HW_GAIT_LIFT_SUBSTEPS + HW_GAIT_CARRY_SUBSTEPS + HW_GAIT_LOWER_SUBSTEPS)

typedef enum { SWING_NORMAL = 0, SWING_OBSTACLE } swing_gait_t;

uint8_t swing_gait_substeps(swing_gait_t gait);

/* the feet at the end of sub-step k (0 .. its gait's sub-steps - 1); returns its phase */
swing_phase_t swing_gait_substep(swing_gait_t gait, const step_plan_t *plan, uint8_t k, foot3_t out[LEGS]);
swing_phase_t swing_substep(const step_plan_t *plan, uint8_t k, foot3_t out[LEGS]); /* normal gait */

/* share of the carry done at the end of sub-step k. Normal gait: 0 after the first lift sub-step,
 * 1 after the first lower one (from the carry's first sub-step when there is one lift or lower
 * sub-step). Obstacle gait: 0 after the lift, 1 after the last carry sub-step. */
float swing_gait_carried(swing_gait_t gait, uint8_t k);
float swing_carried(uint8_t k); /* normal gait */

/* 1 when sub-step k ends where the obstacle gait's raised feet turn or go on vertically: every
 * lift and lower sub-step and the last carry one. Its raised servos must reach their goals there
 * (a servo's path between two goals is a straight line in joint space, not in space: from one goal
 * to the next it bulges, and sub-steps run together bulge as much as one long one). */
uint8_t swing_gait_vertical(swing_gait_t gait, uint8_t k);

/* the grounded feet's height in the gait (relative to the coxa joints) */
float swing_gait_ground(swing_gait_t gait);

/* A stop after sub-step k: the step ends where sub-step k left the feet. Every foot keeps its
 * horizontal position there (on its straight segment, so inside its region), the raised tripod
 * comes down in place through the lower sub-steps, and the plan is rewritten to what was done
 * (start = target = those feet, body motion and fraction scaled by the share of the carry done).
 * Returns the sub-step to go on with: the first lower sub-step that brings the raised feet below
 * where sub-step k left them, or the gait's sub-steps when all six are already down. A stop during the
 * lower phase changes nothing (returns k + 1). */
uint8_t swing_gait_cut(swing_gait_t gait, step_plan_t *plan, uint8_t k);
uint8_t swing_cut(step_plan_t *plan, uint8_t k); /* normal gait */

#endif
