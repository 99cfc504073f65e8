/* The motion executor: carries out one move at a time, a pose (all feet to given points) or a
 * planned step (its gait's sub-steps, swing.h: the normal gait or the obstacle gait's box step,
 * the one asked for when the step starts), advanced by motion_poll(). Each sub-step: IK of all
 * six feet, one SYNC_WRITE of the 18 goals (in the obstacle gait with a moving speed per servo),
 * then position sweeps until every answering servo is within the phase's threshold (lift, carry,
 * lower, pose; in the obstacle gait, where a raised foot goes vertically or turns, its servos
 * within the corner threshold) or the sub-step times out. A foot the IK refuses keeps its previous
 * goals and is reported; nothing else ever reaches a servo.
 * A stop (motion_stop) ends a step at the next sub-step boundary: no more carry, the raised
 * tripod set down where it is (swing_gait_cut), the plan rewritten to what was done. */
#ifndef MOTION_H
#define MOTION_H

#include <stdint.h>
#include "debug_log.h"
#include "ik.h"
#include "servos.h"
#include "swing.h"

typedef enum { MOVE_NONE = 0, MOVE_POSE, MOVE_STEP } move_kind_t;

/* The goals of a sub-step's six feet, a third of an IK call per main loop (ik_job_step; six whole
 * ones at once took 13 ms on the ATmega1284P). The next sub-step's are solved while the servos are busy with this one
 * (the plan says where its feet go), and taken at its start when they were solved for the same
 * feet (heights included, so the same gait); otherwise they are solved then. A foot that stays
 * where it was commanded keeps its goals without an IK (the grounded tripod while the other lifts
 * or lowers). */
typedef struct {
    foot3_t in[LEGS];          /* the feet being solved */
    uint16_t goal[LEGS][3];
    uint8_t result[LEGS];      /* ik_result_t */
    uint8_t leg, valid, ahead_for, job_on;
    ik_job_t job;
    joint_angles_t a;
} motion_ik_t;

typedef struct {
    servos_t *servos;
    debug_log_t *log;
    uint8_t kind, substep, sweeping, speed_dirty;
    uint8_t obstacle;          /* the obstacle gait is asked for: the steps started from now on take it */
    uint8_t gait;              /* the step under way's (swing_gait_t), fixed at its start */
    uint8_t spread;            /* the servos have the obstacle gait's speeds, not the commanded one */
    uint8_t stop, cut;         /* a stop is asked for / the step has been cut short */
    uint8_t preparing;         /* the sub-step's goals are being solved (sweeping 2) */
    uint8_t solved;            /* legs whose goals are the IK of their feet[] (bit per leg) */
    motion_ik_t ik;
    float carried;             /* share of the step's carry done (1 unless cut short) */
    uint16_t threshold;
    uint32_t corner;           /* servos held to HW_GAIT_OBSTACLE_CORNER_THRESHOLD at this sub-step's end */
    uint32_t substep_from_ms, timeout_ms;
    step_plan_t plan;          /* the step under way; after it, what it did */
    step_plan_t next;          /* the step expected after it (motion_expect_next), if next_on */
    uint8_t next_on;
    foot3_t pose[LEGS];
    foot3_t feet[LEGS];        /* the last commanded foot targets */
    uint16_t ik_failures, substep_timeouts;
} motion_t;

void motion_init(motion_t *m, servos_t *servos, debug_log_t *log);
uint8_t motion_idle(const motion_t *m);
/* feet (joint-relative, with heights) reached through one sub-step */
void motion_start_pose(motion_t *m, const foot3_t pose[LEGS]);
void motion_start_step(motion_t *m, const step_plan_t *plan);
/* 1 when idle; call it every loop */
uint8_t motion_poll(motion_t *m, uint32_t now_us, uint32_t now_ms);
/* ends the step under way at the next sub-step boundary with all feet down (nothing for a pose);
 * a step whose first sub-step has not begun is dropped (carried 0) */
void motion_stop(motion_t *m);
/* the step likely to be started when this one ends: while the servos carry out its last
 * sub-step, the first sub-step of that one is solved, and taken if it is the step started */
void motion_expect_next(motion_t *m, const step_plan_t *plan);
/* writes the moving speed before the next sub-step */
void motion_request_speed(motion_t *m);
/* the horizontal positions of the last commanded feet */
void motion_feet2(const motion_t *m, vec2_t out[LEGS]);

#endif
