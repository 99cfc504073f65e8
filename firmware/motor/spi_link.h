/* The motor unit's side of the SPI protocol, on firmware/common/hw_spi_slave. In the interrupt,
 * accepts checks a command's fields with the generated unpackers before the ACK slot is loaded (a
 * bad field is answered FAIL and nothing changes), on_frame then copies walk, servo speed,
 * return-to-neutral and obstacle-gait commands into a mailbox, and on_request copies one of the
 * reply frames (0x03, 0x22, 0x23) the main loop encoded beforehand into the spare of two reply
 * buffers and handed over with one byte store. The main loop takes the mailbox under a short
 * hal_irq_save/restore. The interrupt reads no clock (spi_link_set_time) and divides nothing:
 * the walk axes are stored raw. */
#ifndef SPI_LINK_H
#define SPI_LINK_H

#include <stdint.h>
#include "hw_messages.h"

typedef struct {
    int8_t x, y, rot;          /* last walk command, hundredths of [-1, 1] */
    uint8_t auto_;
    uint8_t walks;             /* walk frames received (wraps) */
    uint8_t neutrals;          /* return-to-neutral frames received (wraps) */
    uint8_t speeds;            /* servo speed frames received (wraps) */
    uint16_t speed;
    uint8_t obstacle;          /* obstacle gait on */
} spi_mailbox_t;

/* resets the mailbox and the replies, and hands the engine to the SPI HAL */
void spi_link_init(void);
/* the mailbox, the walk axes converted to hundredths here in the main loop */
void spi_link_take(spi_mailbox_t *out);
/* the main loop's time for the interrupt's stale-frame timer: call it every pass with hal_millis() */
void spi_link_set_time(uint32_t now_ms);
/* encodes and publishes the replies; debug is the ring's oldest message (or the empty one) */
void spi_link_publish(uint8_t busy, const hw_msg_servo_status_t *status, const hw_msg_debug_string_t *debug);
/* 1 and the sequence number when the master has been sent the published debug message since the
 * last call (the main loop then drops it from the ring) */
uint8_t spi_link_debug_sent(uint8_t *seq);
/* the engine's counters of frames ACKed and FAILed (saturating), for debugging and the simulator's tests */
void spi_link_frame_counts(uint16_t *ok, uint16_t *failed);

#endif
