/* Gait invariants: over long random command sequences no foot leaves its region (reach,
 * neighbours, body) at any sub-step and every sub-step is reachable; forward commands carry the
 * body forward with the tripods alternating; rotation commands turn it; blocked steps reposition;
 * a step cut short by a stop sets the raised tripod down where it is and the next step starts
 * from there; the obstacle gait is a box step (rise in place, carry at the full lift, lower in
 * place), cut short the same way. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "fmath.h"
#include "gait.h"
#include "ik.h"
#include "swing.h"

static leg_regions_t regions;
static vec2_t feet[LEGS];
static uint8_t last_raised;
static float odo[3];

static int setup(void **state)
{
    uint8_t leg;
    (void)state;
    leg_regions_build(&regions);
    for (leg = 0; leg < LEGS; leg++)
        feet[leg] = leg_neutral(leg);
    last_raised = 1;
    odo[0] = odo[1] = odo[2] = 0.0f;
    return 0;
}

/* every foot inside its own pieces and every neighbour pair's lines apart at this instant */
static void assert_apart(const foot3_t f[LEGS])
{
    vec2_t at[LEGS];
    uint8_t leg;
    for (leg = 0; leg < LEGS; leg++)
        at[leg] = vec2(f[leg].x, f[leg].y);
    assert_true(leg_regions_hold(&regions, at, 1e-5f));
}

/* plans and "executes" one step, checking every sub-step; returns 1 if a step was taken */
static int step(int8_t x, int8_t y, int8_t rot)
{
    step_plan_t p;
    uint8_t k, leg;
    float c = cosf(odo[2]), s = sinf(odo[2]);
    if (!gait_plan_step(&regions, feet, gait_request_from_command(x, y, rot), last_raised, &p)) {
        gait_plan_reposition(feet, gait_tripod_furthest_from_neutral(feet), &p);
    }
    for (k = 0; k < SWING_SUBSTEPS; k++) {
        foot3_t f[LEGS];
        (void)swing_substep(&p, k, f);
        assert_apart(f);
        for (leg = 0; leg < LEGS; leg++) {
            joint_angles_t a;
            assert_true(leg_region_contains(&regions, leg, vec2(f[leg].x, f[leg].y), 1e-5f));
            assert_int_equal(ik_leg(leg, f[leg], &a), IK_OK);
            if (leg_tripod(leg) != p.raised)
                assert_true(f[leg].h == HW_GROUNDED_HEIGHT); /* the pushing tripod stays down */
        }
        if (k == SWING_SUBSTEPS - 1u)
            for (leg = 0; leg < LEGS; leg++)
                assert_true(f[leg].h == HW_GROUNDED_HEIGHT);  /* the step ends on six feet */
    }
    for (leg = 0; leg < LEGS; leg++) {
        /* the grounded feet did not slide: each is where the body motion puts a fixed point */
        if (leg_tripod(leg) != p.raised) {
            vec2_t q = gait_after_motion(vec2_add(p.start[leg], leg_mount(leg)), p.body);
            assert_true(vec2_len(vec2_sub(q, vec2_add(p.target[leg], leg_mount(leg)))) < 1e-5f);
        }
        feet[leg] = p.target[leg];
    }
    odo[0] += c * p.body.x - s * p.body.y;
    odo[1] += s * p.body.x + c * p.body.y;
    odo[2] += p.body.rot;
    last_raised = p.raised;
    return p.fraction > 0.0f;
}

static void test_zero_command_is_no_step(void **state)
{
    step_plan_t p;
    (void)state;
    assert_true(gait_request_is_zero(gait_request_from_command(0, 0, 0)));
    assert_false(gait_plan_step(&regions, feet, gait_request_from_command(0, 0, 0), 0, &p));
}

