#include "hw_frame.h"
#include "hw_crc.h"

enum {
    ST_IDLE = HW_DEC_STATE_IDLE, ST_LENGTH = HW_DEC_STATE_LENGTH, ST_PAYLOAD = HW_DEC_STATE_PAYLOAD,
    ST_SKIP_LENGTH = HW_DEC_STATE_SKIP_LENGTH, ST_SKIP = HW_DEC_STATE_SKIP, ST_TYPE = HW_DEC_STATE_TYPE,
    ST_CRC_HI = HW_DEC_STATE_CRC_HI, ST_CRC_LO = HW_DEC_STATE_CRC_LO, ST_DISCARD = HW_DEC_STATE_DISCARD
};

#define ones_parity hw_ones_parity

uint8_t hw_is_multi(uint8_t id)
{
    return (uint8_t)(id >= HW_MULTI_BYTE_ID_MIN);
}

void hw_decoder_init(hw_decoder_t *d, uint8_t v2_only)
{
    d->v2_only = v2_only ? 1u : 0u;
    hw_decoder_reset(d);
}

void hw_decoder_reset(hw_decoder_t *d)
{
    d->state = ST_IDLE;
    d->v2 = 0;
    d->len = 0;
    d->got = 0;
    d->skip = 0;
    d->ones = 0;
}

/* v2: every error discards the rest until reset */
static hw_verdict_t discard(hw_decoder_t *d, hw_verdict_t why)
{
    d->state = ST_DISCARD;
    return why;
}

static hw_verdict_t fail_header(hw_decoder_t *d, hw_verdict_t why)
{
    if (d->v2)
        return discard(d, why);
    if (hw_is_multi(hw_decoder_id(d))) {
        d->state = ST_SKIP_LENGTH;
    } else {
        d->state = ST_SKIP;
        d->skip = 1;
    }
    return why;
}

static hw_verdict_t complete(hw_decoder_t *d)
{
    uint8_t lo, hi;
    d->state = ST_IDLE;
    if (((d->type & HW_PAYLOAD_PARITY_MASK) ? 1u : 0u) != d->ones)
        return d->v2 ? discard(d, HW_ERR_PAYLOAD_PARITY) : HW_ERR_PAYLOAD_PARITY;
    (void)hw_message_lengths(hw_decoder_id(d), &lo, &hi);
    if (d->len < lo || d->len > hi)
        return d->v2 ? discard(d, HW_ERR_WRONG_LENGTH) : HW_ERR_WRONG_LENGTH;
    if (d->v2) {
        d->state = ST_CRC_HI;
        return HW_DEC_MORE;
    }
    return HW_DEC_FRAME;
}

/* the 2016 type byte: after the garbage bytes (2016), or after the start byte (v2) */
static hw_verdict_t type_byte(hw_decoder_t *d, uint8_t b)
{
    uint8_t lo, hi;
    d->type = b;
    d->len = 0;
    d->got = 0;
    d->ones = 0;
    if (ones_parity(b) != 0u)
        return fail_header(d, HW_ERR_HEADER_PARITY);
    if (!hw_message_lengths(hw_decoder_id(d), &lo, &hi))
        return fail_header(d, HW_ERR_UNKNOWN_ID);
    if (hw_is_multi(hw_decoder_id(d))) {
        d->state = ST_LENGTH;
    } else {
        d->state = ST_PAYLOAD;
        d->len = 1;
    }
    return HW_DEC_MORE;
}

