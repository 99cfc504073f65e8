/* SPI slave protocol engine shared by both units: one call per byte from the SPI interrupt, no
 * waiting, no heap. It feeds the frame decoder, answers ACK or FAIL after every frame, then for a
 * DATA_REQUEST streams the reply frame; a frame that fails gets FAIL and nothing else happens.
 *
 * Timing as on real SPI: the byte returned by hw_spi_slave_byte() is what the slave loads into its
 * data register, so it goes out on MISO during the *next* byte the master clocks (the one-byte
 * lag). Master view of a data request: 00, type, payload -> read 1 (ACK) -> read the reply.
 *
 * Forms (messages.json "v2"): after init the engine takes 2016 frames and v2 frames, and answers
 * each in its own form (ACK/FAIL, or v2_ack/v2_fail, and a reply in the request's form). The
 * first v2 frame it ACKs switches it to v2 form (answered v2_ack_switched instead of v2_ack, so
 * the master sees a unit that reset); from then on a 2016-form frame is refused (v2_fail) and
 * only hw_spi_slave_init (boot, reset) brings 2016 back. After any error in v2 the engine holds
 * v2_fail on MISO and discards every byte until the bus has been quiet for HW_SPI_STALE_MS.
 * A v2 reply is streamed as start byte, the frame on_request wrote, and the CRC-16 computed one
 * byte at a time as the bytes go out (one table lookup per byte in the interrupt).
 *
 * Chip select may toggle between the master's calls (2016 masters do), so nothing is reset on
 * deselect. A half-received frame or an unfinished reply is dropped when no byte came for
 * HW_SPI_STALE_MS, so a master resynchronises by pausing that long. */
#ifndef HW_SPI_SLAVE_H
#define HW_SPI_SLAVE_H

#include <stdint.h>
#include "hw_frame.h"

#define HW_SPI_STALE_MS HW_SLAVE_STALE_MS
#define HW_SPI_IDLE_BYTE 0x00u

typedef struct {
    /* A valid frame other than DATA_REQUEST. Runs in the interrupt: copy and return. Return 1 to
     * answer ACK, 0 to answer FAIL (the unit does not take this message). */
    uint8_t (*on_frame)(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len);
    /* A DATA_REQUEST for requested_id: write the whole encoded reply frame (hw_encode) to out and
     * return its length, or 0 if this unit has no such reply (answered FAIL). Runs in the
     * interrupt: copy a snapshot the main loop prepared, do not build it here. */
    uint8_t (*on_request)(void *ctx, uint8_t requested_id, uint8_t *out, uint8_t cap);
    void *ctx;
} hw_spi_handlers_t;

typedef struct {
    hw_decoder_t dec;
    hw_spi_handlers_t h;
    uint8_t reply[HW_MAX_LENGTH + 2];
    uint8_t reply_len;
    uint8_t reply_pos;   /* next reply byte to load (of reply_len, + 3 in v2 form) */
    uint8_t reply_v2;    /* the pending reply goes out in v2 form */
    uint16_t reply_crc;  /* v2: CRC of the reply bytes loaded so far */
    uint8_t fail_hold;   /* a frame failed early: the FAIL byte kept loaded while its rest is skipped, 0 = none */
    uint32_t last_ms;
    uint16_t frames_ok;
    uint16_t frames_failed;
    uint16_t by_verdict[HW_DEC_VERDICT_COUNT];  /* saturating counts of decoder verdicts */
} hw_spi_slave_t;

void hw_spi_slave_init(hw_spi_slave_t *s, const hw_spi_handlers_t *handlers);
/* One received MOSI byte at now_ms; returns the byte to load for the next transfer. */
/* 1 once the engine is in v2 form (it refuses 2016 frames) */
static inline uint8_t hw_spi_slave_v2(const hw_spi_slave_t *s) { return s->dec.v2_only; }
uint8_t hw_spi_slave_byte(hw_spi_slave_t *s, uint8_t mosi, uint32_t now_ms);

#endif
