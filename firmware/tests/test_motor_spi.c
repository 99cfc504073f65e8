/* The motor unit's SPI side through hal_host_spi_transfer (one-byte MISO lag), with the frames of
 * schemas/vectors/frames.txt: commands are ACKed and taken, bad frames get FAIL and change
 * nothing, and the 0x03 / 0x22 / 0x23 replies are real frames. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "hal_host_motor.h"
#include "hw_frame.h"
#include "hw_messages.h"
#include "motor_rig.h"
#include "vectors.h"

static vec_t *vecs;
static size_t nvecs;

static const vec_t *vector(const char *name)
{
    size_t i;
    for (i = 0; i < nvecs; i++)
        if (strcmp(vecs[i].name, name) == 0)
            return &vecs[i];
    fail_msg("no vector %s", name);
    return NULL;
}

static uint8_t send_vector(const vec_t *v)
{
    rig_spi(v->bytes, NULL, v->n);
    return rig_spi_read1();
}

static int setup(void **state)
{
    (void)state;
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    return 0;
}

static hw_verdict_t decode(const uint8_t *b, size_t n, uint8_t *id, const uint8_t **payload, uint8_t *len)
{
    static hw_decoder_t d;
    hw_verdict_t v = HW_DEC_MORE;
    size_t i;
    hw_decoder_init(&d, 0);
    for (i = 0; i < n && v == HW_DEC_MORE; i++)
        v = hw_decoder_feed(&d, b[i]);
    *id = hw_decoder_id(&d);
    *payload = hw_decoder_payload(&d);
    *len = hw_decoder_len(&d);
    return v;
}

static void test_busy_request_is_acked_then_answered_a_byte_later(void **state)
{
    const vec_t *req = vector("request_busy_rotating"), *reply = vector("busy_rotating_reply_0");
    uint8_t miso[8];
    (void)state;
    rig_spi(req->bytes, miso, req->n);
    assert_int_equal(miso[0], 0x00);                /* nothing loaded before the request */
    assert_int_equal(rig_spi_read1(), HW_RAW_ACK);  /* ACK shifts out during the next byte */
    assert_int_equal(rig_spi_read1(), reply->bytes[0]);
    assert_int_equal(rig_spi_read1(), reply->bytes[1]);
    assert_int_equal(rig_spi_read1(), 0x00);
}

static void test_servo_status_reply_reports_the_bus(void **state)
{
    uint8_t f[32], id, len;
    const uint8_t *p;
    hw_msg_servo_status_t st;
    size_t n;
    (void)state;
    n = rig_request(HW_ID_SERVO_STATUS, f, sizeof f);
    assert_int_equal(decode(f, n, &id, &p, &len), HW_DEC_FRAME);
    assert_int_equal(id, HW_ID_SERVO_STATUS);
    assert_int_equal(hw_unpack_servo_status(p, len, &st), HW_DEC_FRAME);
    assert_int_equal(st.answering, 0x3FFFF);
    assert_int_equal(st.duplicated, 0);
    assert_int_equal(st.min_voltage, 117);
    assert_true(st.max_temperature >= 38 && st.max_temperature <= 42);
    assert_int_equal(st.rx_timeouts, 0);
}

static void test_debug_strings_come_oldest_first_then_empty(void **state)
{
    uint8_t f[32], id, len, seq = 0;
    const uint8_t *p;
    hw_msg_debug_string_t m;
    int i, texts = 0;
    (void)state;
    for (i = 0; i < 10; i++) {
        size_t n = rig_request(HW_ID_DEBUG_STRING, f, sizeof f);
        assert_int_equal(decode(f, n, &id, &p, &len), HW_DEC_FRAME);
        assert_int_equal(hw_unpack_debug_string(p, len, &m), HW_DEC_FRAME);
        if (texts > 0)
            assert_int_equal(m.seq, (uint8_t)(seq + 1u)); /* no message lost, none repeated */
        if (m.text_len == 0)
            break;
        if (texts == 0)
            assert_memory_equal(m.text, "servos answering 18", 19);
        seq = m.seq;
        texts++;
        rig_run_ms(2); /* the main loop drops the sent message and publishes the next */
    }
    assert_int_equal(texts, 2); /* "servos answering 18", "stand up done" */
    assert_int_equal(m.text_len, 0);
    assert_int_equal(m.seq, (uint8_t)(seq + 1u)); /* the number the next message will get */
}

static void test_walk_vector_is_taken(void **state)
{
    uint16_t before;
    (void)state;
    before = motor_step_count();
    assert_int_equal(send_vector(vector("walk_crab_half")), HW_RAW_ACK);
    rig_run_ms(300);
    assert_true(motor_step_count() > before);
}

static void test_bad_frames_get_fail_and_change_nothing(void **state)
{
    static const char *const bad[] = {"flip_walk_b1_bit0", "flip_walk_b1_bit7", "bad_field_bool_2",
                                      "wrong_length_walk_3", "bad_field_speed_1024"};
    size_t i;
    float odo[3];
    uint16_t steps = motor_step_count(); /* the standard stance of the boot */
    (void)state;
    for (i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        rig_run_ms(25); /* past the stale timeout, so each frame starts clean */
        assert_int_equal(send_vector(vector(bad[i])), HW_RAW_FAIL);
    }
    rig_run_ms(300);
    motor_odometry(odo);
    assert_int_equal(motor_step_count(), steps);
    assert_true(odo[0] == 0.0f && odo[1] == 0.0f);
}

static void test_requests_the_motor_unit_has_no_reply_for_get_fail(void **state)
{
    (void)state;
    assert_int_equal(send_vector(vector("request_sensor_data")), HW_RAW_FAIL);
    assert_int_equal(rig_spi_read1(), 0x00);
    assert_int_equal(send_vector(vector("obstacle_gait_on")), HW_RAW_ACK);
}

int main(int argc, char **argv)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_busy_request_is_acked_then_answered_a_byte_later, setup),
        cmocka_unit_test_setup(test_servo_status_reply_reports_the_bus, setup),
        cmocka_unit_test_setup(test_debug_strings_come_oldest_first_then_empty, setup),
        cmocka_unit_test_setup(test_walk_vector_is_taken, setup),
        cmocka_unit_test_setup(test_bad_frames_get_fail_and_change_nothing, setup),
        cmocka_unit_test_setup(test_requests_the_motor_unit_has_no_reply_for_get_fail, setup),
    };
    if (argc < 2) {
        fprintf(stderr, "usage: %s schemas/vectors/frames.txt\n", argv[0]);
        return 2;
    }
    vecs = vec_load(argv[1], &nvecs);
    if (!vecs)
        return 2;
    return cmocka_run_group_tests_name("motor_spi", tests, NULL, NULL);
}
