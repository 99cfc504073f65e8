#include <string.h>

#include "spi_link.h"
#include "hal_clock.h"
#include "hal_critical.h"
#include "hal_spi.h"
#include "hw_spi_slave.h"

#define REPLY_CAP (HW_MAX_LENGTH + 2u)
#define UNIT_U8_ZERO 127u  /* the 2016 unit byte of 0 (messages.json: 0 = -1, 127 = 0, 255 = +1) */

typedef struct {
    uint8_t busy[REPLY_CAP], busy_len;
    uint8_t status[REPLY_CAP], status_len;
    uint8_t debug[REPLY_CAP], debug_len, debug_seq, debug_has_text;
    uint8_t debug_sent, debug_sent_seq;
} replies_t;

/* what the interrupt stores of the commands: the walk axes as their raw unit bytes (0..255), so
 * the signed divisions of hw_unit_u8_hundredths run in the main loop (spi_link_take) */
typedef struct {
    uint8_t x, y, rot, auto_;
    uint8_t walks, neutrals, speeds;
    uint16_t speed;
    uint8_t obstacle;
} raw_mailbox_t;

static hw_spi_slave_t slave;
static volatile raw_mailbox_t mailbox;
/* read by the SPI interrupt, written by the main loop under hal_irq_save (an out-of-line call the
 * compiler cannot move accesses across), as the sensor unit's snapshot: not volatile, so the
 * interrupt copies a reply with memcpy */
static replies_t replies;
/* The time the SPI interrupt gives the engine's stale-frame timer: the main loop's last reading
 * (spi_link_set_time, under hal_irq_save), so the interrupt does no hal_millis() (32-bit time and
 * a division by 1000, hundreds of cycles) on every byte. */
static uint32_t spi_now_ms;

static uint8_t on_frame(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len)
{
    (void)ctx;
    switch (id) {
    case HW_ID_WALK: {
        hw_msg_walk_t w;
        if (hw_unpack_walk(payload, len, &w) != HW_DEC_FRAME)
            return 0;
        mailbox.x = w.x;
        mailbox.y = w.y;
        mailbox.rot = w.rotation;
        mailbox.auto_ = w.auto_;
        mailbox.walks++;
        return 1;
    }
    case HW_ID_SET_SERVO_SPEED: {
        hw_msg_set_servo_speed_t m;
        if (hw_unpack_set_servo_speed(payload, len, &m) != HW_DEC_FRAME)
            return 0;
        mailbox.speed = m.speed;
        mailbox.speeds++;
        return 1;
    }
    case HW_ID_RETURN_TO_NEUTRAL: {
        hw_msg_return_to_neutral_t m;
        if (hw_unpack_return_to_neutral(payload, len, &m) != HW_DEC_FRAME)
            return 0;
        mailbox.neutrals++;
        return 1;
    }
    case HW_ID_SET_OBSTACLE_GAIT: {
        hw_msg_set_obstacle_gait_t m;
        if (hw_unpack_set_obstacle_gait(payload, len, &m) != HW_DEC_FRAME)
            return 0;
        mailbox.obstacle = m.enabled;
        return 1;
    }
    default:
        return 0;
    }
}

static uint8_t copy_reply(const uint8_t *src, uint8_t n, uint8_t *out, uint8_t cap)
{
    if (n == 0 || n > cap)
        return 0;
    memcpy(out, src, n);
    return n;
}

static uint8_t on_request(void *ctx, uint8_t requested_id, uint8_t *out, uint8_t cap)
{
    (void)ctx;
    switch (requested_id) {
    case HW_ID_BUSY_ROTATING:
        return copy_reply(replies.busy, replies.busy_len, out, cap);
    case HW_ID_SERVO_STATUS:
        return copy_reply(replies.status, replies.status_len, out, cap);
    case HW_ID_DEBUG_STRING:
        if (replies.debug_has_text) { /* the empty reply's number belongs to the next message */
            replies.debug_sent = 1;
            replies.debug_sent_seq = replies.debug_seq;
        }
        return copy_reply(replies.debug, replies.debug_len, out, cap);
    default:
        return 0;
    }
}