static void test_forward_walks_forward_with_alternating_tripods(void **state)
{
    int i;
    uint8_t prev = last_raised;
    (void)state;
    for (i = 0; i < 12; i++) {
        assert_true(step(100, 0, 0));
        assert_int_not_equal(last_raised, prev);
        prev = last_raised;
    }
    assert_true(odo[0] > 12 * 0.5f * HW_GAIT_MAX_STEP_TRANSLATION); /* at least half a full step each */
    assert_true(fabsf(odo[1]) < 1e-4f && fabsf(odo[2]) < 1e-4f);
}

static void test_backward_and_sideways_go_their_way(void **state)
{
    int i;
    (void)state;
    for (i = 0; i < 6; i++)
        step(-100, 0, 0);
    assert_true(odo[0] < -0.1f);
    setup(NULL);
    for (i = 0; i < 6; i++)
        step(0, 100, 0);
    assert_true(odo[1] > 0.05f && fabsf(odo[0]) < 1e-4f);
    setup(NULL);
    for (i = 0; i < 6; i++)
        step(0, -100, 0);
    assert_true(odo[1] < -0.05f);
}

static void test_rotation_turns_the_body(void **state)
{
    int i;
    (void)state;
    for (i = 0; i < 6; i++)
        step(0, 0, 100);
    assert_true(odo[2] > 6 * 0.5f * HW_GAIT_MAX_STEP_ROTATION);
    assert_true(fabsf(odo[0]) < 0.01f && fabsf(odo[1]) < 0.01f);
    setup(NULL);
    for (i = 0; i < 6; i++)
        step(0, 0, -40);
    assert_true(odo[2] < -0.3f);
}

static void test_rotation_is_not_scaled_away_with_a_blocked_translation(void **state)
{
    int i;
    (void)state;
    for (i = 0; i < 8; i++)
        step(100, 0, 100);
    assert_true(odo[2] > 0.5f);
    assert_true(odo[0] > 0.05f);
}

/* the next of a fixed sequence of random walk commands, each axis in -100..100 */
static uint32_t random_command(uint32_t seed, int8_t c[3])
{
    int j;
    for (j = 0; j < 3; j++) {
        seed = seed * 1103515245u + 12345u;
        c[j] = (int8_t)((int)((seed >> 16) % 201u) - 100);
    }
    return seed;
}

static void test_random_commands_keep_every_invariant(void **state)
{
    uint32_t seed = 12345u;
    int i, taken = 0;
    (void)state;
    for (i = 0; i < 600; i++) {
        int8_t c[3];
        seed = random_command(seed, c);
        if (i % 7 == 0)
            c[0] = c[1] = 0;  /* pure rotations too */
        taken += step(c[0], c[1], c[2]);
    }
    assert_true(taken > 500);
}

/* Cut the step p after sub-step k (a stop) in the gait: from the sub-step it returns to the end,
 * no foot moves horizontally from where sub-step k left it (so the grounded tripod moves the body
 * no further), the raised feet only come down, every sub-step is in the regions and reachable,
 * the last one has all six down; the plan says what was done. Leaves the global feet where the
 * cut left them. */
