/* The shared SPI slave engine, fed byte by byte with the one-byte MISO lag of real SPI. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "hw_crc.h"
#include "hw_spi_slave.h"

typedef struct {
    hw_spi_slave_t slave;
    uint8_t loaded;      /* the shift register: what goes out during the next byte */
    uint32_t now_ms;
    int frames;
    uint8_t last_id, last_payload[HW_MAX_LENGTH], last_len;
} rig_t;

static rig_t rig;

static uint8_t on_frame(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len)
{
    rig_t *r = ctx;
    r->frames++;
    r->last_id = id;
    r->last_len = len;
    memcpy(r->last_payload, payload, len);
    return id != HW_ID_SET_OBSTACLE_GAIT; /* this test unit does not take obstacle gait */
}

static uint8_t on_request(void *ctx, uint8_t requested_id, uint8_t *out, uint8_t cap)
{
    static const uint8_t sensor_payload[7] = {0x0C, 0x21, 0x23, 0x29, 0x28, 0x01, 0x81};
    (void)ctx;
    if (requested_id != HW_ID_SENSOR_DATA)
        return 0;
    return hw_encode(HW_ID_SENSOR_DATA, sensor_payload, sizeof sensor_payload, out, cap);
}

/* on_frame's and on_request's answers without their side effects */
static uint8_t accepts(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len)
{
    (void)ctx;
    (void)len;
    if (id == HW_ID_DATA_REQUEST)
        return payload[0] == HW_ID_SENSOR_DATA;
    return id != HW_ID_SET_OBSTACLE_GAIT;
}

static int setup(void **state)
{
    hw_spi_handlers_t h = {on_frame, on_request, accepts, &rig, 0};
    memset(&rig, 0, sizeof rig);
    hw_spi_slave_init(&rig.slave, &h);
    *state = &rig;
    return 0;
}

/* One master transfer of n bytes; miso gets what the slave shifted out. */
static void xfer(const uint8_t *mosi, uint8_t *miso, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        miso[i] = rig.loaded;
        rig.loaded = hw_spi_slave_byte(&rig.slave, mosi[i], rig.now_ms);
        assert_int_equal(rig.slave.plan_misses, 0); /* the interrupt's planned answer is the decoder's */
    }
}

static uint8_t read1(void)
{
    uint8_t z = 0, b;
    xfer(&z, &b, 1);
    return b;
}

static void test_data_request_gets_ack_then_reply(void **state)
{
    const uint8_t req[] = {0x00, 0x09, 0x24};
    const uint8_t expect[] = {0x90, 0x07, 0x0C, 0x21, 0x23, 0x29, 0x28, 0x01, 0x81};
    uint8_t miso[3], reply[9], i;
    (void)state;
    xfer(req, miso, 3);
    assert_int_equal(read1(), HW_RAW_ACK);
    for (i = 0; i < sizeof reply; i++)
        reply[i] = read1();
    assert_memory_equal(reply, expect, sizeof expect);
    assert_int_equal(read1(), HW_SPI_IDLE_BYTE);
    assert_int_equal(rig.frames, 0);
}

static void test_2016_sequence_with_separate_calls(void **state)
{
    /* garbage byte, frame, ACK read, type, length, payload: each its own call, CS toggling */
    uint8_t g = 0, m, frame[] = {0x09, 0x24}, miso[2], type, len, payload[7], i;
    (void)state;
    xfer(&g, &m, 1);
    xfer(frame, miso, 2);
    assert_int_equal(read1(), HW_RAW_ACK);
    type = read1();
    assert_int_equal(type, 0x90);
    assert_true(type & 0x80);
    len = read1();
    assert_int_equal(len, 7);
    for (i = 0; i < len; i++)
        payload[i] = read1();
    assert_int_equal(payload[6], 0x81);
}

static void test_walk_frame_is_acked_and_delivered(void **state)
{
    const uint8_t walk[] = {0x00, 0x87, 0x04, 0xFF, 0x7F, 0x81, 0x01};
    uint8_t miso[7];
    (void)state;
    xfer(walk, miso, 7);
    assert_int_equal(read1(), HW_RAW_ACK);
    assert_int_equal(rig.frames, 1);
    assert_int_equal(rig.last_id, HW_ID_WALK);
    assert_int_equal(rig.last_len, 4);
    assert_int_equal(rig.last_payload[2], 0x81);
}

