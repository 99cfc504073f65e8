/* IK against forward kinematics, the AX-12 conversion, the neutral stance the 2016 robot stood
 * with, the stand-up's poses, and the leg regions: reachable everywhere at ground and swing
 * height, and at every height of the obstacle gait's lift with its raised body, never under the
 * body, never in a neighbour's region. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <cmocka.h>

#include "ax12_units.h"
#include "ik.h"
#include "leg_region.h"
#include "standup.h"

static float dist3(foot3_t a, foot3_t b)
{
    float dx = a.x - b.x, dy = a.y - b.y, dh = a.h - b.h;
    return sqrtf(dx * dx + dy * dy + dh * dh);
}

static void test_every_reachable_target_matches_forward_kinematics(void **state)
{
    uint8_t leg;
    int ok = 0, refused = 0;
    float x, y, h;
    (void)state;
    for (leg = 0; leg < LEGS; leg++)
        for (x = -0.22f; x <= 0.22f; x += 0.01f)
            for (y = -0.22f; y <= 0.22f; y += 0.01f)
                for (h = -0.22f; h <= 0.08f; h += 0.01f) {
                    foot3_t t = {x, y, h};
                    joint_angles_t a = {9, 9, 9};
                    if (ik_leg(leg, t, &a) != IK_OK) {
                        assert_true(a.coxa == 9 && a.femur == 9 && a.tibia == 9); /* untouched */
                        refused++;
                        continue;
                    }
                    assert_true(dist3(fk_leg(leg, &a), t) < 0.001f);
                    assert_true(fabsf(a.coxa) <= HW_JOINT_LIMIT && fabsf(a.femur) <= HW_JOINT_LIMIT &&
                                fabsf(a.tibia) <= HW_JOINT_LIMIT);
                    ok++;
                }
    assert_true(ok > 20000);
    assert_true(refused > 20000);
}

static void test_unreachable_and_nan_targets_are_refused(void **state)
{
    joint_angles_t a;
    foot3_t far = {0.3f, 0.3f, -0.1f}, close = {0.0f, 0.0f, 0.0f}, nan = {NAN, 0.0f, -0.13f};
    foot3_t inf = {0.1f, INFINITY, -0.13f}, behind = {-0.12f, -0.12f, -0.13f};
    (void)state;
    assert_int_equal(ik_leg(HW_LEG_LF, far, &a), IK_TOO_FAR);
    assert_int_equal(ik_leg(HW_LEG_LM, close, &a), IK_TOO_CLOSE);
    assert_int_equal(ik_leg(HW_LEG_LF, nan, &a), IK_NOT_FINITE);
    assert_int_equal(ik_leg(HW_LEG_LF, inf, &a), IK_NOT_FINITE);
    assert_int_equal(ik_leg(HW_LEG_LF, behind, &a), IK_JOINT_LIMIT);
}

static void test_servo_conversion_is_1023_units_over_300_degrees(void **state)
{
    const float deg = 3.14159265f / 180.0f;
    (void)state;
    assert_int_equal(ax12_units_from_rad(0.0f), 511);
    assert_int_equal(ax12_units_from_rad(150.0f * deg), 1023);   /* 511 + 511.5, clamped */
    assert_int_equal(ax12_units_from_rad(-150.0f * deg), 0);
    assert_int_equal(ax12_units_from_rad(1.0f), 511 + 195);      /* 195.38 units/rad, not 171.9 */
    assert_int_equal(ax12_units_from_rad(-90.0f * deg), 511 - 307);
    assert_int_equal(ax12_units_from_rad(3.0f), 1023);
    assert_int_equal(ax12_units_from_rad(NAN), 511);
    assert_int_equal(ax12_units_from_rad(-INFINITY), 511);
    assert_true(fabsf(ax12_rad_from_units(706) - 1.0f) < 0.003f);
    assert_true(fabsf(HW_AX12_UNITS_PER_RAD - 1023.0f / (300.0f * deg)) < 0.01f);
}

