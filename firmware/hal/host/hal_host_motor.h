/* The motor unit's host build, build/host/libmotor.so, as the simulator drives it (ctypes).
 * Everything here is exported by the library; the time and SPI functions are in hal_host.h.
 *
 * Driving loop, every simulated millisecond or finer:
 *   hal_host_set_time_us(t);                 time since boot, microseconds (hal_host.h)
 *   motor_poll(); motor_poll(); ...          a few times
 *   n = hal_host_uart_take_tx(buf, cap);     the instruction packets sent on the servo bus
 *   ... emulate the AX-12s ...
 *   hal_host_uart_put_rx(status, len);       their status packets, at the time they would answer
 * SPI: hal_host_spi_transfer(mosi) per byte, returns MISO with the one-byte lag of real SPI.
 *
 * Bus timing: a packet occupies the bus for 10 us per byte (1 Mbaud 8N1) from the moment the
 * firmware sends it; until then hal_host_uart_receiving() is 0 and bytes put on the bus are lost
 * (as behind the real direction buffer; counted by hal_host_uart_dropped). The firmware waits
 * HW_MOTOR_STATUS_TIMEOUT_US (robot.json motor.timing.status_timeout_us, 3 ms) after its packet
 * has left before it counts a reply as missing, measured on hal_micros. Only READ is answered
 * (the firmware sets status return level 1 at boot): READ of 8 bytes from 0x24 (present
 * position .. temperature) for IDs 1..18. Goals come as one SYNC_WRITE (0x83) to 0x1E. */
#ifndef HAL_HOST_MOTOR_H
#define HAL_HOST_MOTOR_H

#include <stdint.h>
#include "hal_host.h"

/* the firmware: init (resets every piece of state, so the unit can restart in-process), poll */
void motor_init(void);
void motor_poll(void);

/* servo bus: bytes the firmware transmitted since the last call (at most cap; the rest stays
 * queued), bytes arriving from the servos, and whether the firmware's side is receiving */
uint16_t hal_host_uart_take_tx(uint8_t *buf, uint16_t cap);
void hal_host_uart_put_rx(const uint8_t *buf, uint16_t n);
uint8_t hal_host_uart_receiving(void);
/* bytes put while the firmware was transmitting, since motor_init (saturates) */
uint16_t hal_host_uart_dropped(void);

/* read-only views for tests and debugging */
uint8_t motor_busy_rotating(void);             /* 1 during a strict rotation (the 0x03 reply) */
const char *motor_state_name(void);            /* boot, configure, scan, standup, stance, ready, step, rotate */
void motor_foot_targets(float out[18]);        /* per leg in gait order LF RF LM RM LB RB: x, y (metres,
                                                  from the leg's mount joint, robot frame: x forward,
                                                  y left), height below the coxa joint (negative) */
void motor_servo_goals(uint16_t out[18]);      /* last goal position sent, index = servo ID - 1 */
void motor_odometry(float out[3]);             /* commanded body motion since boot, open loop: x, y
                                                  (metres, boot frame), heading (rad, CCW) */
uint16_t motor_step_count(void);               /* steps completed since boot */
uint8_t motor_last_raised_tripod(void);        /* 0 = {LF, RM, LB}, 1 = {RF, LM, RB} */
uint8_t motor_servo_status_payload(uint8_t out[19]);  /* the 0x22 payload as it stands; returns 19 */
/* also exported, declared in firmware/motor/spi_link.h: spi_link_take (the mailbox of the commands
 * taken) and spi_link_frame_counts (frames the engine ACKed and FAILed) */

#endif