hw_verdict_t hw_decoder_feed(hw_decoder_t *d, uint8_t b)
{
    uint8_t lo, hi;
    if (d->v2 && d->state != ST_IDLE && d->state != ST_DISCARD)
        d->crc = hw_crc16_update(d->crc, b);
    switch (d->state) {
    case ST_IDLE:
        if (b == HW_GARBAGE_BYTE)
            return HW_DEC_MORE;
        if (b == HW_V2_START_BYTE) {
            d->v2 = 1;
            d->crc = hw_crc16_update(HW_CRC_INIT, b);
            d->state = ST_TYPE;
            return HW_DEC_MORE;
        }
        d->v2 = 0;
        if (d->v2_only)
            return discard(d, HW_ERR_FORM);
        return type_byte(d, b);
    case ST_TYPE:
        return type_byte(d, b);
    case ST_CRC_HI:
        d->state = ST_CRC_LO;
        return HW_DEC_MORE;
    case ST_CRC_LO:
        if (d->crc != 0u)
            return discard(d, HW_ERR_CRC);
        d->state = ST_IDLE;
        return HW_DEC_FRAME;
    case ST_DISCARD:
        return HW_DEC_MORE;
    case ST_LENGTH:
        d->ones = ones_parity(b);
        if (d->v2) {
            if (b > HW_MAX_LENGTH)
                return discard(d, HW_ERR_LENGTH_OVER_LIMIT);
            (void)hw_message_lengths(hw_decoder_id(d), &lo, &hi);
            if (b < lo || b > hi)
                return discard(d, HW_ERR_WRONG_LENGTH);
        }
        if (b > HW_MAX_LENGTH) {
            d->state = ST_SKIP;
            d->skip = b;
            return HW_ERR_LENGTH_OVER_LIMIT;
        }
        d->len = b;
        if (b == 0u)
            return complete(d);
        d->state = ST_PAYLOAD;
        return HW_DEC_MORE;
    case ST_PAYLOAD:
        d->payload[d->got++] = b;
        d->ones ^= ones_parity(b);
        return d->got >= d->len ? complete(d) : HW_DEC_MORE;
    case ST_SKIP_LENGTH:
        d->skip = b;
        d->state = b ? ST_SKIP : ST_IDLE;
        return HW_DEC_MORE;
    default: /* ST_SKIP */
        if (--d->skip == 0u)
            d->state = ST_IDLE;
        return HW_DEC_MORE;
    }
}

uint8_t hw_type_byte(uint8_t id, const uint8_t *payload, uint8_t len)
{
    uint8_t i, ones = 0, t;
    if (hw_is_multi(id))
        ones = ones_parity(len);
    for (i = 0; i < len; i++)
        ones ^= ones_parity(payload[i]);
    t = (uint8_t)((uint8_t)(id << HW_ID_SHIFT) | (ones ? HW_PAYLOAD_PARITY_MASK : 0u));
    return (uint8_t)(t | ones_parity(t));
}

uint8_t hw_encode(uint8_t id, const uint8_t *payload, uint8_t len, uint8_t *out, uint8_t cap)
{
    uint8_t i, n = 0, multi = hw_is_multi(id);
    uint8_t total = (uint8_t)(len + (multi ? 2u : 1u));
    if (id == 0u || id > 63u || cap < total || (multi ? len > HW_MAX_LENGTH : len != 1u))
        return 0;
    out[n++] = hw_type_byte(id, payload, len);
    if (multi)
        out[n++] = len;
    for (i = 0; i < len; i++)
        out[n++] = payload[i];
    return n;
}

uint8_t hw_encode_v2(uint8_t id, const uint8_t *payload, uint8_t len, uint8_t *out, uint8_t cap)
{
    uint8_t n;
    uint16_t crc;
    if (cap < 3u)
        return 0;
    n = hw_encode(id, payload, len, out + 1, (uint8_t)(cap - 3u));
    if (n == 0u)
        return 0;
    out[0] = HW_V2_START_BYTE;
    crc = hw_crc16(out, (uint8_t)(n + 1u));
    out[n + 1u] = (uint8_t)(crc >> 8);
    out[n + 2u] = (uint8_t)crc;
    return (uint8_t)(n + 3u);
}

int8_t hw_unit_u8_hundredths(uint8_t b)
{
    /* 200 * b - 25500 without 200 * b, which is beyond a 16-bit int (the AVR's) for b > 163 */
    int16_t num = (int16_t)(((int16_t)b - 127) * 200 - 100);
    int16_t mag = (int16_t)(((num < 0 ? -(int32_t)num : (int32_t)num) * 2 + 255) / 510);
    return (int8_t)(num < 0 ? -mag : mag);
}

uint8_t hw_unit_u8_from_hundredths(int16_t h)
{
    if (h < -100)
        h = -100;
    if (h > 100)
        h = 100;
    return (uint8_t)(((int32_t)(h + 100) * 255 + 99) / 200);
}
