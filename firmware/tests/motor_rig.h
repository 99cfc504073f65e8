/* Test rig for the motor unit's host build: simulated time, the SPI master with the one-byte MISO
 * lag, and a small AX-12 emulator on the servo bus (READ, WRITE, SYNC_WRITE of protocol 1.0: of
 * goals, or of goals and moving speeds). */
#ifndef MOTOR_RIG_H
#define MOTOR_RIG_H

#include <stddef.h>
#include <stdint.h>

#define RIG_SERVOS 18

typedef struct {
    uint8_t present[RIG_SERVOS + 1];     /* by ID: answers */
    uint8_t duplicated[RIG_SERVOS + 1];  /* by ID: a second servo answers too (a second packet) */
    uint8_t corrupt_checksum;            /* every reply gets a wrong checksum */
    uint16_t goal[RIG_SERVOS + 1], position[RIG_SERVOS + 1], speed[RIG_SERVOS + 1];
    uint8_t status_return_level, return_delay, cw_limit[2], ccw_limit[2], compliance[4];
    uint16_t units_per_ms;               /* how fast positions follow goals */
    uint8_t ax12_speed;                  /* 1: at the moving speed written to them instead, as an
                                            AX-12 (0.111 rpm per unit, 0 = full speed, 59 rpm) */
    uint32_t travel_uu[RIG_SERVOS + 1];  /* with ax12_speed: travel owed, millionths of a unit */
    uint32_t reads[RIG_SERVOS + 1], sync_writes, broadcast_writes, bad_packets;
    uint64_t now_us;
} rig_t;

extern rig_t rig;

/* fresh rig (all 18 servos present at the centre) and motor_init() at time 0 */
void rig_boot(void);
/* runs ms of simulated time in 100 us ticks: poll the firmware, emulate the bus */
void rig_run_ms(uint32_t ms);
/* runs until the firmware's state is name, at most max_ms; returns 1 if it got there */
int rig_run_until_state(const char *name, uint32_t max_ms);
/* an AX-12's moving speed register as position units per second */
float rig_ax12_units_per_s(uint16_t speed);
/* SPI: one transfer of n bytes, MISO into miso (may be NULL) */
void rig_spi(const uint8_t *mosi, uint8_t *miso, size_t n);
uint8_t rig_spi_read1(void);
/* sends a walk frame (hundredths) and checks it is ACKed */
int rig_walk(int x, int y, int rot, int auto_);
/* DATA_REQUEST for id: returns the reply frame's length (type, length, payload) in out, 0 on FAIL */
size_t rig_request(uint8_t id, uint8_t *out, size_t cap);

#endif
