#include "hw_spi_slave.h"
#include "hw_crc.h"

static void count(uint16_t *c)
{
    if (*c != 0xFFFFu)
        (*c)++;
}

static void plan(hw_spi_slave_t *s);

void hw_spi_slave_init(hw_spi_slave_t *s, const hw_spi_handlers_t *handlers)
{
    uint8_t i, lo, hi;
    hw_decoder_init(&s->dec, 0);
    s->h = *handlers;
    s->reply_len = 0;
    s->reply_pos = 0;
    s->reply_v2 = 0;
    s->reply_crc = 0;
    s->fail_hold = 0;
    s->stale = 0;
    s->bytes = s->bytes_seen = 0;
    s->now_ms = 0;
    s->last_ms = 0;
    s->plan_misses = 0;
    s->frames_ok = 0;
    s->frames_failed = 0;
    for (i = 0; i < HW_DEC_VERDICT_COUNT; i++)
        s->by_verdict[i] = 0;
    s->n_ids = 0;
    for (i = 0; i < sizeof s->id_known; i++) {
        s->id_known[i] = hw_message_lengths(i, &lo, &hi);
        if (!s->id_known[i] || s->n_ids == 0xFFu)
            continue;
        if (s->n_ids == sizeof s->ids)
            s->n_ids = 0xFFu;
        else
            s->ids[s->n_ids++] = i;
    }
    plan(s);
}

/* A byte's time is the main loop's clock when it came (the last hw_spi_slave_time before it), and
 * the bus is stale for a byte that finds over HW_SPI_STALE_MS since the byte before. The interrupt
 * only counts bytes; the main loop, seeing the count moved, knows the last byte came after its
 * previous pass and had that pass's clock. */
uint8_t hw_spi_slave_time(hw_spi_slave_t *s, uint32_t now_ms)
{
    uint16_t b;
    do  /* 16 bits the interrupt may count between the two halves of a read: read until it holds */
        b = s->bytes;
    while (b != s->bytes);
    if (b != s->bytes_seen) {
        s->bytes_seen = b;
        s->last_ms = s->now_ms;
    }
    s->now_ms = now_ms;
    return (uint8_t)((uint32_t)(now_ms - s->last_ms) > HW_SPI_STALE_MS && !s->stale);
}

static uint8_t accepts(hw_spi_slave_t *s)
{
    const hw_decoder_t *d = &s->dec;
    return s->h.accepts ? s->h.accepts(s->h.ctx, hw_decoder_id(d), hw_decoder_payload(d), hw_decoder_len(d)) : 0u;
}

static uint8_t verdict_byte(hw_spi_slave_t *s, hw_verdict_t v)
{
    const uint8_t *p = hw_decoder_payload(&s->dec);
    uint8_t id = hw_decoder_id(&s->dec), ok = 0, v2 = (uint8_t)(hw_decoder_was_v2(&s->dec) || hw_spi_slave_v2(s));
    count(&s->by_verdict[v]);
    if (v == HW_DEC_FRAME) {
        if (id == HW_ID_DATA_REQUEST) {
            s->reply_len = s->h.on_request ? s->h.on_request(s->h.ctx, p[0], s->reply, sizeof s->reply) : 0;
            s->reply_pos = 0;
            ok = (uint8_t)(s->reply_len != 0);
        } else {
            ok = s->h.on_frame ? s->h.on_frame(s->h.ctx, id, p, hw_decoder_len(&s->dec)) : 0;
        }
    }
    count(ok ? &s->frames_ok : &s->frames_failed);
    if (!ok) {
        s->reply_len = 0;
        return v2 ? HW_RAW_V2_FAIL : HW_RAW_FAIL;
    }
    s->reply_v2 = v2;
    if (!v2)
        return HW_RAW_ACK;
    if (hw_spi_slave_v2(s))
        return HW_RAW_V2_ACK;
    s->dec.v2_only = 1;  /* the first v2 frame ACKed: v2 form from now on */
    return HW_RAW_V2_ACK_SWITCHED;
}

/* the next byte of the pending reply: as on_request wrote it, or in v2 form with the start byte
 * before it and the CRC after it; HW_SPI_IDLE_BYTE past its end */
