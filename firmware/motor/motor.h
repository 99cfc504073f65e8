/* The motor unit: motor_init() once, then motor_poll() forever; nothing in it ever waits.
 * Boot: after HW_MOTOR_BOOT_DELAY_MS configure the servos, scan IDs 1..18 (missing and
 * duplicated IDs go to the debug ring and the 0x22 reply), stand up through the sit pose, take
 * the standard stance; then walk commands are taken (2016 semantics, reference 4.4):
 *   - manual mode, and auto mode with a translation: one step per command, the newest command
 *     taken after every step; a zero command stands still, and a zero command (the stop frame)
 *     or the deadman during a step ends that step at its next sub-step boundary: the body stops
 *     there, the raised tripod is set down in place, the next step starts from those feet
 *   - auto mode with a pure rotation: a strict rotation of rotation*pi radians carried out in
 *     full, busy flag set until the closing standard stance is done. Repeats of the same walk
 *     frame (keep-alives) do not start another; any different command re-arms it
 *   - no walk frame for HW_MOTOR_DEADMAN_MS: stand still as on a stop frame (a strict rotation
 *     under way finishes: it is carried out in full whatever comes)
 *   - return to neutral: the standard stance after the current step
 * The read-only accessors below are for tests and the simulator (documented with the host HAL in
 * firmware/hal/host/hal_host_motor.h). */
#ifndef MOTOR_H
#define MOTOR_H

#include <stdint.h>

void motor_init(void);
void motor_poll(void);

uint8_t motor_busy_rotating(void);
const char *motor_state_name(void);
void motor_foot_targets(float out[18]);
void motor_servo_goals(uint16_t out[18]);
void motor_odometry(float out[3]);
uint16_t motor_step_count(void);
uint8_t motor_last_raised_tripod(void);
uint8_t motor_servo_status_payload(uint8_t out[19]);

#endif