static void test_neutral_stance_gets_the_goals_the_2016_robot_stood_with(void **state)
{
    /* reference 4.2, computed neutral stance, coxa/femur/tibia per leg in gait order */
    const int table[LEGS][3] = {{488, 459, 694}, {534, 563, 328}, {511, 465, 707},
                                {511, 557, 315}, {534, 459, 694}, {488, 563, 328}};
    uint8_t leg, j;
    (void)state;
    for (leg = 0; leg < LEGS; leg++) {
        joint_angles_t a;
        uint16_t g[3], back[3];
        foot3_t f = {leg_neutral(leg).x, leg_neutral(leg).y, HW_GROUNDED_HEIGHT};
        assert_int_equal(ik_leg(leg, f, &a), IK_OK);
        ax12_leg_goals(leg, &a, g);
        /* coxa: no offset, so the same physical angle as 2016 meant, now converted correctly */
        assert_true(fabsf((float)g[0] - (511.0f + (float)(table[leg][0] - 511) * HW_AX12_UNITS_PER_RAD / 171.887f)) <= 1.0f);
        for (j = 1; j < 3; j++) /* femur, tibia: the offsets were re-derived to keep these */
            assert_true(abs((int)g[j] - table[leg][j]) <= 2);
        a = ax12_leg_angles(leg, g);
        ax12_leg_goals(leg, &a, back);
        for (j = 0; j < 3; j++)
            assert_int_equal(back[j], g[j]);
        assert_true(dist3(fk_leg(leg, &a), f) < 0.002f); /* one unit of rounding per joint */
    }
}

/* every stand-up pose reachable with 0.1 rad to spare, each foot inside its leg region and no
 * further from the body centre than its neutral foot, each pose lower than the one before (the body
 * rises), the last the standard stance */
static void test_standup_poses_fit_inside_the_standard_stance(void **state)
{
    static leg_regions_t r;
    foot3_t pose[LEGS];
    float before = 0.0f;
    uint8_t leg, i;
    (void)state;
    leg_regions_build(&r);
    for (i = 0; i < STANDUP_POSES; i++) {
        standup_pose(i, pose);
        for (leg = 0; leg < LEGS; leg++) {
            vec2_t p = vec2(pose[leg].x, pose[leg].y);
            joint_angles_t a;
            assert_int_equal(ik_leg(leg, pose[leg], &a), IK_OK);
            assert_true(fabsf(a.femur) <= HW_JOINT_LIMIT - 0.1f && fabsf(a.tibia) <= HW_JOINT_LIMIT - 0.1f);
            assert_true(leg_region_contains(&r, leg, p, 0.0f));
            assert_true(vec2_len(vec2_add(leg_mount(leg), p)) <= vec2_len(vec2_add(leg_mount(leg), leg_neutral(leg))) + 1e-6f);
            assert_true(i == 0 || pose[leg].h < before);
        }
        before = pose[0].h;
    }
    for (leg = 0; leg < LEGS; leg++) {
        assert_true(pose[leg].x == leg_neutral(leg).x && pose[leg].y == leg_neutral(leg).y);
        assert_true(pose[leg].h == HW_GROUNDED_HEIGHT);
    }
}

static const float footprint[][2] = {{0.12f, 0.06f}, {0.0f, 0.10f}, {-0.12f, 0.06f},
                                     {-0.12f, -0.06f}, {0.0f, -0.10f}, {0.12f, -0.06f}};

static int under_body(vec2_t p)
{
    size_t i, n = sizeof footprint / sizeof footprint[0];
    for (i = 0; i < n; i++) { /* convex, counter-clockwise: inside = left of every edge */
        const float *a = footprint[i], *b = footprint[(i + 1) % n];
        if ((b[0] - a[0]) * (p.y - a[1]) - (b[1] - a[1]) * (p.x - a[0]) < 0.0f)
            return 0;
    }
    return 1;
}

static void test_whole_region_is_reachable_outside_the_body(void **state)
{
    static leg_regions_t r;
    uint8_t leg;
    float x, y;
    int inside = 0;
    (void)state;
    leg_regions_build(&r);
    for (leg = 0; leg < LEGS; leg++) {
        assert_true(leg_region_contains(&r, leg, leg_neutral(leg), 0.0f));
        for (x = -0.15f; x <= 0.15f; x += 0.004f)
            for (y = -0.15f; y <= 0.15f; y += 0.004f) {
                vec2_t p = vec2(x, y), body = vec2_add(p, leg_mount(leg));
                foot3_t ground = {x, y, HW_GROUNDED_HEIGHT}, swing = {x, y, HW_GROUNDED_HEIGHT + HW_GAIT_SWING_LIFT_HEIGHT};
                joint_angles_t a;
                if (!leg_region_contains(&r, leg, p, 0.0f))
                    continue;
                inside++;
                assert_int_equal(ik_leg(leg, ground, &a), IK_OK);
                assert_int_equal(ik_leg(leg, swing, &a), IK_OK); /* the knee never saturates */
                assert_false(under_body(body));
            }
    }
    assert_true(inside > 1000);
}

