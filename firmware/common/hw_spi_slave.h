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
 * HW_SPI_STALE_MS, so a master resynchronises by pausing that long.
 *
 * Answer first, work after (issue 12): the slave has half an SCK period from a byte's arrival to
 * load the next one (20 us at 25 kHz), so the interrupt splits each byte in two. After every byte
 * the engine works out a plan for the next one: which byte it loads for each MOSI byte it may get
 * (mostly one byte whatever comes; the type byte checked against a table; the ACK of a v2 frame
 * precomputed at its first CRC byte). hw_spi_slave_answer() reads that plan in a few dozen cycles,
 * the interrupt loads its result, and only then does hw_spi_slave_after() feed the decoder, run
 * the verdict and the handlers (the reply copied, the command stored), advance a reply and plan
 * the next byte. hw_spi_slave_after() also computes the answer the long way and counts any
 * difference in plan_misses (the host tests require none). The stale-bus timer runs in the main
 * loop (hw_spi_slave_time, hw_spi_slave_stale): the interrupt only counts bytes. */
#ifndef HW_SPI_SLAVE_H
#define HW_SPI_SLAVE_H

#include <stdint.h>
#include "hw_frame.h"

#define HW_SPI_STALE_MS HW_SLAVE_STALE_MS
#define HW_SPI_IDLE_BYTE 0x00u

typedef struct {
    /* A valid frame other than DATA_REQUEST, after its ACK slot is loaded: store it. Return 1 if
     * the unit takes it, 0 if not (as accepts said: it was answered FAIL). */
    uint8_t (*on_frame)(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len);
    /* A DATA_REQUEST for requested_id: write the whole encoded reply frame (hw_encode) to out and
     * return its length, or 0 if this unit has no such reply. Runs in the interrupt after the
     * ACK slot is loaded: copy a snapshot the main loop prepared, do not build it here. */
    uint8_t (*on_request)(void *ctx, uint8_t requested_id, uint8_t *out, uint8_t cap);
    /* Pure and quick, in the interrupt (for a 2016 command frame before the load of its ACK slot):
     * 1 if the unit takes this valid frame (for DATA_REQUEST, payload[0] the requested ID: if
     * on_request would return a reply of 1..cap bytes, cap = HW_MAX_LENGTH + 2), so the ACK slot
     * holds ACK, else FAIL. A unit answers requests only for IDs of the message table (the engine
     * asks about those ahead of a 2016 request's last byte). NULL: takes nothing. */
    uint8_t (*accepts)(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len);
    void *ctx;
    /* Optional, ahead of a 2016 command frame's last byte: 0 if the unit takes no frame of this ID
     * whatever its payload (answered FAIL without asking accepts), 1 if it may. NULL: it may. */
    uint8_t (*takes_id)(void *ctx, uint8_t id);
} hw_spi_handlers_t;

/* what the next byte is to the engine (hw_spi_slave_t.plan) */
enum {
    HW_SPI_PLAN_HOLD = 0,  /* plan_hold whatever comes */
    HW_SPI_PLAN_IDLE,      /* between frames: 0x00 -> plan_zero; else a new frame's first byte */
    HW_SPI_PLAN_TYPE,      /* v2 type byte: plan_hold if it is a known type byte, else v2_fail */
    HW_SPI_PLAN_LENGTH,    /* 0 -> plan_ok, plan_lo..plan_hi -> plan_hold, else plan_bad */
    HW_SPI_PLAN_LAST,      /* last payload byte: parity plan_expect -> plan_ok, else plan_bad */
    HW_SPI_PLAN_ASK,       /* last payload byte of a 2016 frame: parity plan_expect, then accepts() */
    HW_SPI_PLAN_CRC_LO,    /* v2 CRC's second byte: plan_expect -> plan_ok, else v2_fail */
    HW_SPI_PLAN_REQUEST    /* a 2016 data request's requested ID: one of plan_ids -> ACK, else FAIL */
};
#define HW_SPI_PLAN_IDS 4u   /* requested IDs a unit answers, at most, for HW_SPI_PLAN_REQUEST */

typedef struct {
    hw_decoder_t dec;
    hw_spi_handlers_t h;
    uint8_t reply[HW_MAX_LENGTH + 2];
    uint8_t reply_len;
    uint8_t reply_pos;   /* next reply byte to load (of reply_len, + 3 in v2 form) */
    uint8_t reply_v2;    /* the pending reply goes out in v2 form */
    uint16_t reply_crc;  /* v2: CRC of the reply bytes loaded so far */
    uint8_t fail_hold;   /* a frame failed early: the FAIL byte kept loaded while its rest is skipped, 0 = none */
    uint8_t stale;       /* hw_spi_slave_stale found the bus quiet: the next byte resets first */
    volatile uint16_t bytes;  /* bytes taken by the interrupt (wraps), for the main loop's timer */
    uint16_t bytes_seen;  /* main loop: bytes at its last hw_spi_slave_time */
    uint32_t now_ms;     /* main loop: the clock of its last hw_spi_slave_time */
    uint32_t last_ms;    /* main loop: the clock the last byte found (the pass before it came) */
    /* the plan for the next byte (hw_spi_slave_answer) */
    uint8_t plan, plan_zero, plan_hold, plan_ok, plan_bad, plan_lo, plan_hi, plan_expect;
    uint8_t plan_ids[HW_SPI_PLAN_IDS];  /* HW_SPI_PLAN_REQUEST: the IDs accepts() takes, padded with a byte of bad parity */
    uint8_t id_known[64];  /* 1 for the IDs of the message table (a type byte's 6 bits) */
    uint8_t ids[16], n_ids;  /* those IDs (n_ids 0xFF: more than 16) */
    uint16_t plan_misses;  /* bytes whose planned answer was not the decoder's (saturating; none expected) */
    uint16_t frames_ok;
    uint16_t frames_failed;
    uint16_t by_verdict[HW_DEC_VERDICT_COUNT];  /* saturating counts of decoder verdicts */
} hw_spi_slave_t;

