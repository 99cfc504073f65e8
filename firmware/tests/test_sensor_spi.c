/* The sensor unit over SPI, byte by byte through hal_host_spi_transfer (one-byte MISO lag), with
 * the frames of schemas/vectors/frames.txt: replies for 0x24 and 0x25, FAIL for everything a
 * sensor unit does not take, for parity failures and bad lengths, and consistent snapshots. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "hw_frame.h"
#include "ir_calibration.h"
#include "sensor.h"
#include "test_sensor_rig.h"
#include "vectors.h"

#define FILL_US 300000u    /* more than a whole filter window of samples */
#define PAUSE_US 25000u    /* longer than HW_SPI_STALE_MS: the master resynchronises */

static vec_t *vs;
static size_t nvs;

static const vec_t *vector(const char *name)
{
    size_t i;
    for (i = 0; i < nvs; i++)
        if (strcmp(vs[i].name, name) == 0)
            return &vs[i];
    fail_msg("vector %s is not in the vector file", name);
    return NULL;
}

static long field(const vec_t *v, const char *name)
{
    size_t i;
    for (i = 0; i < v->nfields; i++)
        if (strcmp(v->fields[i].name, name) == 0)
            return strtol(v->fields[i].value, NULL, 10);
    fail_msg("vector %s has no field %s", v->name, name);
    return -1;
}

static void set_lidar(long cm)
{
    rig_set_lidar_cm(cm == HW_INVALID_SENSOR_DATA_LIDAR ? RIG_NONE : (uint16_t)cm);
}

/* the world a sensor_data vector describes */
static void world_of_sensor_vector(const vec_t *v)
{
    rig_set_ir_cm(HW_IR_PORT_DOWN, (uint8_t)field(v, "ir_down"));
    rig_set_ir_cm(HW_IR_PORT_FL, (uint8_t)field(v, "ir_fl"));
    rig_set_ir_cm(HW_IR_PORT_BL, (uint8_t)field(v, "ir_bl"));
    rig_set_ir_cm(HW_IR_PORT_FR, (uint8_t)field(v, "ir_fr"));
    rig_set_ir_cm(HW_IR_PORT_BR, (uint8_t)field(v, "ir_br"));
    set_lidar(field(v, "lidar"));
}

/* a world that gives a corridor_data vector: left from front - 1 and back + 1, right from
 * front + 1 and back (the mean rounds down); an invalid side has its front sensor out of range */
static void world_of_corridor_vector(const vec_t *v)
{
    long left = field(v, "left"), right = field(v, "right");
    rig_set_ir_cm(HW_IR_PORT_DOWN, (uint8_t)field(v, "down"));
    rig_set_ir_cm(HW_IR_PORT_FL, left == IR_OUT_OF_RANGE ? IR_OUT_OF_RANGE : (uint8_t)(left - 1));
    rig_set_ir_cm(HW_IR_PORT_BL, left == IR_OUT_OF_RANGE ? 50 : (uint8_t)(left + 1));
    rig_set_ir_cm(HW_IR_PORT_FR, right == IR_OUT_OF_RANGE ? IR_OUT_OF_RANGE : (uint8_t)(right + 1));
    rig_set_ir_cm(HW_IR_PORT_BR, right == IR_OUT_OF_RANGE ? 60 : (uint8_t)right);
    set_lidar(field(v, "lidar"));
}

/* A flip in the leading 0x00 makes the slave take it for a type byte: the frame it sees starts
 * one byte early, so its verdict may come before the ACK slot (the master still never sees ACK,
 * and nothing runs). Every other bad frame is answered FAIL exactly in the ACK slot. */
static int garbage_byte_hit(const vec_t *v)
{
    return strstr(v->name, "_b0_") != NULL;
}

static void assert_reply_is(uint8_t id, const vec_t *expect)
{
    uint8_t reply[HW_MAX_LENGTH + 2], len;
    assert_int_equal(rig_request(id, reply, &len), HW_RAW_ACK);
    assert_int_equal(len, expect->n);
    assert_memory_equal(reply, expect->bytes, len);
}