/* the least distance between the segments a0-a1 and b0-b1: 400 points along each, each to the
 * other segment by projection */
static float point_to_segment(vec2_t p, vec2_t b0, vec2_t b1)
{
    vec2_t d = vec2_sub(b1, b0);
    float t = vec2_dot(vec2_sub(p, b0), d) / vec2_dot(d, d);
    t = t < 0.0f ? 0.0f : (t > 1.0f ? 1.0f : t);
    return vec2_len(vec2_sub(p, vec2_add(b0, vec2_scale(d, t))));
}

static float sampled_distance(vec2_t a0, vec2_t a1, vec2_t b0, vec2_t b1)
{
    float best = 1e9f;
    int i;
    for (i = 0; i <= 400; i++) {
        float k = (float)i / 400.0f;
        float da = point_to_segment(vec2_add(a0, vec2_scale(vec2_sub(a1, a0), k)), b0, b1);
        float db = point_to_segment(vec2_add(b0, vec2_scale(vec2_sub(b1, b0), k)), a0, a1);
        if (da < best)
            best = da;
        if (db < best)
            best = db;
    }
    return best;
}

/* the neighbour pieces: at the standard stance every pair is apart; a pair's margin is the
 * distance between the two legs' lines (joint to foot) less HW_GAIT_LEG_CLEARANCE, as sampling
 * them finds it (where it matters, within 2 cm of the clearance), for lf swept over its region against lm placed over the side of its region that
 * faces lf; lines that cross have the whole clearance against them */
static void test_neighbouring_legs_lines_are_kept_apart(void **state)
{
    static leg_regions_t r;
    const vec2_t ja = leg_mount(0), jb = leg_mount(2);
    vec2_t feet[LEGS], crossing;
    uint8_t leg;
    float x, y, angle, radius;
    int close = 0, apart = 0;
    (void)state;
    leg_regions_build(&r);
    for (leg = 0; leg < LEGS; leg++)
        feet[leg] = leg_neutral(leg);
    assert_true(leg_regions_hold(&r, feet, 0.0f));
    for (angle = leg_mount_yaw(2) - HW_GAIT_COXA_HALF_ANGLE; angle < leg_mount_yaw(2); angle += 0.2f)
        for (radius = HW_GAIT_INNER_RADIUS; radius <= HW_MAX_REACH; radius += 0.025f) {
            vec2_t q = vec2(radius * cosf(angle), radius * sinf(angle));
            assert_true(leg_region_contains(&r, 2, q, 1e-6f));
            feet[2] = q;
            for (x = -0.15f; x <= 0.15f; x += 0.01f)
                for (y = -0.15f; y <= 0.15f; y += 0.01f) {
                    vec2_t p = vec2(x, y);
                    float m, want;
                    if (!leg_region_contains(&r, 0, p, 0.0f))
                        continue;
                    m = leg_pair_margin(0, p, 2, q);
                    want = sampled_distance(ja, vec2_add(ja, p), jb, vec2_add(jb, q)) - HW_GAIT_LEG_CLEARANCE;
                    /* exact within 2 cm of the clearance (beyond it a joint may be the closest: then
                     * the margin is the feet's, more, and positive all the same) */
                    assert_int_equal(m >= 0.0f, want >= 0.0f);
                    if (want < 0.02f)
                        assert_true(fabsf(m - want) < 0.002f);
                    else
                        assert_true(m >= want - 0.002f);
                    if (m < 0.0f)
                        close++;
                    else
                        apart++;
                    feet[0] = p;
                    assert_int_equal(leg_regions_hold(&r, feet, 0.0f),
                                     m >= 0.0f && leg_pair_margin(0, p, 1, leg_neutral(1)) >= 0.0f);
                }
        }
    assert_true(close > 10 && apart > 10); /* the sweep reaches the neighbour's leg */
    /* leg_pair_margin measures from the feet only: no leg's line, its foot anywhere in its own
     * pieces, comes within the clearance of a neighbour's joint */
    for (leg = 0; leg < LEGS; leg++)
        for (x = -0.15f; x <= 0.15f; x += 0.005f)
            for (y = -0.15f; y <= 0.15f; y += 0.005f) {
                uint8_t i;
                if (!leg_region_contains(&r, leg, vec2(x, y), 0.0f))
                    continue;
                for (i = 0; i < r.leg[leg].neighbours; i++) {
                    vec2_t j = leg_mount(leg), other = leg_mount(r.leg[leg].neighbour[i]);
                    assert_true(point_to_segment(other, j, vec2_add(j, vec2(x, y))) > HW_GAIT_LEG_CLEARANCE + 0.02f);
                }
            }
    /* lf's foot put across lm's line (outside lf's own pieces: only its line matters here) */
    crossing = vec2_sub(vec2_add(jb, vec2_scale(leg_neutral(2), 0.5f)), ja);
    crossing = vec2_add(crossing, vec2_scale(vec2_sub(crossing, vec2(0.0f, 0.0f)), 0.3f));
    assert_true(leg_pair_margin(0, crossing, 2, leg_neutral(2)) == -HW_GAIT_LEG_CLEARANCE);
}