static void test_parity_failure_gets_fail_and_nothing_runs(void **state)
{
    const uint8_t bad_payload[] = {0x00, 0x87, 0x04, 0xFF, 0x7F, 0x81, 0x00};
    const uint8_t bad_header[] = {0x00, 0x86, 0x04, 0xFF, 0x7F, 0x81, 0x01};
    const uint8_t bad_request[] = {0x00, 0x08, 0x24};
    uint8_t miso[7];
    (void)state;
    xfer(bad_payload, miso, 7);
    assert_int_equal(read1(), HW_RAW_FAIL);
    xfer(bad_header, miso, 7);
    assert_int_equal(read1(), HW_RAW_FAIL);
    xfer(bad_request, miso, 3);
    assert_int_equal(read1(), HW_RAW_FAIL);
    assert_int_equal(read1(), HW_SPI_IDLE_BYTE); /* no reply follows a failed request */
    assert_int_equal(rig.frames, 0);
    assert_int_equal(rig.slave.frames_failed, 3);
    assert_int_equal(rig.slave.by_verdict[HW_ERR_PAYLOAD_PARITY], 1);
    assert_int_equal(rig.slave.by_verdict[HW_ERR_HEADER_PARITY], 2);
}

static void test_length_over_limit_is_failed_after_the_declared_bytes(void **state)
{
    uint8_t frame[2 + 21], miso[sizeof frame];
    (void)state;
    memset(frame, 0, sizeof frame);
    frame[0] = 0x87; /* walk, parity of (21 + zeros) */
    frame[1] = 21;
    xfer(frame, miso, sizeof frame);
    assert_int_equal(read1(), HW_RAW_FAIL);
    assert_int_equal(rig.slave.by_verdict[HW_ERR_LENGTH_OVER_LIMIT], 1);
    assert_int_equal(rig.frames, 0);
}

static void test_unknown_request_and_refused_frame_get_fail(void **state)
{
    const uint8_t busy_req[] = {0x00, 0x09, 0x03};
    const uint8_t obstacle[] = {0x00, 0x1B, 0x01};
    uint8_t miso[3];
    (void)state;
    xfer(busy_req, miso, 3);
    assert_int_equal(read1(), HW_RAW_FAIL);
    xfer(obstacle, miso, 3);
    assert_int_equal(read1(), HW_RAW_FAIL);
}

static void test_stale_half_frame_is_dropped(void **state)
{
    const uint8_t half[] = {0x00, 0x87, 0x04, 0xFF};
    const uint8_t req[] = {0x00, 0x09, 0x24};
    uint8_t miso[4];
    (void)state;
    xfer(half, miso, 4);
    rig.now_ms += HW_SPI_STALE_MS + 1;
    xfer(req, miso, 3);
    assert_int_equal(read1(), HW_RAW_ACK);
    assert_int_equal(read1(), 0x90);
}

static void test_new_frame_abandons_an_unread_reply(void **state)
{
    const uint8_t req[] = {0x00, 0x09, 0x24};
    const uint8_t neutral[] = {0x00, 0x14, 0x00};
    uint8_t miso[3];
    (void)state;
    xfer(req, miso, 3);
    assert_int_equal(read1(), HW_RAW_ACK);
    assert_int_equal(read1(), 0x90);
    xfer(neutral, miso, 3); /* master gave up on the reply */
    assert_int_equal(read1(), HW_RAW_ACK);
    assert_int_equal(rig.last_id, HW_ID_RETURN_TO_NEUTRAL);
}

static void test_millisecond_wrap_does_not_look_stale(void **state)
{
    const uint8_t req[] = {0x00, 0x09, 0x24};
    uint8_t miso[3];
    (void)state;
    rig.now_ms = 0xFFFFFFFEu;
    xfer(req, miso, 2);
    rig.now_ms = 3; /* 5 ms later, across the 32-bit wrap */
    xfer(req + 2, miso, 1);
    assert_int_equal(read1(), HW_RAW_ACK);
}

/* ---- v2 form ---------------------------------------------------------------------------- */
/* v2 frames (garbage byte first) as in schemas/vectors/frames.txt */
static const uint8_t V2_REQ_SENSOR[] = {0x00, 0xE5, 0x09, 0x24, 0xE3, 0x1E};
static const uint8_t V2_WALK_FWD[] = {0x00, 0xE5, 0x87, 0x04, 0xFF, 0x7F, 0x7F, 0x00, 0x28, 0x44};
static const uint8_t WALK_2016[] = {0x00, 0x87, 0x04, 0xFF, 0x7F, 0x81, 0x01};