static void cut_and_check_in(swing_gait_t gait, step_plan_t *p, uint8_t k)
{
    const step_plan_t whole = *p;
    const uint8_t n = swing_gait_substeps(gait);
    const uint8_t lower = gait == SWING_OBSTACLE ? HW_GAIT_OBSTACLE_LOWER_SUBSTEPS : HW_GAIT_LOWER_SUBSTEPS;
    const float ground = swing_gait_ground(gait);
    foot3_t at_k[LEGS], f[LEGS];
    float c = swing_gait_carried(gait, k), height = ground;
    uint8_t j, leg, resume;
    (void)swing_gait_substep(gait, p, k, at_k);
    resume = swing_gait_cut(gait, p, k);
    if (k >= n - lower) { /* lowering already: nothing changes */
        assert_int_equal(resume, k + 1u);
        assert_memory_equal(p, &whole, sizeof whole);
        for (leg = 0; leg < LEGS; leg++)
            feet[leg] = p->target[leg];
        return;
    }
    assert_true(resume > k && resume < n);
    for (leg = 0; leg < LEGS; leg++)
        if (leg_tripod(leg) == p->raised)
            height = at_k[leg].h;
    for (j = resume; j < n; j++) {
        float h = ground;
        assert_int_equal(swing_gait_substep(gait, p, j, f), PHASE_LOWER);
        assert_apart(f);
        for (leg = 0; leg < LEGS; leg++) {
            joint_angles_t a;
            assert_true(f[leg].x == at_k[leg].x && f[leg].y == at_k[leg].y);
            assert_true(leg_region_contains(&regions, leg, vec2(f[leg].x, f[leg].y), 1e-5f));
            assert_int_equal(ik_leg(leg, f[leg], &a), IK_OK);
            if (leg_tripod(leg) != p->raised)
                assert_true(f[leg].h == ground);
            else
                h = f[leg].h;
        }
        assert_true(h < height); /* every sub-step left brings the raised feet lower */
        height = h;
    }
    assert_true(height == ground);
    assert_true(fabsf(p->body.x - c * whole.body.x) < 1e-6f && fabsf(p->body.y - c * whole.body.y) < 1e-6f);
    assert_true(fabsf(p->body.rot - c * whole.body.rot) < 1e-6f && fabsf(p->fraction - c * whole.fraction) < 1e-6f);
    assert_int_equal(p->raised, whole.raised);
    for (leg = 0; leg < LEGS; leg++) {
        assert_true(p->target[leg].x == at_k[leg].x && p->target[leg].y == at_k[leg].y);
        feet[leg] = p->target[leg];
    }
}

static void cut_and_check(step_plan_t *p, uint8_t k)
{
    cut_and_check_in(SWING_NORMAL, p, k);
}

static void test_a_step_cut_at_any_substep_sets_the_feet_down_in_place(void **state)
{
    uint8_t k;
    (void)state;
    /* the carry's shares go with the last lift sub-step, the carry sub-steps and the first lower
     * one (2 lift and 2 lower sub-steps): the first lift sub-step only rises */
    assert_true(swing_carried(HW_GAIT_LIFT_SUBSTEPS - 2u) == 0.0f);
    assert_true(swing_carried(HW_GAIT_LIFT_SUBSTEPS - 1u) == 1.0f / (float)(HW_GAIT_CARRY_SUBSTEPS + 2u));
    assert_true(swing_carried(HW_GAIT_LIFT_SUBSTEPS + HW_GAIT_CARRY_SUBSTEPS - 1u) < 1.0f);
    assert_true(swing_carried(HW_GAIT_LIFT_SUBSTEPS + HW_GAIT_CARRY_SUBSTEPS) == 1.0f);
    for (k = 0; k < SWING_SUBSTEPS; k++) {
        step_plan_t p;
        setup(NULL);
        assert_true(step(100, 0, 0));
        assert_true(step(100, 0, 0)); /* mid-walk: one tripod behind neutral, one ahead */
        assert_true(gait_plan_step(&regions, feet, gait_request_from_command(100, 0, 0), last_raised, &p));
        cut_and_check(&p, k);
        if (swing_carried(k) > 0.0f)
            last_raised = p.raised;
        /* walking again from where the feet are: step() checks every sub-step */
        assert_true(step(100, 0, 0));
        assert_true(step(100, 0, 0));
        assert_true(odo[0] > 2 * 0.5f * HW_GAIT_MAX_STEP_TRANSLATION);
    }
}

static void test_random_walks_with_random_stops_keep_every_invariant(void **state)
{
    uint32_t seed = 777u;
    int i, taken = 0;
    (void)state;
    for (i = 0; i < 400; i++) {
        int8_t c[3];
        step_plan_t p;
        seed = random_command(seed, c);
        seed = seed * 1103515245u + 12345u;
        if ((seed >> 16) % 3u == 0u) { /* every third step is stopped at a random sub-step */
            uint8_t k = (uint8_t)((seed >> 20) % SWING_SUBSTEPS);
            if (!gait_plan_step(&regions, feet, gait_request_from_command(c[0], c[1], c[2]), last_raised, &p))
                gait_plan_reposition(feet, gait_tripod_furthest_from_neutral(feet), &p);
            cut_and_check(&p, k);
            if (swing_carried(k) > 0.0f)
                last_raised = p.raised;
        } else {
            taken += step(c[0], c[1], c[2]);
        }
    }
    assert_true(taken > 200);
}

