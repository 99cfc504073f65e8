#include "motion.h"
#include "ax12_units.h"
#include "ik.h"

#define LIFT_SEARCH 6u

static const char *const leg_names[LEGS] = {"LF", "RF", "LM", "RM", "LB", "RB"};

void motion_init(motion_t *m, servos_t *servos, debug_log_t *log)
{
    uint8_t leg;
    m->servos = servos;
    m->log = log;
    m->kind = MOVE_NONE;
    m->substep = m->sweeping = m->speed_dirty = m->obstacle = 0;
    m->stop = m->cut = 0;
    m->carried = 0.0f;
    m->threshold = HW_THRESHOLD_POSE;
    m->substep_from_ms = 0;
    m->timeout_ms = HW_THRESHOLD_SUBSTEP_TIMEOUT_MS;
    m->ik_failures = m->substep_timeouts = 0;
    for (leg = 0; leg < LEGS; leg++) {
        m->feet[leg].x = leg_neutral(leg).x;
        m->feet[leg].y = leg_neutral(leg).y;
        m->feet[leg].h = HW_GROUNDED_HEIGHT;
    }
}

uint8_t motion_idle(const motion_t *m)
{
    return (uint8_t)(m->kind == MOVE_NONE);
}

void motion_request_speed(motion_t *m)
{
    m->speed_dirty = 1;
}

void motion_feet2(const motion_t *m, vec2_t out[LEGS])
{
    uint8_t leg;
    for (leg = 0; leg < LEGS; leg++)
        out[leg] = vec2(m->feet[leg].x, m->feet[leg].y);
}

/* With the obstacle gait a swinging foot goes as high as its joints allow, up to the obstacle
 * lift: search between the normal swing height (always reachable) and the obstacle height. */
static foot3_t obstacle_lift(uint8_t leg, foot3_t f, joint_angles_t *a)
{
    float lifted = f.h - HW_GROUNDED_HEIGHT, share = lifted / HW_GAIT_SWING_LIFT_HEIGHT;
    float lo = f.h, hi = HW_GROUNDED_HEIGHT + share * HW_GAIT_OBSTACLE_LIFT_HEIGHT;
    foot3_t t = f;
    uint8_t i;
    t.h = hi;
    if (ik_leg(leg, t, a) == IK_OK)
        return t;
    for (i = 0; i < LIFT_SEARCH; i++) {
        t.h = 0.5f * (lo + hi);
        if (ik_leg(leg, t, a) == IK_OK)
            lo = t.h;
        else
            hi = t.h;
    }
    t.h = lo;
    (void)ik_leg(leg, t, a);
    return t;
}

static void report_ik(debug_log_t *log, uint8_t leg, ik_result_t r)
{
    char text[DEBUG_LOG_TEXT + 1];
    const char *why = ik_result_name(r);
    uint8_t n = 0;
    text[n++] = 'i';
    text[n++] = 'k';
    text[n++] = ' ';
    text[n++] = leg_names[leg][0];
    text[n++] = leg_names[leg][1];
    text[n++] = ' ';
    while (*why && n < DEBUG_LOG_TEXT)
        text[n++] = *why++;
    text[n] = '\0';
    debug_log_push(log, text);
}

static void set_goals(motion_t *m, const foot3_t feet[LEGS])
{
    uint8_t leg, j;
    for (leg = 0; leg < LEGS; leg++) {
        joint_angles_t a;
        uint16_t g[3];
        foot3_t f = feet[leg];
        ik_result_t r = ik_leg(leg, f, &a);
        if (r == IK_OK && m->obstacle && m->kind == MOVE_STEP && f.h > HW_GROUNDED_HEIGHT)
            f = obstacle_lift(leg, f, &a);
        if (r != IK_OK) {
            if (m->ik_failures != 0xFFFFu)
                m->ik_failures++;
            report_ik(m->log, leg, r);
            continue;
        }
        ax12_leg_goals(leg, &a, g);
        for (j = 0; j < 3; j++)
            m->servos->goal[leg_servo_ids[leg][j] - 1u] = g[j];
        m->feet[leg] = f;
    }
}

