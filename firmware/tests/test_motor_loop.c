/* The whole motor unit in the loop with an emulated AX-12 bus: boot scan (missing and duplicated
 * IDs), stand-up, walking step by step, the deadman, a stop in the middle of a step (servos at
 * the AX-12's speed), strict rotation with the busy flag, and a dead bus that times out without
 * hanging the loop. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "hal_host_motor.h"
#include "hw_messages.h"
#include "leg_region.h"
#include "motor.h" /* must agree with hal_host_motor.h, the compiler checks it here */
#include "motor_rig.h"
#include "standup.h"

#define PI_F 3.14159265f

static void status(hw_msg_servo_status_t *st)
{
    uint8_t p[19];
    assert_int_equal(motor_servo_status_payload(p), 19);
    assert_int_equal(hw_unpack_servo_status(p, 19, st), HW_DEC_FRAME);
}

static void test_boot_configures_scans_and_stands_at_neutral(void **state)
{
    float feet[18];
    int i, id;
    (void)state;
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    assert_int_equal(rig.status_return_level, 1);
    assert_int_equal(rig.return_delay, HW_MOTOR_RETURN_DELAY_US / 2u);
    assert_int_equal(rig.ccw_limit[0], 0xFF);
    assert_int_equal(rig.ccw_limit[1], 0x03);
    for (id = 1; id <= RIG_SERVOS; id++)
        assert_true(rig.reads[id] > 0); /* every ID polled, IDs 1..3 too */
    assert_int_equal(rig.sync_writes, STANDUP_POSES); /* its last pose is the standard stance: no stance step */
    assert_int_equal(rig.bad_packets, 0);
    motor_foot_targets(feet);
    for (i = 0; i < 6; i++)
        assert_true(fabsf(feet[3 * i + 2] - HW_GROUNDED_HEIGHT) < 1e-6f);
    assert_true(fabsf(feet[3 * HW_LEG_LM + 1] - 0.09f) < 1e-4f && fabsf(feet[3 * HW_LEG_LM]) < 1e-4f);
    assert_true(abs((int)rig.goal[15] - 465) <= 2 && abs((int)rig.goal[17] - 707) <= 2); /* LM femur, tibia */
    assert_int_equal(rig.speed[1], HW_SERVO_SPEED_DEFAULT); /* back to the running speed */
}

static void test_scan_reports_missing_and_duplicated_ids(void **state)
{
    hw_msg_servo_status_t st;
    (void)state;
    rig_boot();
    rig.present[3] = 0;
    rig.duplicated[5] = 1;
    assert_true(rig_run_until_state("standup", 2000));
    status(&st);
    assert_int_equal(st.answering & (1u << 2), 0);
    assert_int_equal(st.duplicated, 1u << 4);
    assert_true(st.rx_timeouts >= HW_MOTOR_SCAN_TRIES);
    assert_true(st.rx_bad_packets >= 1);
}

static int walk_steps(int x, int y, int rot, int auto_, int ms)
{
    uint16_t before = motor_step_count();
    int t;
    for (t = 0; t < ms; t += 100) { /* the master repeats its command every 100 ms */
        assert_true(rig_walk(x, y, rot, auto_));
        rig_run_ms(100);
    }
    return motor_step_count() - before;
}

static void test_walking_forward_moves_forward_one_command_per_step(void **state)
{
    float odo[3];
    uint8_t tripods[2] = {0, 0};
    int i;
    (void)state;
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    for (i = 0; i < 20; i++) {
        uint16_t n = motor_step_count();
        assert_true(rig_walk(100, 0, 0, 0));
        while (motor_step_count() == n)
            rig_run_ms(1);
        tripods[motor_last_raised_tripod()]++;
    }
    assert_true(tripods[0] == 10 && tripods[1] == 10);
    motor_odometry(odo);
    assert_true(odo[0] > 1.0f && fabsf(odo[1]) < 1e-3f);
    /* the newest command is taken after every step: now backward */
    assert_true(walk_steps(-100, 0, 0, 0, 1000) > 3);
    motor_odometry(odo);
    assert_true(odo[0] < 1.0f);
}