/* The obstacle gait's box step, pure: every foot's ground is HW_GAIT_OBSTACLE_BODY_RAISE below the
 * normal one; the raised tripod rises in place (at its start) to HW_GAIT_OBSTACLE_LIFT_HEIGHT
 * above it, is carried at that height only, and comes down in place (where the carry ended, on
 * its target): no raised foot is anywhere else below the full lift. Every sub-step is in the
 * regions and reachable (the knees need the raised body for the lift); where a raised foot goes
 * vertically or turns, swing_gait_vertical holds its servos to their goals. */
static int box_step(int8_t x, int8_t y, int8_t rot)
{
    const swing_gait_t o = SWING_OBSTACLE;
    const float ground = HW_GROUNDED_HEIGHT - HW_GAIT_OBSTACLE_BODY_RAISE;
    const float top = ground + HW_GAIT_OBSTACLE_LIFT_HEIGHT;
    const uint8_t n = swing_gait_substeps(o), lift = HW_GAIT_OBSTACLE_LIFT_SUBSTEPS;
    float last = ground;
    step_plan_t p;
    foot3_t end[LEGS];
    uint8_t k, leg;
    assert_int_equal(n, HW_GAIT_OBSTACLE_LIFT_SUBSTEPS + HW_GAIT_CARRY_SUBSTEPS + HW_GAIT_OBSTACLE_LOWER_SUBSTEPS);
    assert_true(swing_gait_ground(o) == ground);
    if (!gait_plan_step(&regions, feet, gait_request_from_command(x, y, rot), last_raised, &p))
        gait_plan_reposition(feet, gait_tripod_furthest_from_neutral(feet), &p);
    (void)swing_gait_substep(o, &p, lift + HW_GAIT_CARRY_SUBSTEPS - 1u, end); /* the carry's end */
    for (leg = 0; leg < LEGS; leg++)
        assert_true(vec2_len(vec2_sub(vec2(end[leg].x, end[leg].y), p.target[leg])) < 1e-6f);
    for (k = 0; k < n; k++) {
        foot3_t f[LEGS];
        swing_phase_t phase = swing_gait_substep(o, &p, k, f);
        float h = ground;
        assert_int_equal(phase, k < lift ? PHASE_LIFT : (k < lift + HW_GAIT_CARRY_SUBSTEPS ? PHASE_CARRY : PHASE_LOWER));
        assert_int_equal(swing_gait_vertical(o, k), phase != PHASE_CARRY || k + 1u == lift + HW_GAIT_CARRY_SUBSTEPS);
        assert_false(swing_gait_vertical(SWING_NORMAL, k % SWING_SUBSTEPS));
        assert_apart(f);
        for (leg = 0; leg < LEGS; leg++) {
            joint_angles_t a;
            vec2_t q = vec2(f[leg].x, f[leg].y);
            assert_true(leg_region_contains(&regions, leg, q, 1e-5f));
            assert_int_equal(ik_leg(leg, f[leg], &a), IK_OK);
            if (leg_tripod(leg) != p.raised) {
                assert_true(f[leg].h == ground);
                continue;
            }
            h = f[leg].h;
            if (phase == PHASE_LIFT)
                assert_true(q.x == p.start[leg].x && q.y == p.start[leg].y);
            else if (phase == PHASE_LOWER)
                assert_true(q.x == end[leg].x && q.y == end[leg].y);
            else
                assert_true(h == top);
            if (h < top)
                assert_true((q.x == p.start[leg].x && q.y == p.start[leg].y) || (q.x == end[leg].x && q.y == end[leg].y));
        }
        if (phase == PHASE_LIFT)
            assert_true(h > last && (k + 1u < lift || h == top)); /* rising, to the full lift */
        else if (phase == PHASE_LOWER)
            assert_true(h < last);
        last = h;
    }
    assert_true(last == ground); /* the step ends on six feet */
    assert_true(swing_gait_carried(o, lift - 1u) == 0.0f && swing_gait_carried(o, lift) > 0.0f);
    assert_true(swing_gait_carried(o, lift + HW_GAIT_CARRY_SUBSTEPS - 2u) < 1.0f);
    assert_true(swing_gait_carried(o, lift + HW_GAIT_CARRY_SUBSTEPS - 1u) == 1.0f);
    for (leg = 0; leg < LEGS; leg++)
        feet[leg] = p.target[leg];
    last_raised = p.raised;
    return p.fraction > 0.0f;
}

