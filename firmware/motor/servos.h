/* The 18 AX-12 servos as the motor unit sees them, and the bus jobs that keep that picture up to
 * date, one job at a time, advanced by servos_poll() (never blocking):
 *   configure  broadcast writes, HW_MOTOR_INIT_GAP_MS apart: status return level 1 (reply to READ
 *              only) at 0x10, return delay HW_MOTOR_RETURN_DELAY_US at 0x05, angle limits 0..1023 at 0x06 (00 00 FF 03, low byte first),
 *              compliance margins and slopes at 0x1A..0x1D, moving speed at 0x20
 *   scan       READ of IDs 1..18 (HW_MOTOR_SCAN_TRIES each), listening out the whole window: who
 *              answers, and who answers garbled (the mark of two servos sharing an ID)
 *   goals      one SYNC_WRITE of all 18 goal positions, so every leg starts moving together
 *   goals and speeds  the same with each servo's moving speed (goal_speed) after its goal, 0x1E..0x21
 *   sweep      READ of present position .. temperature (8 bytes from 0x24) of every ID, 1..18,
 *              none skipped; or of the IDs of a mask only (servos_start_sweep_of: a sub-step's
 *              further sweeps read only the servos the last one found short of their goals)
 *   speed      broadcast write of the moving speed
 * Servo i is ID i+1; masks have bit i for ID i+1. */
#ifndef SERVOS_H
#define SERVOS_H

#include <stdint.h>
#include "ax12_bus.h"
#include "hal_uart.h"
#include "hw_messages.h"

#define SERVOS HW_AX12_SERVO_COUNT
#define SWEEP_BYTES 8u  /* 0x24 present position .. 0x2B present temperature */

typedef enum { JOB_NONE = 0, JOB_CONFIGURE, JOB_SCAN, JOB_GOALS, JOB_SWEEP, JOB_SPEED, JOB_GOALS_SPEEDS } servo_job_t;

typedef struct {
    ax12_bus_t bus;
    uint8_t job, index, tries, waiting_gap;
    uint32_t gap_from_ms;
    uint16_t speed;
    uint16_t goal[SERVOS];
    uint16_t goal_speed[SERVOS]; /* what JOB_GOALS_SPEEDS writes with the goals */
    uint16_t present[SERVOS];
    uint8_t temperature[SERVOS], voltage[SERVOS];
    uint32_t answering;      /* answered their last READ */
    uint32_t swept;          /* answered during the last complete sweep or scan */
    uint32_t sweeping;       /* answered so far in the sweep under way */
    uint32_t mask;           /* the IDs the scan or sweep under way reads */
    uint32_t duplicated;     /* garbled replies in the boot scan */
    uint32_t error_any;
    uint8_t last_error_id, last_error_flags;
    uint16_t rx_timeouts, rx_bad;
    uint8_t pkt[HAL_UART_TX_CAP];
} servos_t;

void servos_init(servos_t *s);
/* starts a job; 0 if one is still running */
uint8_t servos_start(servos_t *s, servo_job_t job);
/* advances the job; returns 1 when no job is running */
uint8_t servos_poll(servos_t *s, uint32_t now_us, uint32_t now_ms);
uint8_t servos_idle(const servos_t *s);
/* clamps to HW_SERVO_SPEED_MIN..MAX; used by the next configure or speed job */
void servos_set_speed(servos_t *s, uint16_t speed);
/* 1 when every servo that answered the last sweep stands within threshold units of its goal */
uint8_t servos_within(const servos_t *s, uint16_t threshold);
/* the servos that answered the last sweep and stand further than threshold units from their goals */
uint32_t servos_short_of(const servos_t *s, uint16_t threshold);
/* a sweep of the IDs in mask only (bit i: ID i+1); a servo of the mask that does not answer leaves
 * the swept set, the others keep what the last sweep read. 0 if a job is running or mask is empty */
uint8_t servos_start_sweep_of(servos_t *s, uint32_t mask);
void servos_status(const servos_t *s, hw_msg_servo_status_t *out);

#endif