static void test_deadman_stops_after_a_second_without_walk_frames(void **state)
{
    uint16_t n;
    (void)state;
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    assert_true(rig_walk(100, 0, 0, 1));
    rig_run_ms(HW_MOTOR_DEADMAN_MS + 200);
    n = motor_step_count();
    rig_run_ms(2000);
    assert_int_equal(motor_step_count(), n);
    assert_string_equal(motor_state_name(), "ready");
    assert_true(walk_steps(100, 0, 0, 1, 500) > 0); /* and walks again when commands return */
}

/* ---- a stop in the middle of a step, with servos that move at the AX-12's speed ---------------- */

#define STOP_BOUND_MS 100u   /* body motion must end this soon after the stop frame */

/* the tripod whose feet are commanded off the ground, -1 when all six are down */
static int raised_tripod(void)
{
    float feet[18];
    int leg;
    motor_foot_targets(feet);
    for (leg = 0; leg < 6; leg++)
        if (feet[3 * leg + 2] > HW_GROUNDED_HEIGHT + 1e-4f)
            return leg_tripod((uint8_t)leg);
    return -1;
}

/* a grounded foot's three servos: the ones that move the body */
static void grounded_positions(int raised, uint16_t out[18])
{
    int leg, j, n = 0;
    for (leg = 0; leg < 6; leg++)
        for (j = 0; j < 3; j++)
            out[n++] = leg_tripod((uint8_t)leg) == raised ? 0 : rig.position[leg_servo_ids[leg][j]];
}

/* runs ms milliseconds; returns the last one in which a servo of a grounded leg moved (0: none) */
static uint32_t last_grounded_move_ms(int raised, uint32_t ms)
{
    uint16_t before[18], pos[18];
    uint32_t t, last = 0;
    grounded_positions(raised, before);
    for (t = 1; t <= ms; t++) {
        rig_run_ms(1);
        grounded_positions(raised, pos);
        if (memcmp(pos, before, sizeof pos) != 0)
            last = t;
        memcpy(before, pos, sizeof pos);
    }
    return last;
}

/* walks forward (a command every 100 ms) until the swinging tripod is carried, then delay_ms more */
static void walk_into_the_carry(uint32_t delay_ms)
{
    float lifted[18], now[18];
    uint32_t t = 0, since_cmd = 0;
    int phase = 0; /* 0: wait for a step to begin lifting, 1: for the lift to end, 2: for the carry */
    assert_true(rig_walk(100, 0, 0, 0));
    while (phase < 3) {
        int r;
        rig_run_ms(1);
        if (++since_cmd >= 100) {
            assert_true(rig_walk(100, 0, 0, 0));
            since_cmd = 0;
        }
        assert_true(++t < 5000);
        r = raised_tripod();
        motor_foot_targets(now);
        if (phase == 0 && r < 0)
            phase = 1;
        else if (phase == 1 && r >= 0 && fabsf(now[3 * tripod_legs[r][0] + 2] - (HW_GROUNDED_HEIGHT + HW_GAIT_SWING_LIFT_HEIGHT)) < 1e-5f) {
            memcpy(lifted, now, sizeof now);
            phase = 2;
        } else if (phase == 2 && (now[3 * tripod_legs[r][0]] != lifted[3 * tripod_legs[r][0]] ||
                                  now[3 * tripod_legs[r][0] + 1] != lifted[3 * tripod_legs[r][0] + 1])) {
            phase = 3;
        }
    }
    rig_run_ms(delay_ms);
}

/* after a stop frame at time 0: the grounded servos stop within STOP_BOUND_MS, the feet stay
 * where they were commanded then (so on their segments and in their regions) and come down */
