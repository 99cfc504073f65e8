/* The SPI frame codec of the 2016 protocol (reference section 1): the encoder, and a decoder fed
 * one byte at a time as the SPI interrupt feeds it. No heap, no blocking, C99, same behaviour as
 * hexwire/frame/codec.py (both are tested against schemas/vectors/frames.txt).
 *
 * Type byte: bits 7..2 = 6-bit ID (IDs >= 0x20 are multi-byte: a length byte follows), bit 1 =
 * even parity over the length byte and payload, bit 0 = even parity over bits 7..1.
 *
 * v2 form (messages.json "v2"): the start byte 0xE5, the 2016 frame as above, then the CRC-16 of
 * hw_crc.h over the start byte and the 2016 frame, MSB first. A decoder takes both forms, or with
 * v2_only set only v2 (a 2016 frame is HW_ERR_FORM). In a v2 frame the length is checked against
 * the message table at the length byte, and after any error the decoder discards every byte until
 * hw_decoder_reset() (the slave engine resets it when the bus has been quiet for its stale time),
 * so a bad v2 frame is never resynchronised on bytes from its inside.
 *
 * A decoder verdict comes at the byte where it is known: HW_DEC_FRAME after the last byte of a
 * good frame, an HW_ERR_* as soon as the frame is known to be bad. After an error the rest of the
 * frame, as its header declares it, is swallowed so the decoder stays in step with the master;
 * hw_decoder_reset() (chip select released) resynchronises in any case. */
#ifndef HW_FRAME_H
#define HW_FRAME_H

#include <stdint.h>
#include "hw_schema.h"

typedef struct {
    uint8_t state;
    uint8_t type;                    /* type byte of the frame being received */
    uint8_t len;                     /* payload length (declared) */
    uint8_t got;                     /* payload bytes received */
    uint8_t skip;                    /* bytes still to swallow after an error */
    uint8_t ones;                    /* running count of ones over length byte + payload, mod 2 */
    uint8_t v2;                      /* the frame being received is in v2 form */
    uint8_t v2_only;                 /* setting, kept by hw_decoder_reset: refuse 2016-form frames */
    uint16_t crc;                    /* v2: CRC register over the bytes so far */
    uint8_t payload[HW_MAX_LENGTH];
} hw_decoder_t;

/* v2_only 0: both forms (a unit after reset); 1: v2 frames only */
void hw_decoder_init(hw_decoder_t *d, uint8_t v2_only);
void hw_decoder_reset(hw_decoder_t *d);
hw_verdict_t hw_decoder_feed(hw_decoder_t *d, uint8_t byte);
/* The decoder's states (hw_decoder_t.state): what the next byte is to it. The SPI slave engine
 * reads them to work out, before it feeds a byte, what the decoder will make of it. */
enum {
    HW_DEC_STATE_IDLE = 0,     /* waiting for a type byte (or the v2 start byte) */
    HW_DEC_STATE_LENGTH,       /* the length byte of a multi-byte frame */
    HW_DEC_STATE_PAYLOAD,      /* payload byte `got` of `len` */
    HW_DEC_STATE_SKIP_LENGTH,  /* 2016 error: the length byte of the frame being swallowed */
    HW_DEC_STATE_SKIP,         /* 2016 error: `skip` bytes still to swallow */
    HW_DEC_STATE_TYPE,         /* v2: the type byte after the start byte */
    HW_DEC_STATE_CRC_HI,       /* v2: the CRC's first byte */
    HW_DEC_STATE_CRC_LO,       /* v2: the CRC's second byte */
    HW_DEC_STATE_DISCARD       /* v2 error: everything until hw_decoder_reset() */
};
/* 1 while waiting for a type byte (nothing half-received); inline, the SPI interrupt asks twice a byte */
static inline uint8_t hw_decoder_idle(const hw_decoder_t *d) { return (uint8_t)(d->state == HW_DEC_STATE_IDLE); }
/* after HW_DEC_FRAME: the frame's ID, payload and its length */
static inline uint8_t hw_decoder_id(const hw_decoder_t *d) { return (uint8_t)(d->type >> HW_ID_SHIFT); }
static inline const uint8_t *hw_decoder_payload(const hw_decoder_t *d) { return d->payload; }
static inline uint8_t hw_decoder_len(const hw_decoder_t *d) { return d->len; }
/* after HW_DEC_FRAME: 1 when the frame was in v2 form */
static inline uint8_t hw_decoder_was_v2(const hw_decoder_t *d) { return d->v2; }

uint8_t hw_is_multi(uint8_t id);
/* inline even where the compiler would rather call (the SPI interrupt's answer path) */
#if defined(__GNUC__)
#define HW_ALWAYS_INLINE __attribute__((always_inline))
#else
#define HW_ALWAYS_INLINE
#endif
/* even parity of a byte: 1 when it has an odd number of ones */
static inline HW_ALWAYS_INLINE uint8_t hw_ones_parity(uint8_t b)
{
    b ^= (uint8_t)(b >> 4);
    b ^= (uint8_t)(b >> 2);
    b ^= (uint8_t)(b >> 1);
    return (uint8_t)(b & 1u);
}
uint8_t hw_type_byte(uint8_t id, const uint8_t *payload, uint8_t len);
/* Writes type byte [+ length byte] + payload to out (no garbage byte). Returns the number of bytes
 * written, or 0 if the frame would not fit in cap, the ID is 0 or above 63, a single-byte message
 * does not have exactly one payload byte, or a multi-byte payload is over HW_MAX_LENGTH. */
uint8_t hw_encode(uint8_t id, const uint8_t *payload, uint8_t len, uint8_t *out, uint8_t cap);
/* The same frame in v2 form: start byte + the 2016 frame + CRC-16 (MSB first); 0 as hw_encode. */
uint8_t hw_encode_v2(uint8_t id, const uint8_t *payload, uint8_t len, uint8_t *out, uint8_t cap);

/* walk axes: byte <-> hundredths in [-100, 100], exact integer rules of messages.json */
int8_t hw_unit_u8_hundredths(uint8_t b);
uint8_t hw_unit_u8_from_hundredths(int16_t h);

#endif