static uint8_t reply_peek(const hw_spi_slave_t *s)
{
    uint8_t pos = s->reply_pos;
    if (!s->reply_v2)
        return pos < s->reply_len ? s->reply[pos] : HW_SPI_IDLE_BYTE;
    if (pos > (uint8_t)(s->reply_len + 2u))
        return HW_SPI_IDLE_BYTE;
    if (pos == (uint8_t)(s->reply_len + 1u))
        return (uint8_t)(s->reply_crc >> 8);
    if (pos == (uint8_t)(s->reply_len + 2u))
        return (uint8_t)s->reply_crc;
    return pos == 0u ? HW_V2_START_BYTE : s->reply[pos - 1u];
}

/* reply_peek's byte, taken: the position moves on, the CRC takes it in, the reply ends after it */
static uint8_t reply_byte(hw_spi_slave_t *s)
{
    uint8_t pos = s->reply_pos, b = reply_peek(s);
    if (pos >= (uint8_t)(s->reply_len + (s->reply_v2 ? 3u : 0u))) {
        s->reply_len = 0;
        return b;
    }
    s->reply_pos++;
    if (s->reply_v2 && pos <= s->reply_len)
        s->reply_crc = hw_crc16_update(pos == 0u ? HW_CRC_INIT : s->reply_crc, b);
    return b;
}

/* the byte the long way: the stale reset, the decoder, the verdict and the handlers */
static uint8_t step(hw_spi_slave_t *s, uint8_t mosi)
{
    hw_verdict_t v;
    uint8_t answer;
    if (s->stale) {
        s->stale = 0;
        hw_decoder_reset(&s->dec);
        s->reply_len = 0;
        s->fail_hold = 0;
    }
    s->bytes = (uint16_t)(s->bytes + 1u);
    if (hw_decoder_idle(&s->dec)) {
        s->fail_hold = 0;
        if (s->reply_len && mosi == HW_SPI_IDLE_BYTE)
            return reply_byte(s);  /* the master is clocking out the ACK slot or a reply byte */
        s->reply_len = 0;  /* anything else starts a new frame and abandons the reply */
        if (mosi == HW_GARBAGE_BYTE)
            return HW_SPI_IDLE_BYTE;  /* what the decoder would make of it, without the call */
    }
    v = hw_decoder_feed(&s->dec, mosi);
    if (v == HW_DEC_MORE)
        return s->fail_hold ? s->fail_hold : HW_SPI_IDLE_BYTE;
    answer = verdict_byte(s, v);
    if (v != HW_DEC_FRAME && !hw_decoder_idle(&s->dec))
        s->fail_hold = answer;
    return answer;
}

/* a 2016 data request's last byte: the requested IDs of the message table with the parity the
 * frame needs that accepts() takes, the list padded with its first; 0 if more than
 * HW_SPI_PLAN_IDS are taken (ask then), 2 if none is (FAIL whatever comes) */
static uint8_t plan_request(hw_spi_slave_t *s)
{
    uint8_t i, id, n = 0;
    if (s->n_ids == 0xFFu)
        return 0;
    if (s->h.accepts)
        for (i = 0; i < s->n_ids; i++) {
            id = s->ids[i];
            if (hw_ones_parity(id) != s->plan_expect || !s->h.accepts(s->h.ctx, HW_ID_DATA_REQUEST, &id, 1))
                continue;
            if (n == HW_SPI_PLAN_IDS)
                return 0;
            s->plan_ids[n++] = id;
        }
    if (n == 0u)
        return 2;
    for (i = n; i < HW_SPI_PLAN_IDS; i++)
        s->plan_ids[i] = s->plan_ids[0];
    return 1;
}