static void check_stop_mid_carry(uint32_t delay_ms)
{
    leg_regions_t reg;
    vec2_t at[6];
    float at_stop[18], feet[18];
    uint32_t t;
    uint16_t steps;
    int raised, leg;
    leg_regions_build(&reg);
    walk_into_the_carry(delay_ms);
    raised = raised_tripod();
    assert_true(raised >= 0);
    motor_foot_targets(at_stop);
    steps = motor_step_count();
    assert_true(rig_walk(0, 0, 0, 0)); /* the edge's stop frame */
    assert_true(last_grounded_move_ms(raised, 1500) <= STOP_BOUND_MS);
    assert_string_equal(motor_state_name(), "ready");
    assert_int_equal(motor_step_count(), steps + 1); /* the step cut short counts as one */
    assert_int_equal(motor_last_raised_tripod(), raised);
    motor_foot_targets(feet);
    for (leg = 0; leg < 6; leg++) {
        assert_true(feet[3 * leg + 2] == HW_GROUNDED_HEIGHT);  /* six feet down */
        assert_true(feet[3 * leg] == at_stop[3 * leg] && feet[3 * leg + 1] == at_stop[3 * leg + 1]);
        at[leg] = vec2(feet[3 * leg], feet[3 * leg + 1]);
    }
    assert_true(leg_regions_hold(&reg, at, 1e-5f));
    for (t = 0; t < 18; t++) /* and the servos got there */
        assert_true(abs((int)rig.goal[t + 1] - (int)rig.position[t + 1]) <= 1);
}

static void test_a_stop_frame_mid_carry_stops_the_body_within_a_substep(void **state)
{
    static const uint32_t delays[] = {0, 15, 30, 45, 60, 90, 120, 150, 200};
    float odo0[3], odo1[3];
    size_t i;
    (void)state;
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    rig.ax12_speed = 1;
    assert_int_equal(rig.speed[1], HW_SERVO_SPEED_DEFAULT);
    for (i = 0; i < sizeof delays / sizeof delays[0]; i++) {
        check_stop_mid_carry(delays[i]); /* each walks again from where the last stopped */
        motor_odometry(odo0);
        assert_true(walk_steps(100, 0, 0, 0, 1500) >= 1);
        motor_odometry(odo1);
        assert_true(odo1[0] > odo0[0] + 0.03f);
        assert_true(rig_walk(0, 0, 0, 0));
        rig_run_ms(1500);
    }
}

static void test_the_firmware_deadman_stops_mid_step_the_same_way(void **state)
{
    uint32_t offset, t;
    int raised = -1, leg, mid_step = 0;
    float feet[18];
    (void)state;
    /* the last frame at several points of a step, so the deadman expires in every phase */
    for (offset = 0; offset < 600; offset += 50) {
        raised = -1;
        rig_boot();
        assert_true(rig_run_until_state("ready", 3000));
        rig.ax12_speed = 1;
        assert_true(rig_walk(100, 0, 0, 0));
        rig_run_ms(offset);
        assert_true(rig_walk(100, 0, 0, 0)); /* the last: steps go on until the deadman */
        for (t = 0; t <= HW_MOTOR_DEADMAN_MS; t++) {
            rig_run_ms(1);
            if (raised_tripod() >= 0)
                raised = raised_tripod(); /* up now, or the tripod just set down */
        }
        mid_step += raised_tripod() >= 0;
        assert_true(last_grounded_move_ms(raised, 1500) <= STOP_BOUND_MS);
        motor_foot_targets(feet);
        for (leg = 0; leg < 6; leg++)
            assert_true(feet[3 * leg + 2] == HW_GROUNDED_HEIGHT);
        assert_string_equal(motor_state_name(), "ready");
    }
    assert_true(mid_step >= 6); /* most of a step has a tripod in the air */
}

static void test_zero_command_stands_still(void **state)
{
    (void)state;
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    assert_int_equal(walk_steps(0, 0, 0, 0, 1000), 0);
    assert_int_equal(walk_steps(0, 0, 0, 1, 1000), 0);
}