static void test_the_obstacle_gait_is_a_box_step_over_the_bar(void **state)
{
    uint32_t seed = 4242u;
    int i, taken = 0;
    (void)state;
    /* at least the 5 cm bar and a margin, and what the joints reach over the regions at the
     * raised ground (test_motor_ik) */
    assert_true(HW_GAIT_OBSTACLE_LIFT_HEIGHT >= 0.05f + 0.02f - 1e-6f);
    for (i = 0; i < 300; i++) {
        int8_t c[3];
        seed = random_command(seed, c);
        if (i % 5 == 0)
            c[1] = c[2] = 0; /* straight ahead, as over a bar */
        taken += box_step(c[0], c[1], c[2]);
    }
    assert_true(taken > 250);
}

static void test_an_obstacle_step_cut_at_any_substep_comes_down_in_place(void **state)
{
    const uint8_t n = swing_gait_substeps(SWING_OBSTACLE);
    uint8_t k;
    (void)state;
    for (k = 0; k < n; k++) {
        step_plan_t p;
        setup(NULL);
        assert_true(box_step(100, 0, 0));
        assert_true(box_step(100, 0, 0));
        assert_true(gait_plan_step(&regions, feet, gait_request_from_command(100, 0, 0), last_raised, &p));
        cut_and_check_in(SWING_OBSTACLE, &p, k);
        if (swing_gait_carried(SWING_OBSTACLE, k) > 0.0f)
            last_raised = p.raised;
        assert_true(box_step(100, 0, 0));
    }
}

/* The reference the planner must agree with: each scale found by a bisection of 10 halvings
 * (the largest k = j / 1024 whose motion is allowed with k + 1/1024 not), the feet placed with
 * vec2_rotate_cs and tested with leg_region_own on each foot's path and leg_regions_pairs at the
 * end, as the planner did before it probed. */
static uint8_t ref_targets(const vec2_t at[LEGS], uint8_t raised, body_motion_t m, vec2_t out[LEGS])
{
    float c, s, ch, sh, margin[LEGS][REGION_MARGINS];
    uint8_t leg, ok = 1;
    fm_sincos(m.rot, &s, &c);
    fm_sincos(0.5f * m.rot, &sh, &ch);
    for (leg = 0; leg < LEGS; leg++) {
        vec2_t mount = leg_mount(leg), q;
        if (leg_tripod(leg) == raised)
            q = vec2_add(vec2_rotate_cs(vec2_add(leg_neutral(leg), mount), ch, sh), vec2(0.5f * m.x, 0.5f * m.y));
        else
            q = vec2_rotate_cs(vec2_sub(vec2_add(at[leg], mount), vec2(m.x, m.y)), c, -s);
        out[leg] = vec2_sub(q, mount);
        if (!leg_region_own(&regions, leg, at[leg], out[leg], margin[leg]))
            ok = 0;
    }
    if (!leg_regions_pairs(&regions, out, margin, 0, HW_GAIT_NEIGHBOUR_COUNT))
        ok = 0;
    return ok;
}