static void test_v2_request_switches_the_unit_and_gets_a_v2_reply(void **state)
{
    const uint8_t expect[] = {0xE5, 0x90, 0x07, 0x0C, 0x21, 0x23, 0x29, 0x28, 0x01, 0x81, 0xDE, 0x90};
    uint8_t miso[sizeof V2_REQ_SENSOR], reply[sizeof expect], i;
    (void)state;
    assert_int_equal(hw_crc16((const uint8_t *)"123456789", 9), HW_V2_CRC_CHECK); /* CRC-16/M17's check */
    assert_false(hw_spi_slave_v2(&rig.slave));
    xfer(V2_REQ_SENSOR, miso, sizeof V2_REQ_SENSOR);
    assert_int_equal(read1(), HW_RAW_V2_ACK_SWITCHED);
    for (i = 0; i < sizeof reply; i++)
        reply[i] = read1();
    assert_memory_equal(reply, expect, sizeof expect);
    assert_int_equal(hw_crc16(reply, sizeof reply), 0);
    assert_int_equal(read1(), HW_SPI_IDLE_BYTE);
    assert_true(hw_spi_slave_v2(&rig.slave));
    xfer(V2_REQ_SENSOR, miso, sizeof V2_REQ_SENSOR); /* already in v2: the plain v2 ACK */
    assert_int_equal(read1(), HW_RAW_V2_ACK);
    assert_int_equal(read1(), 0xE5);
}

static void test_locked_unit_refuses_2016_frames_until_reset(void **state)
{
    uint8_t miso[16], i;
    hw_spi_handlers_t h = {on_frame, on_request, accepts, &rig, 0};
    (void)state;
    xfer(V2_WALK_FWD, miso, sizeof V2_WALK_FWD);
    assert_int_equal(read1(), HW_RAW_V2_ACK_SWITCHED);
    assert_int_equal(rig.frames, 1);
    rig.now_ms += 1;
    xfer(WALK_2016, miso, sizeof WALK_2016);
    for (i = 1; i < sizeof WALK_2016; i++) /* v2_fail from the first byte of the frame on */
        assert_int_equal(miso[i], i == 1 ? HW_SPI_IDLE_BYTE : HW_RAW_V2_FAIL);
    assert_int_equal(read1(), HW_RAW_V2_FAIL);
    assert_int_equal(rig.frames, 1);
    assert_int_equal(rig.slave.by_verdict[HW_ERR_FORM], 1);
    rig.now_ms += HW_SPI_STALE_MS + 1;
    hw_spi_slave_init(&rig.slave, &h); /* a reset: 2016 form again */
    xfer(WALK_2016, miso, sizeof WALK_2016);
    assert_int_equal(read1(), HW_RAW_ACK);
    assert_int_equal(rig.frames, 2);
}

static void test_v2_crc_error_fails_and_discards_until_the_bus_is_quiet(void **state)
{
    uint8_t bad[sizeof V2_WALK_FWD], miso[sizeof V2_WALK_FWD];
    (void)state;
    memcpy(bad, V2_WALK_FWD, sizeof bad);
    bad[4] ^= 0x80; /* the incident's two flips: the inner 2016 frame stays valid */
    bad[6] ^= 0x80;
    xfer(bad, miso, sizeof bad);
    assert_int_equal(read1(), HW_RAW_V2_FAIL);
    assert_int_equal(rig.frames, 0);
    assert_int_equal(rig.slave.by_verdict[HW_ERR_CRC], 1);
    xfer(V2_WALK_FWD, miso, sizeof V2_WALK_FWD); /* no pause: still discarding */
    assert_int_equal(read1(), HW_RAW_V2_FAIL);
    assert_int_equal(rig.frames, 0);
    rig.now_ms += HW_SPI_STALE_MS + 1;
    xfer(V2_WALK_FWD, miso, sizeof V2_WALK_FWD);
    assert_int_equal(read1(), HW_RAW_V2_ACK_SWITCHED);
    assert_int_equal(rig.frames, 1);
    assert_int_equal(rig.last_payload[0], 0xFF);
}

static void test_v2_refused_frame_gets_v2_fail_and_does_not_switch(void **state)
{
    const uint8_t obstacle[] = {0x00, 0xE5, 0x1B, 0x01, 0x8E, 0x6C}; /* this test unit refuses it */
    uint8_t miso[sizeof obstacle];
    (void)state;
    xfer(obstacle, miso, sizeof obstacle);
    assert_int_equal(read1(), HW_RAW_V2_FAIL);
    assert_false(hw_spi_slave_v2(&rig.slave));
    rig.now_ms += HW_SPI_STALE_MS + 1;
    xfer(WALK_2016, miso, sizeof WALK_2016); /* still takes 2016 */
    assert_int_equal(read1(), HW_RAW_ACK);
}

/* The interrupt's plan against the decoder: valid frames of both forms, the same with bits
 * flipped, random bytes, pauses past the stale time and resets, in a fixed pseudo-random order;
 * xfer checks after every byte that the planned answer was the decoder's (plan_misses 0). */