static void test_strict_rotation_runs_in_full_with_busy_set(void **state)
{
    float odo[3], feet[18], off = 0.0f;
    uint8_t reply[4];
    int t, leg, busy_seen = 0;
    (void)state;
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    assert_true(rig_walk(0, 0, 40, 1));
    for (t = 0; t < 5000 && (t < 10 || motor_busy_rotating()); t += 10) {
        if (t % 100 == 0)
            assert_true(rig_walk(0, 0, 40, 1)); /* repeats of the same frame: one rotation only */
        rig_run_ms(10);
        if (motor_busy_rotating()) {
            busy_seen = 1;
            assert_int_equal(rig_request(HW_ID_BUSY_ROTATING, reply, sizeof reply), 2);
            assert_int_equal(reply[0], 0x0F); /* busy = 1 */
            assert_int_equal(reply[1], 1);
        }
    }
    assert_true(busy_seen);
    assert_false(motor_busy_rotating());
    assert_string_equal(motor_state_name(), "ready"); /* busy clears with the last step down */
    motor_odometry(odo);
    assert_true(fabsf(odo[2] - 0.40f * PI_F) <= HW_GAIT_STRICT_ROTATION_TOLERANCE);
    motor_foot_targets(feet);
    for (leg = 0; leg < 6; leg++) {
        assert_true(feet[3 * leg + 2] == HW_GROUNDED_HEIGHT);
        off = fmaxf(off, hypotf(feet[3 * leg] - leg_neutral((uint8_t)leg).x, feet[3 * leg + 1] - leg_neutral((uint8_t)leg).y));
    }
    assert_true(off > 0.01f); /* where the last rotation step left them, not yet the stance */
    rig_run_ms(HW_MOTOR_ROTATION_STANCE_MS + 1500); /* standing: the standard stance after a while */
    motor_odometry(odo);
    assert_true(fabsf(odo[2] - 0.40f * PI_F) <= HW_GAIT_STRICT_ROTATION_TOLERANCE);
    assert_string_equal(motor_state_name(), "ready");
    motor_foot_targets(feet);
    for (leg = 0; leg < 6; leg++)
        assert_true(hypotf(feet[3 * leg] - leg_neutral((uint8_t)leg).x, feet[3 * leg + 1] - leg_neutral((uint8_t)leg).y) <= 0.001f);
    /* a different command re-arms it: clockwise now */
    assert_true(rig_walk(0, 0, -20, 1));
    rig_run_ms(50);
    assert_true(motor_busy_rotating());
}

/* the brain waits out a rotation with zero walks in auto, a 2016 central unit sends it once and
 * polls the busy flag: neither ends it, the firmware's deadman neither; a zero walk in manual form
 * (the edge's Stop latch) does, at the next sub-step boundary, and a later keep-alive in auto form
 * does not undo that */