static body_motion_t ref_motion(float x, float y, float rot)
{
    body_motion_t m;
    m.x = x;
    m.y = y;
    m.rot = rot;
    return m;
}

static float ref_scale(const vec2_t at[LEGS], uint8_t raised, body_motion_t m)
{
    vec2_t t[LEGS];
    float lo = 0.0f, hi = 1.0f;
    int i;
    if (ref_targets(at, raised, m, t))
        return 1.0f;
    if (!ref_targets(at, raised, ref_motion(0.0f, 0.0f, 0.0f), t))
        return -1.0f;
    for (i = 0; i < 10; i++) {
        float mid = 0.5f * (lo + hi);
        if (ref_targets(at, raised, ref_motion(m.x * mid, m.y * mid, m.rot * mid), t))
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

static float ref_progress(body_motion_t m)
{
    return sqrtf(m.x * m.x + m.y * m.y) + HW_GAIT_ROTATION_LEVER * fabsf(m.rot);
}

static uint8_t ref_plan(const vec2_t at[LEGS], body_motion_t req, uint8_t last, step_plan_t *out)
{
    body_motion_t got[2];
    uint8_t ok[2], t, pick;
    float want = ref_progress(req), p0, p1;
    if (want <= 0.0f)
        return 0;
    for (t = 0; t < 2; t++) {
        float km = ref_scale(at, t, ref_motion(req.x, req.y, 0.0f)), k;
        body_motion_t both = ref_motion(req.x * km, req.y * km, req.rot);
        ok[t] = 0;
        if (km < 0.0f)
            continue;
        k = ref_scale(at, t, both);
        if (k < 0.0f)
            continue;
        got[t] = ref_motion(both.x * k, both.y * k, both.rot * k);
        ok[t] = 1;
    }
    p0 = ok[0] ? ref_progress(got[0]) : -1.0f;
    p1 = ok[1] ? ref_progress(got[1]) : -1.0f;
    pick = (uint8_t)(last ? 0u : 1u);
    if (pick == 0 && p1 > p0 * 1.01f && p1 > 0.0f)
        pick = 1;
    else if (pick == 1 && p0 > p1 * 1.01f && p0 > 0.0f)
        pick = 0;
    if (!ok[pick] || ref_progress(got[pick]) < HW_GAIT_MIN_STEP_FRACTION * want)
        return 0;
    out->raised = pick;
    out->body = got[pick];
    (void)ref_targets(at, pick, got[pick], out->target);
    return 1;
}

/* over random walks with random stops (feet anywhere a walk leaves them), the planner's probes
 * give the bisection's plans to the bit, a quarter of a probe per gait_planner_poll, in a bounded
 * number of polls (the bisection took 48 probes) */
static void test_the_probed_planner_gives_the_bisections_plans(void **state)
{
    static gait_planner_t pl;
    uint32_t seed = 4242u, polls = 0, most = 0;
    int i, planned = 0;
    (void)state;
    for (i = 0; i < 500; i++) {
        int8_t c[3];
        step_plan_t p, r;
        uint8_t got, want, leg;
        uint32_t n = 0;
        body_motion_t req;
        seed = random_command(seed, c);
        if (i % 5 == 0)
            c[0] = c[1] = 0;
        if (i % 7 == 0)
            c[2] = 0;
        req = gait_request_from_command(c[0], c[1], c[2]);
        gait_planner_begin(&pl, &regions, feet, req, last_raised);
        while ((got = gait_planner_poll(&pl)) == GAIT_PLANNING)
            n++;
        polls += n;
        if (n > most)
            most = n;
        want = ref_plan(feet, req, last_raised, &r);
        assert_int_equal(got, want);
        assert_int_equal(gait_plan_step(&regions, feet, req, last_raised, &p), want);
        if (got) {
            planned++;
            assert_int_equal(pl.plan.raised, r.raised);
            assert_true(pl.plan.body.x == r.body.x && pl.plan.body.y == r.body.y && pl.plan.body.rot == r.body.rot);
            for (leg = 0; leg < LEGS; leg++)
                assert_true(pl.plan.target[leg].x == r.target[leg].x && pl.plan.target[leg].y == r.target[leg].y);
            assert_int_equal(p.raised, r.raised);
            assert_true(p.body.x == r.body.x && p.body.y == r.body.y && p.body.rot == r.body.rot);
            assert_true(p.fraction == pl.plan.fraction);
        }
        seed = seed * 1103515245u + 12345u;
        if ((seed >> 16) % 4u == 0u) {
            if (!got)
                gait_plan_reposition(feet, gait_tripod_furthest_from_neutral(feet), &p);
            cut_and_check(&p, (uint8_t)((seed >> 20) % SWING_SUBSTEPS));
            last_raised = p.raised;
        } else {
            (void)step(c[0], c[1], c[2]);
        }
    }
    assert_true(planned > 300);
    assert_true(most <= 4u * 2u * 2u * 26u); /* four polls a probe (gait.h), two tripods, two searches */
    print_message("planner: %d commands, %.1f polls a plan on average, %u at most\n", i,
                  (double)polls / (double)i, (unsigned)most);
}

static void test_reposition_brings_one_tripod_to_neutral(void **state)
{
    step_plan_t p;
    uint8_t leg;
    (void)state;
    step(100, 0, 0);
    step(100, 0, 0);
    assert_false(gait_tripod_at_neutral(feet, 0, 0.001f));
    gait_plan_reposition(feet, 0, &p);
    for (leg = 0; leg < LEGS; leg++) {
        if (leg_tripod(leg) == 0)
            assert_true(vec2_len(vec2_sub(p.target[leg], leg_neutral(leg))) < 1e-6f);
        else
            assert_true(vec2_len(vec2_sub(p.target[leg], feet[leg])) < 1e-6f);
    }
    assert_true(p.body.x == 0.0f && p.body.y == 0.0f && p.body.rot == 0.0f);
}

static void test_command_bytes_map_to_the_requested_motion(void **state)
{
    body_motion_t m = gait_request_from_command(100, 100, -50);
    (void)state;
    /* (x, y) clipped to the unit disk, rotation scaled on its own */
    assert_true(fabsf(sqrtf(m.x * m.x + m.y * m.y) - HW_GAIT_MAX_STEP_TRANSLATION) < 1e-6f);
    assert_true(fabsf(m.rot + 0.5f * HW_GAIT_MAX_STEP_ROTATION) < 1e-6f);
    m = gait_request_from_command(30, 0, 0);
    assert_true(fabsf(m.x - 0.3f * HW_GAIT_MAX_STEP_TRANSLATION) < 1e-6f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_zero_command_is_no_step, setup),
        cmocka_unit_test_setup(test_forward_walks_forward_with_alternating_tripods, setup),
        cmocka_unit_test_setup(test_backward_and_sideways_go_their_way, setup),
        cmocka_unit_test_setup(test_rotation_turns_the_body, setup),
        cmocka_unit_test_setup(test_rotation_is_not_scaled_away_with_a_blocked_translation, setup),
        cmocka_unit_test_setup(test_random_commands_keep_every_invariant, setup),
        cmocka_unit_test_setup(test_a_step_cut_at_any_substep_sets_the_feet_down_in_place, setup),
        cmocka_unit_test_setup(test_random_walks_with_random_stops_keep_every_invariant, setup),
        cmocka_unit_test_setup(test_the_obstacle_gait_is_a_box_step_over_the_bar, setup),
        cmocka_unit_test_setup(test_an_obstacle_step_cut_at_any_substep_comes_down_in_place, setup),
        cmocka_unit_test_setup(test_the_probed_planner_gives_the_bisections_plans, setup),
        cmocka_unit_test_setup(test_reposition_brings_one_tripod_to_neutral, setup),
        cmocka_unit_test_setup(test_command_bytes_map_to_the_requested_motion, setup),
    };
    return cmocka_run_group_tests_name("motor_gait", tests, NULL, NULL);
}