static uint16_t phase_threshold(swing_phase_t p)
{
    switch (p) {
    case PHASE_LIFT: return HW_THRESHOLD_LIFT;
    case PHASE_CARRY: return HW_THRESHOLD_CARRY;
    default: return HW_THRESHOLD_LOWER;
    }
}

static void begin_substep(motion_t *m, uint32_t now_ms)
{
    foot3_t feet[LEGS];
    if (m->kind == MOVE_STEP) {
        m->threshold = phase_threshold(swing_substep(&m->plan, m->substep, feet));
        set_goals(m, feet);
    } else {
        m->threshold = HW_THRESHOLD_POSE;
        set_goals(m, m->pose);
    }
    m->sweeping = 0;
    m->substep_from_ms = now_ms;
}

void motion_start_pose(motion_t *m, const foot3_t pose[LEGS])
{
    uint8_t leg;
    for (leg = 0; leg < LEGS; leg++)
        m->pose[leg] = pose[leg];
    m->kind = MOVE_POSE;
    m->substep = 0;
    m->timeout_ms = HW_THRESHOLD_POSE_TIMEOUT_MS;
    m->sweeping = 2; /* 2: goals not yet computed */
}

void motion_start_step(motion_t *m, const step_plan_t *plan)
{
    m->plan = *plan;
    m->kind = MOVE_STEP;
    m->substep = 0;
    m->timeout_ms = HW_THRESHOLD_SUBSTEP_TIMEOUT_MS;
    m->sweeping = 2;
    m->stop = m->cut = 0;
    m->carried = 1.0f;
}

static void cut_after(motion_t *m, uint8_t k)
{
    m->stop = 0;
    m->cut = 1;
    m->carried = swing_carried(k);
    m->substep = swing_cut(&m->plan, k);
}

void motion_stop(motion_t *m)
{
    uint8_t leg;
    if (m->kind != MOVE_STEP || m->cut)
        return;
    if (m->sweeping != 2) { /* a sub-step under way: at its end */
        m->stop = 1;
        return;
    }
    if (m->substep > 0) { /* between two sub-steps: at once, after the one done */
        cut_after(m, (uint8_t)(m->substep - 1u));
        if (m->substep >= SWING_SUBSTEPS)
            m->kind = MOVE_NONE;
        return;
    }
    /* nothing sent yet: the step is dropped, the feet are where they were */
    for (leg = 0; leg < LEGS; leg++)
        m->plan.target[leg] = m->plan.start[leg];
    m->plan.body.x = m->plan.body.y = m->plan.body.rot = 0.0f;
    m->plan.fraction = 0.0f;
    m->kind = MOVE_NONE;
    m->cut = 1;
    m->carried = 0.0f;
}

static uint8_t substeps(const motion_t *m)
{
    return m->kind == MOVE_STEP ? SWING_SUBSTEPS : 1u;
}

uint8_t motion_poll(motion_t *m, uint32_t now_us, uint32_t now_ms)
{
    servos_t *s = m->servos;
    if (!servos_poll(s, now_us, now_ms))
        return 0;
    if (m->speed_dirty) { /* between sub-steps, or at once when standing */
        m->speed_dirty = 0;
        (void)servos_start(s, JOB_SPEED);
        return 0;
    }
    if (m->kind == MOVE_NONE)
        return 1;
    if (m->sweeping == 2) {
        begin_substep(m, now_ms);
        (void)servos_start(s, JOB_GOALS);
        return 0;
    }
    if (!m->sweeping) {
        m->sweeping = 1;
        (void)servos_start(s, JOB_SWEEP);
        return 0;
    }
    /* a sweep has finished */
    if (!servos_within(s, m->threshold)) {
        if ((uint32_t)(now_ms - m->substep_from_ms) < m->timeout_ms) {
            (void)servos_start(s, JOB_SWEEP);
            return 0;
        }
        if (m->substep_timeouts != 0xFFFFu)
            m->substep_timeouts++;
        debug_log_push_number(m->log, "substep timeout ", m->substep);
    }
    if (m->stop)
        cut_after(m, m->substep);
    else
        m->substep++;
    if (m->substep >= substeps(m)) {
        m->kind = MOVE_NONE;
        return 1;
    }
    m->sweeping = 2;
    return 0;
}
