/* The stand-up's poses (robot.json motor.standup), pure. Pose i of STANDUP_POSES puts every foot
 * at heights[i]: the first inset of the way from its joint to its neutral foot, the last on the
 * neutral foot (the standard stance at grounded height), the ones between on the straight line
 * from the one to the other. */
#ifndef STANDUP_H
#define STANDUP_H

#include <stdint.h>
#include "leg_geometry.h"

#define STANDUP_POSES HW_STANDUP_HEIGHTS_COUNT

/* the feet of pose i (joint-relative, heights relative to the coxa joint); i past the last gives the last */
void standup_pose(uint8_t i, foot3_t pose[LEGS]);

#endif