static void assert_decodes(const uint8_t *frame, uint8_t len, uint8_t id)
{
    hw_decoder_t d;
    uint8_t i;
    hw_verdict_t v = HW_DEC_MORE;
    hw_decoder_init(&d, 0);
    for (i = 0; i < len; i++) {
        v = hw_decoder_feed(&d, frame[i]);
        if (i + 1u < len)
            assert_int_equal(v, HW_DEC_MORE);
    }
    assert_int_equal(v, HW_DEC_FRAME);
    assert_int_equal(hw_decoder_id(&d), id);
}

static int boot(void **state)
{
    (void)state;
    rig_boot(1000000u);
    return 0;
}

static void test_sensor_data_replies_match_the_vectors(void **state)
{
    static const char *const names[] = {"sensor_data_corridor", "sensor_data_out_of_range"};
    size_t i;
    (void)state;
    for (i = 0; i < sizeof names / sizeof names[0]; i++) {
        const vec_t *v = vector(names[i]);
        world_of_sensor_vector(v);
        rig_run_us(FILL_US);
        assert_reply_is(HW_ID_SENSOR_DATA, v);
    }
}

static void test_corridor_replies_match_the_vectors(void **state)
{
    static const char *const names[] = {"corridor_data", "corridor_data_open_left"};
    size_t i;
    (void)state;
    for (i = 0; i < sizeof names / sizeof names[0]; i++) {
        const vec_t *v = vector(names[i]);
        world_of_corridor_vector(v);
        rig_run_us(FILL_US);
        assert_reply_is(HW_ID_CORRIDOR_DATA, v);
    }
}

static void test_corridor_uses_the_right_ports(void **state)
{
    uint8_t reply[HW_MAX_LENGTH + 2], len;
    (void)state;
    /* every sensor different, so a swapped index shows (2016 sent BR as "down") */
    rig_set_ir_cm(HW_IR_PORT_DOWN, 12);
    rig_set_ir_cm(HW_IR_PORT_FL, 30);
    rig_set_ir_cm(HW_IR_PORT_BL, 50);
    rig_set_ir_cm(HW_IR_PORT_FR, 90);
    rig_set_ir_cm(HW_IR_PORT_BR, 130);
    rig_set_lidar_cm(2500);
    rig_run_us(FILL_US);
    assert_int_equal(rig_request(HW_ID_CORRIDOR_DATA, reply, &len), HW_RAW_ACK);
    assert_int_equal(len, 7);
    assert_decodes(reply, len, HW_ID_CORRIDOR_DATA);
    assert_int_equal(reply[2], 2500 >> 8);   /* lidar MSB first */
    assert_int_equal(reply[3], 2500 & 0xFF);
    assert_int_equal(reply[4], 12);          /* down */
    assert_int_equal(reply[5], 40);          /* left: (30 + 50) / 2 */
    assert_int_equal(reply[6], 110);         /* right: (90 + 130) / 2 */
}

static void test_reply_before_any_sample_is_all_invalid(void **state)
{
    uint8_t reply[HW_MAX_LENGTH + 2], len, i;
    (void)state;
    assert_int_equal(rig_request(HW_ID_SENSOR_DATA, reply, &len), HW_RAW_ACK);
    assert_int_equal(len, 9);
    assert_decodes(reply, len, HW_ID_SENSOR_DATA);
    for (i = 0; i < 5; i++)
        assert_int_equal(reply[2 + i], IR_OUT_OF_RANGE);
    assert_int_equal(reply[7], 0xFF);
    assert_int_equal(reply[8], 0xFF);
    assert_int_equal(rig_request(HW_ID_CORRIDOR_DATA, reply, &len), HW_RAW_ACK);
    assert_decodes(reply, len, HW_ID_CORRIDOR_DATA);
}

static void test_miso_lags_one_byte(void **state)
{
    const vec_t *req = vector("request_sensor_data");
    uint8_t miso[8], i, type;
    (void)state;
    rig_set_ir_cm(HW_IR_PORT_FL, 77);
    rig_run_us(FILL_US);
    /* the 2016 master: the garbage byte, then the frame, each its own transfer */
    rig_xfer(req->bytes, miso, 1);
    rig_xfer(req->bytes + 1, miso + 1, req->n - 1);
    for (i = 0; i < req->n; i++)
        assert_int_equal(miso[i], 0x00);         /* nothing answers while the frame comes in */
    assert_int_equal(rig_read1(), HW_RAW_ACK);   /* the verdict comes in the byte after it */
    type = rig_read1();
    assert_int_equal(type >> HW_ID_SHIFT, HW_ID_SENSOR_DATA);
    assert_int_equal(rig_read1(), HW_LEN_MAX_SENSOR_DATA);
    assert_int_equal(rig_read1(), IR_OUT_OF_RANGE); /* down */
    assert_int_equal(rig_read1(), 77);              /* front-left */
}