static uint8_t on_byte(uint8_t mosi)
{
    return hw_spi_slave_byte(&slave, mosi, spi_now_ms);
}

void spi_link_set_time(uint32_t now_ms)
{
    hal_irq_state_t s = hal_irq_save();
    spi_now_ms = now_ms;
    hal_irq_restore(s);
}

void spi_link_init(void)
{
    hw_spi_handlers_t h = {on_frame, on_request, 0};
    hal_irq_state_t s = hal_irq_save();
    mailbox.x = mailbox.y = mailbox.rot = UNIT_U8_ZERO;
    spi_now_ms = hal_millis();
    mailbox.auto_ = 0;
    mailbox.walks = mailbox.neutrals = mailbox.speeds = 0;
    mailbox.speed = HW_SERVO_SPEED_DEFAULT;
    mailbox.obstacle = 0;
    replies.busy_len = replies.status_len = replies.debug_len = 0;
    replies.debug_seq = replies.debug_has_text = replies.debug_sent = replies.debug_sent_seq = 0;
    hw_spi_slave_init(&slave, &h);
    hal_irq_restore(s);
    hal_spi_slave_init(on_byte);
}

void spi_link_take(spi_mailbox_t *out)
{
    uint8_t x, y, rot;
    hal_irq_state_t s = hal_irq_save();
    x = mailbox.x;
    y = mailbox.y;
    rot = mailbox.rot;
    out->auto_ = mailbox.auto_;
    out->walks = mailbox.walks;
    out->neutrals = mailbox.neutrals;
    out->speeds = mailbox.speeds;
    out->speed = mailbox.speed;
    out->obstacle = mailbox.obstacle;
    hal_irq_restore(s);
    out->x = hw_unit_u8_hundredths(x);
    out->y = hw_unit_u8_hundredths(y);
    out->rot = hw_unit_u8_hundredths(rot);
}

static void store(uint8_t *dst, uint8_t *dst_len, const uint8_t *src, uint8_t n)
{
    memcpy(dst, src, n);
    *dst_len = n;
}

void spi_link_publish(uint8_t busy, const hw_msg_servo_status_t *status, const hw_msg_debug_string_t *debug)
{
    uint8_t payload[HW_MAX_LENGTH], fb[REPLY_CAP], fs[REPLY_CAP], fd[REPLY_CAP], nb, ns, nd;
    hw_msg_busy_rotating_t b;
    hal_irq_state_t s;
    b.busy = busy ? 1u : 0u;
    nb = hw_encode(HW_ID_BUSY_ROTATING, payload, hw_pack_busy_rotating(&b, payload), fb, sizeof fb);
    ns = hw_encode(HW_ID_SERVO_STATUS, payload, hw_pack_servo_status(status, payload), fs, sizeof fs);
    nd = hw_encode(HW_ID_DEBUG_STRING, payload, hw_pack_debug_string(debug, payload), fd, sizeof fd);
    s = hal_irq_save();
    store(replies.busy, &replies.busy_len, fb, nb);
    store(replies.status, &replies.status_len, fs, ns);
    store(replies.debug, &replies.debug_len, fd, nd);
    replies.debug_seq = debug->seq;
    replies.debug_has_text = (uint8_t)(debug->text_len != 0);
    hal_irq_restore(s);
}

uint8_t spi_link_debug_sent(uint8_t *seq)
{
    uint8_t sent;
    hal_irq_state_t s = hal_irq_save();
    sent = replies.debug_sent;
    *seq = replies.debug_sent_seq;
    replies.debug_sent = 0;
    hal_irq_restore(s);
    return sent;
}

void spi_link_frame_counts(uint16_t *ok, uint16_t *failed)
{
    hal_irq_state_t s = hal_irq_save();
    *ok = slave.frames_ok;
    *failed = slave.frames_failed;
    hal_irq_restore(s);
}