static void test_a_strict_rotation_ends_on_a_manual_stop_only(void **state)
{
    float odo[3], after[3], feet[18];
    int t, leg;
    (void)state;
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    rig.ax12_speed = 1;
    assert_true(rig_walk(0, 0, 100, 1)); /* turn around: several steps */
    for (t = 0; t < 600; t += 10) {
        if (t % 100 == 0 && t > 0)
            assert_true(rig_walk(0, 0, 0, 1)); /* the brain waiting for busy to clear */
        rig_run_ms(10);
    }
    assert_true(motor_busy_rotating());
    assert_true(rig_walk(0, 0, 0, 0)); /* the Stop latch's frame */
    rig_run_ms(5);
    assert_true(rig_walk(0, 0, 0, 1)); /* then a keep-alive in auto form: the stop holds */
    for (t = 0; t < 300 && motor_busy_rotating(); t += 10)
        rig_run_ms(10);
    assert_false(motor_busy_rotating());
    assert_string_equal(motor_state_name(), "ready");
    motor_odometry(odo);
    assert_true(odo[2] > 0.05f && odo[2] < 0.9f * PI_F); /* cut short, not finished */
    motor_foot_targets(feet);
    for (leg = 0; leg < 6; leg++)
        assert_true(feet[3 * leg + 2] == HW_GROUNDED_HEIGHT);
    rig_run_ms(1500);
    motor_odometry(after);
    assert_true(after[2] == odo[2]); /* and it stays where it stopped */

    /* no frame at all after the turn (2016's way), past the deadman: it turns in full. The servos
     * at the AX-12's speed (default 200), so that the half turn outlasts the deadman (with the
     * rig's instant servos it is over within the deadman) */
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    rig.ax12_speed = 1;
    assert_true(rig_walk(0, 0, 100, 1));
    for (t = 0; t < 10000 && (t < 100 || motor_busy_rotating()); t += 10)
        rig_run_ms(10);
    assert_true(t > (int)HW_MOTOR_DEADMAN_MS);
    motor_odometry(odo);
    assert_true(fabsf(odo[2] - PI_F) <= HW_GAIT_STRICT_ROTATION_TOLERANCE);
}

static void test_dead_bus_times_out_and_never_hangs(void **state)
{
    hw_msg_servo_status_t st;
    int id;
    (void)state;
    rig_boot();
    for (id = 1; id <= RIG_SERVOS; id++)
        rig.present[id] = 0;
    assert_true(rig_run_until_state("ready", 5000));
    status(&st);
    assert_int_equal(st.answering, 0);
    assert_true(st.rx_timeouts >= 18 * HW_MOTOR_SCAN_TRIES);
    assert_true(walk_steps(100, 0, 0, 0, 2000) > 0); /* every READ waits out its timeout */
}

static void test_garbled_replies_are_counted(void **state)
{
    hw_msg_servo_status_t st;
    (void)state;
    rig_boot();
    rig.corrupt_checksum = 1;
    assert_true(rig_run_until_state("standup", 2000));
    status(&st);
    assert_int_equal(st.answering, 0);
    assert_true(st.rx_bad_packets >= 18);
}

static float highest_foot_while_walking(void)
{
    float feet[18], top = -1.0f;
    int t, i;
    for (t = 0; t < 1000; t++) {
        if (t % 100 == 0)
            assert_true(rig_walk(100, 0, 0, 0));
        rig_run_ms(1);
        motor_foot_targets(feet);
        for (i = 0; i < 6; i++)
            if (feet[3 * i + 2] > top)
                top = feet[3 * i + 2];
    }
    return top;
}

static float lowest_foot(void)
{
    float feet[18], low = 1.0f;
    int i;
    motor_foot_targets(feet);
    for (i = 0; i < 6; i++)
        if (feet[3 * i + 2] < low)
            low = feet[3 * i + 2];
    return low;
}

/* the obstacle gait (0x06 on) from the next step on: the body raised, every swing at the full
 * obstacle lift above the raised ground; off again, the normal swing and ground */
static void test_obstacle_gait_lifts_the_feet_higher(void **state)
{
    const uint8_t on[] = {0x00, 0x1B, 0x01}, off[] = {0x00, 0x18, 0x00};
    const float ground = HW_GROUNDED_HEIGHT - HW_GAIT_OBSTACLE_BODY_RAISE;
    float normal, high;
    (void)state;
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    normal = highest_foot_while_walking();
    assert_true(fabsf(normal - (HW_GROUNDED_HEIGHT + HW_GAIT_SWING_LIFT_HEIGHT)) < 1e-5f);
    rig_spi(on, NULL, sizeof on);
    assert_int_equal(rig_spi_read1(), HW_RAW_ACK);
    high = highest_foot_while_walking();
    assert_true(high == ground + HW_GAIT_OBSTACLE_LIFT_HEIGHT);
    assert_true(lowest_foot() == ground);
    rig_spi(off, NULL, sizeof off);
    assert_int_equal(rig_spi_read1(), HW_RAW_ACK);
    (void)highest_foot_while_walking(); /* the step under way ends in the obstacle gait */
    assert_true(fabsf(highest_foot_while_walking() - normal) < 1e-5f);
    assert_true(lowest_foot() == HW_GROUNDED_HEIGHT);
}