/* The obstacle gait's lift (a 5 cm bar and a margin): at the normal ground the knee (tibia at
 * -pi/2) stops every leg short of it at neutral (3.8 cm up for the middle legs, 4.6 cm for the
 * others, 3.2 cm at the region's inner edge); with the body HW_GAIT_OBSTACLE_BODY_RAISE higher the
 * whole region reaches it, from the ground to the top. */
static void test_the_obstacle_lift_is_reachable_over_the_region_with_the_body_raised(void **state)
{
    static leg_regions_t r;
    const float ground = HW_GROUNDED_HEIGHT - HW_GAIT_OBSTACLE_BODY_RAISE;
    uint8_t leg;
    float x, y, h;
    int inside = 0;
    (void)state;
    leg_regions_build(&r);
    for (leg = 0; leg < LEGS; leg++) {
        vec2_t n = leg_neutral(leg);
        foot3_t high = {n.x, n.y, HW_GROUNDED_HEIGHT + HW_GAIT_OBSTACLE_LIFT_HEIGHT};
        joint_angles_t a;
        assert_int_equal(ik_leg(leg, high, &a), IK_JOINT_LIMIT);
        for (x = -0.15f; x <= 0.15f; x += 0.004f)
            for (y = -0.15f; y <= 0.15f; y += 0.004f) {
                if (!leg_region_contains(&r, leg, vec2(x, y), 0.0f))
                    continue;
                inside++;
                for (h = 0.0f; h < HW_GAIT_OBSTACLE_LIFT_HEIGHT; h += 0.0025f) {
                    foot3_t f = {x, y, ground + h};
                    assert_int_equal(ik_leg(leg, f, &a), IK_OK);
                }
                {
                    foot3_t top = {x, y, ground + HW_GAIT_OBSTACLE_LIFT_HEIGHT};
                    assert_int_equal(ik_leg(leg, top, &a), IK_OK);
                }
            }
    }
    assert_true(inside > 1000);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_reachable_target_matches_forward_kinematics),
        cmocka_unit_test(test_unreachable_and_nan_targets_are_refused),
        cmocka_unit_test(test_servo_conversion_is_1023_units_over_300_degrees),
        cmocka_unit_test(test_neutral_stance_gets_the_goals_the_2016_robot_stood_with),
        cmocka_unit_test(test_standup_poses_fit_inside_the_standard_stance),
        cmocka_unit_test(test_whole_region_is_reachable_outside_the_body),
        cmocka_unit_test(test_neighbouring_legs_lines_are_kept_apart),
        cmocka_unit_test(test_the_obstacle_lift_is_reachable_over_the_region_with_the_body_raised),
    };
    return cmocka_run_group_tests_name("motor_ik", tests, NULL, NULL);
}