void hw_spi_slave_init(hw_spi_slave_t *s, const hw_spi_handlers_t *handlers);
/* 1 once the engine is in v2 form (it refuses 2016 frames) */
static inline uint8_t hw_spi_slave_v2(const hw_spi_slave_t *s) { return s->dec.v2_only; }

/* The main loop's clock, every pass, interrupts on: the bytes that come until the next pass have
 * this time. Returns 1 when the bus has been quiet for over HW_SPI_STALE_MS: then call
 * hw_spi_slave_stale with interrupts off (a few stores), and the next byte finds the engine reset. */
uint8_t hw_spi_slave_time(hw_spi_slave_t *s, uint32_t now_ms);
/* (inline: it runs with interrupts off) */
static inline void hw_spi_slave_stale(hw_spi_slave_t *s)
{
    if (s->bytes != s->bytes_seen)  /* interrupts are off: one read */
        return;  /* a byte came since: it had the clock before this one; the next pass decides */
    /* the next byte finds a reset engine: plan for it */
    s->stale = 1;
    s->plan = HW_SPI_PLAN_IDLE;
    s->plan_zero = HW_SPI_IDLE_BYTE;
    s->plan_hold = HW_SPI_IDLE_BYTE;
}

/* a type byte of a known ID with good header parity: 1, else 0 */
static inline HW_ALWAYS_INLINE uint8_t hw_spi_slave_type_ok(const hw_spi_slave_t *s, uint8_t b)
{
    if (hw_ones_parity(b))
        return 0;
    return s->id_known[b >> HW_ID_SHIFT];
}

/* In the interrupt, first: the byte to load for this MOSI byte, from the plan. An if chain (a
 * switch's table jump costs more than it saves here), the dearest plans first: the worst case
 * sets the budget, the cheap ones can afford the tests before them. */
static inline uint8_t hw_spi_slave_answer(hw_spi_slave_t *s, uint8_t mosi)
{
    uint8_t plan = s->plan;
    if (plan == HW_SPI_PLAN_ASK) {
        if (hw_ones_parity(mosi) != s->plan_expect || !s->h.accepts)
            return HW_RAW_FAIL;
        s->dec.payload[s->dec.got] = mosi;  /* where the decoder puts it too */
        return s->h.accepts(s->h.ctx, hw_decoder_id(&s->dec), s->dec.payload, s->dec.len) ? HW_RAW_ACK : HW_RAW_FAIL;
    }
    if (plan == HW_SPI_PLAN_IDLE) {
        if (mosi == HW_GARBAGE_BYTE)
            return s->plan_zero;
        if (mosi == HW_V2_START_BYTE)
            return HW_SPI_IDLE_BYTE;
        if (s->dec.v2_only)
            return HW_RAW_V2_FAIL;
        return hw_spi_slave_type_ok(s, mosi) ? HW_SPI_IDLE_BYTE : HW_RAW_FAIL;
    }
    if (plan == HW_SPI_PLAN_TYPE)
        return hw_spi_slave_type_ok(s, mosi) ? s->plan_hold : HW_RAW_V2_FAIL;
    if (plan == HW_SPI_PLAN_LAST)
        return hw_ones_parity(mosi) == s->plan_expect ? s->plan_ok : s->plan_bad;
    if (plan == HW_SPI_PLAN_REQUEST)
        return (mosi == s->plan_ids[0] || mosi == s->plan_ids[1] || mosi == s->plan_ids[2] || mosi == s->plan_ids[3])
                   ? HW_RAW_ACK : HW_RAW_FAIL;
    if (plan == HW_SPI_PLAN_LENGTH) {
        if (mosi == 0u)
            return s->plan_ok;
        return (mosi < s->plan_lo || mosi > s->plan_hi) ? s->plan_bad : s->plan_hold;
    }
    if (plan == HW_SPI_PLAN_CRC_LO)
        return mosi == s->plan_expect ? s->plan_ok : HW_RAW_V2_FAIL;
    return s->plan_hold;  /* HW_SPI_PLAN_HOLD */
}

/* In the interrupt, after the load: the byte itself (decoder, verdict, handlers) and the plan
 * for the next one; loaded is what hw_spi_slave_answer returned. */
void hw_spi_slave_after(hw_spi_slave_t *s, uint8_t mosi, uint8_t loaded);

/* Both halves for one MOSI byte at now_ms (tests, and a unit without a split interrupt); returns
 * the byte to load for the next transfer. */
uint8_t hw_spi_slave_byte(hw_spi_slave_t *s, uint8_t mosi, uint32_t now_ms);

#endif