/* the plan for the next byte: what step() will answer for each MOSI byte, from the decoder's state */
static void plan(hw_spi_slave_t *s)
{
    const hw_decoder_t *d = &s->dec;
    uint8_t k, lo = 0, hi = 0, id = hw_decoder_id(d), parity_bit = (uint8_t)((d->type & HW_PAYLOAD_PARITY_MASK) ? 1u : 0u);
    s->plan_hold = s->fail_hold ? s->fail_hold : HW_SPI_IDLE_BYTE;
    switch (d->state) {
    case HW_DEC_STATE_IDLE:
        s->plan = HW_SPI_PLAN_IDLE;
        s->plan_zero = s->reply_len ? reply_peek(s) : HW_SPI_IDLE_BYTE;
        break;
    case HW_DEC_STATE_TYPE:
        s->plan = HW_SPI_PLAN_TYPE;
        break;
    case HW_DEC_STATE_LENGTH:
        (void)hw_message_lengths(id, &lo, &hi);
        s->plan = HW_SPI_PLAN_LENGTH;
        if (d->v2) {
            /* checked against the table here; 0 completes the frame (its parity), the CRC follows */
            s->plan_lo = lo ? lo : 1u;
            s->plan_hi = hi > HW_MAX_LENGTH ? HW_MAX_LENGTH : hi;
            s->plan_bad = HW_RAW_V2_FAIL;
            s->plan_ok = (lo == 0u && parity_bit == 0u) ? s->plan_hold : HW_RAW_V2_FAIL;
        } else {
            /* only an over-long length fails here; 0 completes the frame at once */
            s->plan_lo = 1u;
            s->plan_hi = HW_MAX_LENGTH;
            s->plan_bad = HW_RAW_FAIL;
            s->plan_ok = HW_RAW_FAIL;
            if (lo == 0u && parity_bit == 0u && s->h.accepts && s->h.accepts(s->h.ctx, id, d->payload, 0))
                s->plan_ok = HW_RAW_ACK;
        }
        break;
    case HW_DEC_STATE_PAYLOAD:
        if ((uint8_t)(d->got + 1u) < d->len) {
            s->plan = HW_SPI_PLAN_HOLD;
            break;
        }
        (void)hw_message_lengths(id, &lo, &hi);
        s->plan_expect = (uint8_t)(parity_bit ^ d->ones);  /* the last byte's parity that makes it even */
        s->plan_bad = d->v2 ? HW_RAW_V2_FAIL : HW_RAW_FAIL;
        if (d->len < lo || d->len > hi) {
            s->plan = HW_SPI_PLAN_LAST;
            s->plan_ok = s->plan_bad;
        } else if (d->v2) {
            s->plan = HW_SPI_PLAN_LAST;  /* the CRC follows */
            s->plan_ok = s->plan_hold;
        } else if (id == HW_ID_DATA_REQUEST && (k = plan_request(s)) != 0u) {
            s->plan = k == 1u ? HW_SPI_PLAN_REQUEST : HW_SPI_PLAN_LAST;
            s->plan_ok = HW_RAW_FAIL;  /* HW_SPI_PLAN_LAST: no reply to any ID with that parity */
        } else if (id != HW_ID_DATA_REQUEST && (!s->h.accepts || (s->h.takes_id && !s->h.takes_id(s->h.ctx, id)))) {
            s->plan = HW_SPI_PLAN_LAST;  /* a command this unit never takes */
            s->plan_ok = HW_RAW_FAIL;
        } else {
            s->plan = HW_SPI_PLAN_ASK;
        }
        break;
    case HW_DEC_STATE_CRC_LO:
        /* the register is 0 after the second CRC byte only if that byte is its high byte and its
         * low byte is 0 already: one byte passes, checked here rather than trusted */
        s->plan_expect = (uint8_t)(d->crc >> 8);
        if (hw_crc16_update(d->crc, s->plan_expect) == 0u) {
            s->plan = HW_SPI_PLAN_CRC_LO;
            s->plan_ok = !accepts(s) ? HW_RAW_V2_FAIL : hw_spi_slave_v2(s) ? HW_RAW_V2_ACK : HW_RAW_V2_ACK_SWITCHED;
        } else {
            s->plan = HW_SPI_PLAN_HOLD;
            s->plan_hold = HW_RAW_V2_FAIL;
        }
        break;
    default: /* swallowing a bad frame, or the CRC's first byte: no verdict at the next byte */
        s->plan = HW_SPI_PLAN_HOLD;
        break;
    }
}

void hw_spi_slave_after(hw_spi_slave_t *s, uint8_t mosi, uint8_t loaded)
{
    if (step(s, mosi) != loaded)
        count(&s->plan_misses);
    plan(s);
}

uint8_t hw_spi_slave_byte(hw_spi_slave_t *s, uint8_t mosi, uint32_t now_ms)
{
    uint8_t b;
    if (hw_spi_slave_time(s, now_ms))
        hw_spi_slave_stale(s);
    b = hw_spi_slave_answer(s, mosi);
    hw_spi_slave_after(s, mosi, b);
    return b;
}
