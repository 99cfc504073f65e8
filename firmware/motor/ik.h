/* Inverse and forward kinematics of one leg (reference 4.2), pure functions.
 *
 * Servo angles are what each servo turns away from its centre, in radians: coxa counter-clockwise
 * seen from above, femur up, tibia up (its bend below the femur line is negative). They include
 * the joint offsets of robot.json, so 0 is the servo at its centre position:
 *   femur = elevation of the femur above horizontal + HW_FEMUR_OFFSET_RAD
 *   tibia = angle of the tibia relative to the femur's extension + HW_TIBIA_OFFSET_RAD */
#ifndef IK_H
#define IK_H

#include <stdint.h>
#include "leg_geometry.h"

typedef struct {
    float coxa, femur, tibia;
} joint_angles_t;

typedef enum {
    IK_OK = 0,
    IK_NOT_FINITE,   /* a coordinate is NaN or infinite */
    IK_TOO_FAR,      /* beyond femur + tibia from the femur joint */
    IK_TOO_CLOSE,    /* nearer the femur joint than tibia - femur: the knee cannot fold that far;
                      * or within 0.1 mm of the coxa's axis, where the coxa has no direction */
    IK_JOINT_LIMIT   /* reachable only with a servo beyond HW_JOINT_LIMIT */
} ik_result_t;

/* foot: joint-relative, robot orientation, height relative to the coxa joint. On anything but
 * IK_OK, *out is left untouched, so no NaN or clamped guess can reach a servo. */
ik_result_t ik_leg(uint8_t leg, foot3_t foot, joint_angles_t *out);
/* The same IK in three parts of about a third of its cost each (the coxa, the femur, the tibia
 * and the limits), for a main loop that must not block: ik_job_begin, then ik_job_step until it
 * returns 1 with the result (and *out on IK_OK, untouched otherwise). ik_leg is these at once. */
typedef struct {
    foot3_t foot;
    float r, d, coxa, femur;
    uint8_t leg, part;
} ik_job_t;
void ik_job_begin(ik_job_t *j, uint8_t leg, foot3_t foot);
uint8_t ik_job_step(ik_job_t *j, ik_result_t *result, joint_angles_t *out);
/* the foot position the servo angles put the foot at (same frame as ik_leg) */
foot3_t fk_leg(uint8_t leg, const joint_angles_t *a);
const char *ik_result_name(ik_result_t r);

#endif