static uint32_t fuzz_state = 12345u;
static uint8_t fuzz(void)
{
    fuzz_state = fuzz_state * 1103515245u + 12345u;
    return (uint8_t)(fuzz_state >> 16);
}

static void test_planned_answer_is_the_decoders_on_any_bytes(void **state)
{
    static const uint8_t req_2016[] = {0x00, 0x09, 0x24};
    static const uint8_t req_2016_unknown[] = {0x00, 0x09, 0x22};
    static const uint8_t obstacle_2016[] = {0x00, 0x1B, 0x01};
    static const uint8_t speed_2016[] = {0x00, 0x81, 0x02, 0xC8, 0x00};
    static const struct { const uint8_t *b; uint8_t n; } pool[] = {
        {V2_REQ_SENSOR, sizeof V2_REQ_SENSOR}, {V2_WALK_FWD, sizeof V2_WALK_FWD}, {WALK_2016, sizeof WALK_2016},
        {req_2016, sizeof req_2016}, {req_2016_unknown, sizeof req_2016_unknown},
        {obstacle_2016, sizeof obstacle_2016}, {speed_2016, sizeof speed_2016},
    };
    hw_spi_handlers_t h = {on_frame, on_request, accepts, &rig, 0};
    uint8_t buf[64], miso[64];
    unsigned round, i, n;
    unsigned long ok = 0, failed = 0;
    (void)state;
    for (round = 0; round < 60000u; round++) {
        uint8_t what = fuzz();
        if (what < 8u) {
            ok += rig.slave.frames_ok;
            failed += rig.slave.frames_failed;
            hw_spi_slave_init(&rig.slave, &h);  /* a reset: 2016 form again */
            continue;
        }
        if (what < 24u)
            rig.now_ms += HW_SPI_STALE_MS + 1u;  /* a pause: the engine resynchronises */
        else
            rig.now_ms += fuzz() & 3u;
        if (what < 64u) {  /* random bytes, often zeros */
            n = 1u + (fuzz() & 15u);
            for (i = 0; i < n; i++)
                buf[i] = (fuzz() & 1u) ? 0u : fuzz();
        } else if (what < 80u) {  /* a v2 start byte and random bytes: lengths, CRCs */
            n = 2u + (fuzz() & 31u);
            buf[0] = HW_V2_START_BYTE;
            for (i = 1; i < n; i++)
                buf[i] = (fuzz() & 3u) ? fuzz() : (uint8_t)(fuzz() & 7u);
        } else {  /* a frame of the pool, its ACK slot and a reply's worth of zeros, bits flipped at times */
            unsigned k = fuzz() % (sizeof pool / sizeof pool[0]);
            memcpy(buf, pool[k].b, pool[k].n);
            n = pool[k].n;
            if (what > 192u)
                buf[fuzz() % n] ^= (uint8_t)(1u << (fuzz() & 7u));
            if (what > 240u)
                buf[fuzz() % n] ^= (uint8_t)(1u << (fuzz() & 7u));
            for (i = 0; i < 1u + (fuzz() % 26u); i++)
                buf[n++] = 0;
        }
        xfer(buf, miso, n);
    }
    assert_int_equal(rig.slave.plan_misses, 0);
    assert_true(ok > 1000u); /* both verdicts well exercised */
    assert_true(failed > 1000u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_data_request_gets_ack_then_reply, setup),
        cmocka_unit_test_setup(test_v2_request_switches_the_unit_and_gets_a_v2_reply, setup),
        cmocka_unit_test_setup(test_locked_unit_refuses_2016_frames_until_reset, setup),
        cmocka_unit_test_setup(test_v2_crc_error_fails_and_discards_until_the_bus_is_quiet, setup),
        cmocka_unit_test_setup(test_v2_refused_frame_gets_v2_fail_and_does_not_switch, setup),
        cmocka_unit_test_setup(test_2016_sequence_with_separate_calls, setup),
        cmocka_unit_test_setup(test_walk_frame_is_acked_and_delivered, setup),
        cmocka_unit_test_setup(test_parity_failure_gets_fail_and_nothing_runs, setup),
        cmocka_unit_test_setup(test_length_over_limit_is_failed_after_the_declared_bytes, setup),
        cmocka_unit_test_setup(test_unknown_request_and_refused_frame_get_fail, setup),
        cmocka_unit_test_setup(test_stale_half_frame_is_dropped, setup),
        cmocka_unit_test_setup(test_new_frame_abandons_an_unread_reply, setup),
        cmocka_unit_test_setup(test_millisecond_wrap_does_not_look_stale, setup),
        cmocka_unit_test_setup(test_planned_answer_is_the_decoders_on_any_bytes, setup),
    };
    return cmocka_run_group_tests_name("spi_slave", tests, NULL, NULL);
}