static void test_parity_failures_get_fail_and_nothing_else(void **state)
{
    const vec_t *good = vector("sensor_data_corridor");
    size_t i, k, flips = 0;
    (void)state;
    world_of_sensor_vector(good);
    rig_run_us(FILL_US);
    for (i = 0; i < nvs; i++) {
        const vec_t *v = &vs[i];
        if (strncmp(v->name, "flip_request_", 13) != 0)
            continue;
        flips++;
        if (garbage_byte_hit(v))
            assert_int_not_equal(rig_send(v->bytes, v->n), HW_RAW_ACK);
        else
            assert_int_equal(rig_send(v->bytes, v->n), HW_RAW_FAIL);
        for (k = 0; k < 12; k++) {
            uint8_t b = rig_read1();
            if (b != 0x00 && b != HW_RAW_FAIL)
                fail_msg("%s: byte %u after FAIL is 0x%02X, not idle or FAIL", v->name, (unsigned)k, b);
        }
        rig_run_us(PAUSE_US);
        assert_reply_is(HW_ID_SENSOR_DATA, good); /* the unit is unharmed */
    }
    assert_true(flips >= 6);
}

static void test_bad_frames_and_lengths_get_fail(void **state)
{
    const vec_t *good = vector("sensor_data_out_of_range");
    size_t i, n = 0;
    (void)state;
    world_of_sensor_vector(good);
    rig_run_us(FILL_US);
    for (i = 0; i < nvs; i++) {
        const vec_t *v = &vs[i];
        uint8_t answer;
        if (strcmp(v->dir, "mosi") != 0 || strcmp(v->kind, "error") != 0)
            continue;
        if (v->v2_only && !strcmp(v->what, "form"))
            continue; /* a good 2016 frame, refused only by a unit locked in v2 */
        if (!strcmp(v->what, "empty") || !strcmp(v->what, "trailing_bytes"))
            continue; /* no frame at all / a good request whose ACK slot the vector includes */
        answer = rig_send(v->bytes, v->n);
        if (!strcmp(v->what, "truncated") || garbage_byte_hit(v))
            assert_int_not_equal(answer, HW_RAW_ACK);
        else if (answer != vec_fail_byte(v))
            fail_msg("%s (%s): answered 0x%02X, not 0x%02X", v->name, v->what, answer, vec_fail_byte(v));
        rig_run_us(PAUSE_US);
        assert_reply_is(HW_ID_SENSOR_DATA, good);
        n++;
    }
    assert_true(n >= 10);
    assert_int_equal(vector("length_over_limit_21")->n, 24); /* the vectors this test relies on */
    assert_string_equal(vector("wrong_length_walk_3")->what, "wrong_length");
}

static void test_frames_for_other_units_get_fail(void **state)
{
    const vec_t *good = vector("sensor_data_corridor");
    static const char *const motor_requests[] = {"request_busy_rotating", "request_servo_status", "request_debug_string"};
    uint8_t reply[HW_MAX_LENGTH + 2], len;
    size_t i, commands = 0;
    (void)state;
    world_of_sensor_vector(good);
    rig_run_us(FILL_US);
    for (i = 0; i < nvs; i++) {
        const vec_t *v = &vs[i];
        if (strcmp(v->dir, "mosi") || strcmp(v->kind, "frame") || !strcmp(v->what, "data_request"))
            continue;
        assert_int_equal(rig_send(v->bytes, v->n), vec_fail_byte(v)); /* walk, speed, neutral, ... */
        assert_int_equal(rig_read1(), 0x00);
        commands++;
    }
    assert_true(commands >= 5);
    for (i = 0; i < 3; i++) {
        const vec_t *v = vector(motor_requests[i]);
        assert_int_equal(rig_send(v->bytes, v->n), HW_RAW_FAIL);
        assert_int_equal(rig_read1(), 0x00); /* no reply follows */
    }
    assert_int_equal(rig_request(HW_ID_WALK, reply, &len), HW_RAW_FAIL);
    assert_reply_is(HW_ID_SENSOR_DATA, good);
}

