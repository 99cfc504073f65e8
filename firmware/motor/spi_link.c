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
} replies_t;

/* what the interrupt stores of the commands: the walk axes as their raw unit bytes (0..255), so
 * the signed divisions of hw_unit_u8_hundredths run in the main loop (spi_link_take) */
typedef struct {
    uint8_t x, y, rot, auto_;
    uint8_t walks, neutrals, speeds;
    uint16_t speed;
    uint8_t obstacle;
    uint8_t stores;  /* counted by the interrupt after every store, so the main loop reads without a critical section */
} raw_mailbox_t;

static hw_spi_slave_t slave;
static volatile raw_mailbox_t mailbox;
/* The replies as the sensor unit's snapshots: replies[current] is the SPI interrupt's, which
 * copies one within a run; the main loop encodes into the other and flips current after a fence
 * (hal_irq_fence), so it copies nothing with interrupts off. Not volatile, so the interrupt copies
 * a reply with memcpy. */
static replies_t replies[2];
static volatile uint8_t current;
/* set by the interrupt when it sends a debug message, taken by the main loop under hal_irq_save */
static volatile uint8_t debug_sent, debug_sent_seq;
/* The engine's time for its stale-frame timer is the main loop's last reading (spi_link_set_time,
 * under hal_irq_save), so the interrupt does no hal_millis() (32-bit time and a division by 1000,
 * hundreds of cycles) on every byte. */

/* a command frame: 1 if its fields are good (the test accepts makes), then stored in the mailbox
 * when store is set */
static uint8_t command(uint8_t id, const uint8_t *payload, uint8_t len, uint8_t store)
{
    switch (id) {
    case HW_ID_WALK: {
        hw_msg_walk_t w;
        if (hw_unpack_walk(payload, len, &w) != HW_DEC_FRAME)
            return 0;
        if (!store)
            return 1;
        mailbox.x = w.x;
        mailbox.y = w.y;
        mailbox.rot = w.rotation;
        mailbox.auto_ = w.auto_;
        mailbox.walks++;
        mailbox.stores++;
        return 1;
    }
    case HW_ID_SET_SERVO_SPEED: {
        hw_msg_set_servo_speed_t m;
        if (hw_unpack_set_servo_speed(payload, len, &m) != HW_DEC_FRAME)
            return 0;
        if (!store)
            return 1;
        mailbox.speed = m.speed;
        mailbox.speeds++;
        mailbox.stores++;
        return 1;
    }
    case HW_ID_RETURN_TO_NEUTRAL: {
        hw_msg_return_to_neutral_t m;
        if (hw_unpack_return_to_neutral(payload, len, &m) != HW_DEC_FRAME)
            return 0;
        if (store) {
            mailbox.neutrals++;
            mailbox.stores++;
        }
        return 1;
    }
    case HW_ID_SET_OBSTACLE_GAIT: {
        hw_msg_set_obstacle_gait_t m;
        if (hw_unpack_set_obstacle_gait(payload, len, &m) != HW_DEC_FRAME)
            return 0;
        if (store) {
            mailbox.obstacle = m.enabled;
            mailbox.stores++;
        }
        return 1;
    }
    default:
        return 0;
    }
}

static uint8_t on_frame(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len)
{
    (void)ctx;
    return command(id, payload, len, 1);
}

/* the current reply frame for requested_id and its length, or NULL */
static const uint8_t *reply_for(const replies_t *r, uint8_t requested_id, uint8_t *len)
{
    switch (requested_id) {
    case HW_ID_BUSY_ROTATING:
        *len = r->busy_len;
        return r->busy;
    case HW_ID_SERVO_STATUS:
        *len = r->status_len;
        return r->status;
    case HW_ID_DEBUG_STRING:
        *len = r->debug_len;
        return r->debug;
    default:
        return 0;
    }
}

static uint8_t on_request(void *ctx, uint8_t requested_id, uint8_t *out, uint8_t cap)
{
    const replies_t *r = &replies[current];
    uint8_t n = 0;
    const uint8_t *frame = reply_for(r, requested_id, &n);
    (void)ctx;
    if (!frame || n == 0 || n > cap)
        return 0;
    if (requested_id == HW_ID_DEBUG_STRING && r->debug_has_text) { /* the empty reply's number belongs to the next message */
        debug_sent = 1;
        debug_sent_seq = r->debug_seq;
    }
    memcpy(out, frame, n);
    return n;
}