/* In the obstacle gait every servo gets a moving speed in proportion to its travel with each
 * sub-step's goals (the commanded one for the furthest), so the joints of a rising foot arrive
 * together and it rises straight; after it, one broadcast brings every servo back to the
 * commanded speed. With servos that move at the speeds written to them. */
static void test_obstacle_gait_moves_the_joints_in_step_and_gives_the_speed_back(void **state)
{
    const uint8_t on[] = {0x00, 0x1B, 0x01}, off[] = {0x00, 0x18, 0x00};
    const int v = HW_SERVO_SPEED_DEFAULT;
    int t, id, spread = 0;
    (void)state;
    rig_boot();
    rig.ax12_speed = 1;
    assert_true(rig_run_until_state("ready", 6000));
    rig_spi(on, NULL, sizeof on);
    assert_int_equal(rig_spi_read1(), HW_RAW_ACK);
    for (t = 0; t < 3000; t++) {
        int lo = 1023, hi = 0;
        if (t % 100 == 0)
            assert_true(rig_walk(100, 0, 0, 0));
        rig_run_ms(1);
        for (id = 1; id <= RIG_SERVOS; id++) {
            assert_true(rig.speed[id] >= 1 && rig.speed[id] <= v);
            if (rig.speed[id] < lo) lo = rig.speed[id];
            if (rig.speed[id] > hi) hi = rig.speed[id];
        }
        if (hi == v && lo < hi)
            spread++;
    }
    assert_true(spread > 1000);
    assert_true(motor_step_count() >= 2);
    rig_spi(off, NULL, sizeof off);
    assert_int_equal(rig_spi_read1(), HW_RAW_ACK);
    for (t = 0; t < 2000; t++) {
        if (t % 100 == 0)
            assert_true(rig_walk(100, 0, 0, 0));
        rig_run_ms(1);
    }
    for (id = 1; id <= RIG_SERVOS; id++)
        assert_int_equal(rig.speed[id], v);
}

static void test_restart_in_process_resets_everything(void **state)
{
    (void)state;
    rig_boot();
    assert_true(rig_run_until_state("ready", 3000));
    assert_true(walk_steps(100, 0, 0, 0, 500) > 0);
    rig_boot();
    assert_string_equal(motor_state_name(), "boot");
    assert_int_equal(motor_step_count(), 0);
    assert_false(motor_busy_rotating());
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_boot_configures_scans_and_stands_at_neutral),
        cmocka_unit_test(test_scan_reports_missing_and_duplicated_ids),
        cmocka_unit_test(test_walking_forward_moves_forward_one_command_per_step),
        cmocka_unit_test(test_deadman_stops_after_a_second_without_walk_frames),
        cmocka_unit_test(test_a_stop_frame_mid_carry_stops_the_body_within_a_substep),
        cmocka_unit_test(test_the_firmware_deadman_stops_mid_step_the_same_way),
        cmocka_unit_test(test_zero_command_stands_still),
        cmocka_unit_test(test_strict_rotation_runs_in_full_with_busy_set),
        cmocka_unit_test(test_a_strict_rotation_ends_on_a_manual_stop_only),
        cmocka_unit_test(test_dead_bus_times_out_and_never_hangs),
        cmocka_unit_test(test_garbled_replies_are_counted),
        cmocka_unit_test(test_obstacle_gait_lifts_the_feet_higher),
        cmocka_unit_test(test_obstacle_gait_moves_the_joints_in_step_and_gives_the_speed_back),
        cmocka_unit_test(test_restart_in_process_resets_everything),
    };
    return cmocka_run_group_tests_name("motor_loop", tests, NULL, NULL);
}