static void test_reply_is_one_snapshot(void **state)
{
    const vec_t *before = vector("sensor_data_corridor");
    const vec_t *req = vector("request_sensor_data");
    uint8_t reply[16], now[16], miso[8], i, len;
    (void)state;
    world_of_sensor_vector(before);
    rig_run_us(FILL_US);
    rig_xfer(req->bytes, miso, req->n);
    assert_int_equal(rig_read1(), HW_RAW_ACK);
    for (i = 0; i < 4; i++)
        reply[i] = rig_read1();
    /* the world changes while the master is in the middle of the reply: the LIDAR (unfiltered)
     * changes the snapshot within 15 ms, less than HW_SPI_STALE_MS, so the reply still runs */
    hal_host_adc_set(HW_IR_PORT_BL, 300);
    hal_host_adc_set(HW_IR_PORT_BR, 200);
    rig_set_lidar_cm(300);
    rig_run_us(15000u);
    for (; i < before->n; i++)
        reply[i] = rig_read1();
    assert_memory_equal(reply, before->bytes, before->n); /* all old, none new */
    assert_true(hal_host_irq_enabled());
    assert_int_equal(rig_request(HW_ID_SENSOR_DATA, now, &len), HW_RAW_ACK);
    assert_int_equal((now[7] << 8) | now[8], 300);  /* the snapshot had changed meanwhile */
    rig_run_us(FILL_US);
    assert_int_equal(rig_request(HW_ID_SENSOR_DATA, now, &len), HW_RAW_ACK);
    assert_decodes(now, len, HW_ID_SENSOR_DATA);
    assert_int_equal(now[4], 39); /* BL at raw 300 */
    assert_int_equal(now[6], 60); /* BR at raw 200 */
}

static void test_restart_resets_the_unit(void **state)
{
    uint8_t reply[16], len;
    (void)state;
    rig_set_ir_cm(HW_IR_PORT_FR, 45);
    rig_set_lidar_cm(150);
    rig_run_us(FILL_US);
    assert_int_equal(rig_request(HW_ID_SENSOR_DATA, reply, &len), HW_RAW_ACK);
    assert_int_equal(reply[5], 45);
    /* half a request, then a restart in-process, as the simulator may do */
    assert_int_equal(hal_host_spi_transfer(0x00), 0x00);
    (void)hal_host_spi_transfer(0x09);
    sensor_init();
    assert_true(hal_host_irq_enabled());
    assert_int_equal(rig_request(HW_ID_SENSOR_DATA, reply, &len), HW_RAW_ACK);
    assert_int_equal(reply[5], IR_OUT_OF_RANGE); /* nothing measured since the restart */
    assert_int_equal(reply[7], 0xFF);
    rig_run_us(FILL_US);
    assert_int_equal(rig_request(HW_ID_SENSOR_DATA, reply, &len), HW_RAW_ACK);
    assert_int_equal(reply[5], 45); /* the world (ADC inputs) outlives the restart */
}

int main(int argc, char **argv)
{
    const char *path = argc > 1 ? argv[1] : "schemas/vectors/frames.txt";
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_sensor_data_replies_match_the_vectors, boot),
        cmocka_unit_test_setup(test_corridor_replies_match_the_vectors, boot),
        cmocka_unit_test_setup(test_corridor_uses_the_right_ports, boot),
        cmocka_unit_test_setup(test_reply_before_any_sample_is_all_invalid, boot),
        cmocka_unit_test_setup(test_miso_lags_one_byte, boot),
        cmocka_unit_test_setup(test_parity_failures_get_fail_and_nothing_else, boot),
        cmocka_unit_test_setup(test_bad_frames_and_lengths_get_fail, boot),
        cmocka_unit_test_setup(test_frames_for_other_units_get_fail, boot),
        cmocka_unit_test_setup(test_reply_is_one_snapshot, boot),
        cmocka_unit_test_setup(test_restart_resets_the_unit, boot),
    };
    vs = vec_load(path, &nvs);
    if (!vs)
        return 1;
    return cmocka_run_group_tests_name("sensor_spi", tests, NULL, NULL);
}
