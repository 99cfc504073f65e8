#include "swing.h"

#define CARRY_END (HW_GAIT_LIFT_SUBSTEPS + HW_GAIT_CARRY_SUBSTEPS)
/* The carry also takes the last lift sub-step and the first lower one (when there are two or more
 * of each): the raised feet are off the ground there (rising from the first lift sub-step's
 * height, coming down to the last lower one's), and the joints that lift (femur, tibia) and those
 * that carry (mostly the coxae) move together instead of one after the other. The first lift
 * sub-step and the last lower one stay vertical: the feet leave and meet the ground in place. */
#define CARRY_FROM (HW_GAIT_LIFT_SUBSTEPS >= 2u ? HW_GAIT_LIFT_SUBSTEPS - 1u : HW_GAIT_LIFT_SUBSTEPS)
#define CARRY_TO (HW_GAIT_LOWER_SUBSTEPS >= 2u ? CARRY_END : CARRY_END - 1u)  /* the last carrying */
#define CARRY_SHARES (CARRY_TO - CARRY_FROM + 1u)

static vec2_t lerp(vec2_t a, vec2_t b, float f)
{
    return vec2_add(a, vec2_scale(vec2_sub(b, a), f));
}

float swing_carried(uint8_t k)
{
    if (k < CARRY_FROM)
        return 0.0f;
    if (k < CARRY_TO)
        return (float)(k - CARRY_FROM + 1u) / (float)CARRY_SHARES;
    return 1.0f;
}

swing_phase_t swing_substep(const step_plan_t *plan, uint8_t k, foot3_t out[LEGS])
{
    swing_phase_t phase;
    float carry = swing_carried(k), lift;
    uint8_t leg;
    if (k < HW_GAIT_LIFT_SUBSTEPS) {
        phase = PHASE_LIFT;
        lift = (float)(k + 1u) / (float)HW_GAIT_LIFT_SUBSTEPS;
    } else if (k < CARRY_END) {
        phase = PHASE_CARRY;
        lift = 1.0f;
    } else {
        phase = PHASE_LOWER;
        lift = 1.0f - (float)(k - CARRY_END + 1u) / (float)HW_GAIT_LOWER_SUBSTEPS;
        if (lift < 0.0f)
            lift = 0.0f;
    }
    for (leg = 0; leg < LEGS; leg++) {
        vec2_t p = lerp(plan->start[leg], plan->target[leg], carry);
        out[leg].x = p.x;
        out[leg].y = p.y;
        out[leg].h = HW_GROUNDED_HEIGHT + (leg_tripod(leg) == plan->raised ? lift * HW_GAIT_SWING_LIFT_HEIGHT : 0.0f);
    }
    return phase;
}

uint8_t swing_cut(step_plan_t *plan, uint8_t k)
{
    foot3_t f[LEGS];
    float c = swing_carried(k);
    /* where sub-step k left the raised feet, as a share of the lift: up_num / LIFT */
    uint16_t up_num = k < HW_GAIT_LIFT_SUBSTEPS ? (uint16_t)(k + 1u) : (uint16_t)HW_GAIT_LIFT_SUBSTEPS;
    uint8_t leg, j;
    if (k >= CARRY_END)
        return (uint8_t)(k + 1u);
    (void)swing_substep(plan, k, f);
    for (leg = 0; leg < LEGS; leg++) {
        plan->start[leg] = vec2(f[leg].x, f[leg].y);
        plan->target[leg] = plan->start[leg];
    }
    plan->body.x *= c;
    plan->body.y *= c;
    plan->body.rot *= c;
    plan->fraction *= c;
    /* lower sub-step j leaves them at (LOWER - j - 1) / LOWER: take the first one below up_num / LIFT */
    for (j = 0; j + 1u < HW_GAIT_LOWER_SUBSTEPS; j++)
        if ((uint16_t)(HW_GAIT_LOWER_SUBSTEPS - j - 1u) * HW_GAIT_LIFT_SUBSTEPS < up_num * HW_GAIT_LOWER_SUBSTEPS)
            break;
    return (uint8_t)(CARRY_END + j);
}
