#include "swing.h"

/* A gait's sub-steps: lift, carry, lower; the carry's shares go with sub-steps from .. to. */
typedef struct {
    uint8_t lift, lower, carry_end, from, to;
    float ground, height;
} profile_t;

/* The normal gait's carry also takes the last lift sub-step and the first lower one (when there
 * are two or more of each): the raised feet are off the ground there (rising from the first lift
 * sub-step's height, coming down to the last lower one's), and the joints that lift (femur, tibia)
 * and those that carry (mostly the coxae) move together instead of one after the other. The first
 * lift sub-step and the last lower one stay vertical: the feet leave and meet the ground in place.
 * The obstacle gait's box step carries in the carry sub-steps only, at the full lift: no foot moves
 * sideways below it. */
static profile_t profile(swing_gait_t gait)
{
    profile_t p;
    if (gait == SWING_OBSTACLE) {
        p.lift = HW_GAIT_OBSTACLE_LIFT_SUBSTEPS;
        p.lower = HW_GAIT_OBSTACLE_LOWER_SUBSTEPS;
        p.carry_end = (uint8_t)(p.lift + HW_GAIT_CARRY_SUBSTEPS);
        p.from = p.lift;
        p.to = (uint8_t)(p.carry_end - 1u);
        p.ground = HW_GROUNDED_HEIGHT - HW_GAIT_OBSTACLE_BODY_RAISE;
        p.height = HW_GAIT_OBSTACLE_LIFT_HEIGHT;
    } else {
        p.lift = HW_GAIT_LIFT_SUBSTEPS;
        p.lower = HW_GAIT_LOWER_SUBSTEPS;
        p.carry_end = (uint8_t)(p.lift + HW_GAIT_CARRY_SUBSTEPS);
        p.from = (uint8_t)(p.lift >= 2u ? p.lift - 1u : p.lift);
        p.to = (uint8_t)(p.lower >= 2u ? p.carry_end : p.carry_end - 1u);
        p.ground = HW_GROUNDED_HEIGHT;
        p.height = HW_GAIT_SWING_LIFT_HEIGHT;
    }
    return p;
}

static vec2_t lerp(vec2_t a, vec2_t b, float f)
{
    return vec2_add(a, vec2_scale(vec2_sub(b, a), f));
}

uint8_t swing_gait_substeps(swing_gait_t gait)
{
    profile_t p = profile(gait);
    return (uint8_t)(p.carry_end + p.lower);
}

float swing_gait_ground(swing_gait_t gait)
{
    return profile(gait).ground;
}

uint8_t swing_gait_vertical(swing_gait_t gait, uint8_t k)
{
    profile_t p = profile(gait);
    return (uint8_t)(gait == SWING_OBSTACLE && !(k >= p.lift && k + 1u < p.carry_end));
}

float swing_gait_carried(swing_gait_t gait, uint8_t k)
{
    profile_t p = profile(gait);
    if (k < p.from)
        return 0.0f;
    if (k < p.to)
        return (float)(k - p.from + 1u) / (float)(p.to - p.from + 1u);
    return 1.0f;
}

float swing_carried(uint8_t k)
{
    return swing_gait_carried(SWING_NORMAL, k);
}

swing_phase_t swing_gait_substep(swing_gait_t gait, const step_plan_t *plan, uint8_t k, foot3_t out[LEGS])
{
    profile_t p = profile(gait);
    swing_phase_t phase;
    float carry = swing_gait_carried(gait, k), lift;
    uint8_t leg;
    if (k < p.lift) {
        phase = PHASE_LIFT;
        lift = (float)(k + 1u) / (float)p.lift;
    } else if (k < p.carry_end) {
        phase = PHASE_CARRY;
        lift = 1.0f;
    } else {
        phase = PHASE_LOWER;
        lift = 1.0f - (float)(k - p.carry_end + 1u) / (float)p.lower;
        if (lift < 0.0f)
            lift = 0.0f;
    }
    for (leg = 0; leg < LEGS; leg++) {
        vec2_t q = lerp(plan->start[leg], plan->target[leg], carry);
        out[leg].x = q.x;
        out[leg].y = q.y;
        out[leg].h = p.ground + (leg_tripod(leg) == plan->raised ? lift * p.height : 0.0f);
    }
    return phase;
}

swing_phase_t swing_substep(const step_plan_t *plan, uint8_t k, foot3_t out[LEGS])
{
    return swing_gait_substep(SWING_NORMAL, plan, k, out);
}

uint8_t swing_gait_cut(swing_gait_t gait, step_plan_t *plan, uint8_t k)
{
    profile_t p = profile(gait);
    foot3_t f[LEGS];
    float c = swing_gait_carried(gait, k);
    /* where sub-step k left the raised feet, as a share of the lift: up_num / lift */
    uint16_t up_num = k < p.lift ? (uint16_t)(k + 1u) : (uint16_t)p.lift;
    uint8_t leg, j;
    if (k >= p.carry_end)
        return (uint8_t)(k + 1u);
    (void)swing_gait_substep(gait, plan, k, f);
    for (leg = 0; leg < LEGS; leg++) {
        plan->start[leg] = vec2(f[leg].x, f[leg].y);
        plan->target[leg] = plan->start[leg];
    }
    plan->body.x *= c;
    plan->body.y *= c;
    plan->body.rot *= c;
    plan->fraction *= c;
    /* lower sub-step j leaves them at (lower - j - 1) / lower: take the first one below up_num / lift */
    for (j = 0; j + 1u < p.lower; j++)
        if ((uint16_t)(p.lower - j - 1u) * p.lift < up_num * p.lower)
            break;
    return (uint8_t)(p.carry_end + j);
}

uint8_t swing_cut(step_plan_t *plan, uint8_t k)
{
    return swing_gait_cut(SWING_NORMAL, plan, k);
}
