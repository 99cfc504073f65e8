#include "hw_spi_slave.h"
#include "hw_crc.h"

static void count(uint16_t *c)
{
    if (*c != 0xFFFFu)
        (*c)++;
}

void hw_spi_slave_init(hw_spi_slave_t *s, const hw_spi_handlers_t *handlers)
{
    uint8_t i;
    hw_decoder_init(&s->dec, 0);
    s->h = *handlers;
    s->reply_len = 0;
    s->reply_pos = 0;
    s->reply_v2 = 0;
    s->reply_crc = 0;
    s->fail_hold = 0;
    s->last_ms = 0;
    s->frames_ok = 0;
    s->frames_failed = 0;
    for (i = 0; i < HW_DEC_VERDICT_COUNT; i++)
        s->by_verdict[i] = 0;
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
 * before it and the CRC after it */
static uint8_t reply_byte(hw_spi_slave_t *s)
{
    uint8_t pos = s->reply_pos, b;
    if (!s->reply_v2) {
        if (pos < s->reply_len) {
            s->reply_pos++;
            return s->reply[pos];
        }
        s->reply_len = 0;
        return HW_SPI_IDLE_BYTE;
    }
    if (pos > (uint8_t)(s->reply_len + 2u)) {
        s->reply_len = 0;
        return HW_SPI_IDLE_BYTE;
    }
    s->reply_pos++;
    if (pos == (uint8_t)(s->reply_len + 1u))
        return (uint8_t)(s->reply_crc >> 8);
    if (pos == (uint8_t)(s->reply_len + 2u))
        return (uint8_t)s->reply_crc;
    b = pos == 0u ? HW_V2_START_BYTE : s->reply[pos - 1u];
    s->reply_crc = hw_crc16_update(pos == 0u ? HW_CRC_INIT : s->reply_crc, b);
    return b;
}

uint8_t hw_spi_slave_byte(hw_spi_slave_t *s, uint8_t mosi, uint32_t now_ms)
{
    hw_verdict_t v;
    uint8_t answer;
    if ((uint32_t)(now_ms - s->last_ms) > HW_SPI_STALE_MS) {
        hw_decoder_reset(&s->dec);
        s->reply_len = 0;
        s->fail_hold = 0;
    }
    s->last_ms = now_ms;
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
