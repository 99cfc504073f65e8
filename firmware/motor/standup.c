#include "standup.h"

#if HW_STANDUP_HEIGHTS_COUNT < 2
#error "robot.json motor.standup.heights: at least two, the inset pose's and the standard stance's"
#endif

static const float heights[STANDUP_POSES] = HW_STANDUP_HEIGHTS;

void standup_pose(uint8_t i, foot3_t pose[LEGS])
{
    uint8_t leg;
    float k;
    if (i >= STANDUP_POSES)
        i = (uint8_t)(STANDUP_POSES - 1u);
    /* the last pose on the neutral feet exactly: the stance after it finds both tripods there */
    k = i + 1u == STANDUP_POSES ? 1.0f
                                : HW_STANDUP_INSET + (1.0f - HW_STANDUP_INSET) * (float)i / (float)(STANDUP_POSES - 1u);
    for (leg = 0; leg < LEGS; leg++) {
        vec2_t n = leg_neutral(leg);
        pose[leg].x = n.x * k;
        pose[leg].y = n.y * k;
        pose[leg].h = heights[i];
    }
}
