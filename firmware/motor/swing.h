/* A planned step as smooth sub-steps, pure: lift (the swing tripod rises), carry (it moves to
 * its targets at HW_GAIT_SWING_LIFT_HEIGHT while the grounded tripod pushes the body in
 * lock-step), lower (it comes down on its targets). The carry's shares also go with the last lift
 * sub-step and the first lower one, the feet off the ground there; the first lift sub-step rises
 * in place and the last lower one comes down in place. Every foot moves on the straight segment
 * between its start and target, so the leg regions hold at every sub-step. */
#ifndef SWING_H
#define SWING_H

#include <stdint.h>
#include "gait.h"

typedef enum { PHASE_LIFT = 0, PHASE_CARRY, PHASE_LOWER } swing_phase_t;

#define SWING_SUBSTEPS (HW_GAIT_LIFT_SUBSTEPS + HW_GAIT_CARRY_SUBSTEPS + HW_GAIT_LOWER_SUBSTEPS)

/* the feet at the end of sub-step k (0 .. SWING_SUBSTEPS-1); returns its phase */
swing_phase_t swing_substep(const step_plan_t *plan, uint8_t k, foot3_t out[LEGS]);

/* share of the carry done at the end of sub-step k: 0 after the first lift sub-step, 1 after the
 * first lower one (from the carry's first sub-step when there is one lift or lower sub-step) */
float swing_carried(uint8_t k);

/* A stop after sub-step k: the step ends where sub-step k left the feet. Every foot keeps its
 * horizontal position there (on its straight segment, so inside its region), the raised tripod
 * comes down in place through the lower sub-steps, and the plan is rewritten to what was done
 * (start = target = those feet, body motion and fraction scaled by the share of the carry done).
 * Returns the sub-step to go on with: the first lower sub-step that brings the raised feet below
 * where sub-step k left them, or SWING_SUBSTEPS when all six are already down. A stop during the
 * lower phase changes nothing (returns k + 1). */
uint8_t swing_cut(step_plan_t *plan, uint8_t k);

#endif