/* before the ACK slot is loaded, with no side effect: would on_frame or on_request take it */
static uint8_t accepts(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len)
{
    uint8_t n = 0;
    (void)ctx;
    switch (id) {
    case HW_ID_DATA_REQUEST:
        return (uint8_t)(reply_for(&replies[current], payload[0], &n) && n != 0u && n <= REPLY_CAP);
    case HW_ID_WALK: {
        hw_msg_walk_t m;
        return (uint8_t)(hw_unpack_walk(payload, len, &m) == HW_DEC_FRAME);
    }
    case HW_ID_SET_SERVO_SPEED: {
        hw_msg_set_servo_speed_t m;
        return (uint8_t)(hw_unpack_set_servo_speed(payload, len, &m) == HW_DEC_FRAME);
    }
    case HW_ID_RETURN_TO_NEUTRAL: {
        hw_msg_return_to_neutral_t m;
        return (uint8_t)(hw_unpack_return_to_neutral(payload, len, &m) == HW_DEC_FRAME);
    }
    case HW_ID_SET_OBSTACLE_GAIT: {
        hw_msg_set_obstacle_gait_t m;
        return (uint8_t)(hw_unpack_set_obstacle_gait(payload, len, &m) == HW_DEC_FRAME);
    }
    default:
        return 0;
    }
}

/* the commands of command() */
static uint8_t takes_id(void *ctx, uint8_t id)
{
    (void)ctx;
    return (uint8_t)(id == HW_ID_WALK || id == HW_ID_SET_SERVO_SPEED || id == HW_ID_RETURN_TO_NEUTRAL ||
                     id == HW_ID_SET_OBSTACLE_GAIT || id == HW_ID_DATA_REQUEST);
}

static uint8_t spi_answer(uint8_t mosi)
{
    return hw_spi_slave_answer(&slave, mosi);
}

static void spi_after(uint8_t mosi, uint8_t loaded)
{
    hw_spi_slave_after(&slave, mosi, loaded);
}

void spi_link_set_time(uint32_t now_ms)
{
    if (hw_spi_slave_time(&slave, now_ms)) {
        hal_irq_state_t s = hal_irq_save();
        hw_spi_slave_stale(&slave);
        hal_irq_restore(s);
    }
}

void spi_link_init(void)
{
    hw_spi_handlers_t h = {on_frame, on_request, accepts, 0, takes_id};
    hal_irq_state_t s = hal_irq_save();
    mailbox.x = mailbox.y = mailbox.rot = UNIT_U8_ZERO;
    mailbox.auto_ = 0;
    mailbox.walks = mailbox.neutrals = mailbox.speeds = 0;
    mailbox.speed = HW_SERVO_SPEED_DEFAULT;
    mailbox.obstacle = 0;
    mailbox.stores = 0;
    memset(replies, 0, sizeof replies);
    current = 0;
    debug_sent = debug_sent_seq = 0;
    hw_spi_slave_init(&slave, &h);
    if (hw_spi_slave_time(&slave, hal_millis()))
        hw_spi_slave_stale(&slave);
    hal_irq_restore(s);
    hal_spi_slave_init(spi_answer, spi_after);
}

void spi_link_take(spi_mailbox_t *out)
{
    uint8_t x, y, rot, stores;
    /* no critical section (the SPI interrupt's budget): the interrupt stores a command whole and
     * then counts it, so a count that did not move across the copy means the copy is one state */
    do {
        stores = mailbox.stores;
        x = mailbox.x;
        y = mailbox.y;
        rot = mailbox.rot;
        out->auto_ = mailbox.auto_;
        out->walks = mailbox.walks;
        out->neutrals = mailbox.neutrals;
        out->speeds = mailbox.speeds;
        out->speed = mailbox.speed;
        out->obstacle = mailbox.obstacle;
    } while (stores != mailbox.stores);
    out->x = hw_unit_u8_hundredths(x);
    out->y = hw_unit_u8_hundredths(y);
    out->rot = hw_unit_u8_hundredths(rot);
}

void spi_link_publish(uint8_t busy, const hw_msg_servo_status_t *status, const hw_msg_debug_string_t *debug)
{
    uint8_t payload[HW_MAX_LENGTH], spare = (uint8_t)(current ^ 1u);
    replies_t *r = &replies[spare];
    hw_msg_busy_rotating_t b;
    b.busy = busy ? 1u : 0u;
    r->busy_len = hw_encode(HW_ID_BUSY_ROTATING, payload, hw_pack_busy_rotating(&b, payload), r->busy, REPLY_CAP);
    r->status_len = hw_encode(HW_ID_SERVO_STATUS, payload, hw_pack_servo_status(status, payload), r->status, REPLY_CAP);
    r->debug_len = hw_encode(HW_ID_DEBUG_STRING, payload, hw_pack_debug_string(debug, payload), r->debug, REPLY_CAP);
    r->debug_seq = debug->seq;
    r->debug_has_text = (uint8_t)(debug->text_len != 0);
    hal_irq_fence();
    current = spare; /* one byte: the interrupt takes the new replies from its next run on */
}

uint8_t spi_link_debug_sent(uint8_t *seq)
{
    uint8_t sent;
    hal_irq_state_t s = hal_irq_save();
    sent = debug_sent;
    *seq = debug_sent_seq;
    debug_sent = 0;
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
