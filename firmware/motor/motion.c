#include "motion.h"
#include "ax12_units.h"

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
    m->preparing = m->solved = 0;
    m->next_on = 0;
    m->ik.valid = 0;
    m->ik.ahead_for = 0xFF;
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

/* With the obstacle gait a swinging foot goes as high as its joints allow, up to the obstacle
 * lift: a search between the normal swing height (always reachable) and the obstacle height.
 * Phases of a leg, one IK call each: 0 the foot as planned, 1 the full obstacle height, 2 the
 * search's LIFT_SEARCH halvings, 3 the height found. */
static void ik_begin(motion_ik_t *k, const foot3_t feet[LEGS], uint8_t lift)
{
    uint8_t leg;
    for (leg = 0; leg < LEGS; leg++)
        k->in[leg] = feet[leg];
    k->lift = lift;
    k->leg = k->phase = k->job_on = 0;
    k->valid = 1;
}

static uint8_t ik_done(const motion_ik_t *k)
{
    return (uint8_t)(k->leg >= LEGS);
}

static void ik_leg_done(motion_ik_t *k, ik_result_t r)
{
    k->result[k->leg] = (uint8_t)r;
    if (r == IK_OK) {
        ax12_leg_goals(k->leg, &k->a, k->goal[k->leg]);
        k->out[k->leg] = k->t;
    }
    k->leg++;
    k->phase = 0;
}

/* a third of the IK of foot f for the leg under way (f is taken when it starts); 1 when done */
static uint8_t ik_part(motion_ik_t *k, foot3_t f, ik_result_t *r)
{
    if (!k->job_on) {
        ik_job_begin(&k->job, k->leg, f);
        k->job_on = 1;
    }
    if (!ik_job_step(&k->job, r, &k->a))
        return 0;
    k->job_on = 0;
    return 1;
}

static uint8_t same_foot(foot3_t a, foot3_t b)
{
    return (uint8_t)(a.x == b.x && a.y == b.y && a.h == b.h);
}

/* a third of an IK call */
static void ik_work(motion_t *m)
{
    motion_ik_t *k = &m->ik;
    uint8_t leg, j;
    foot3_t f;
    ik_result_t r;
    /* feet where they are commanded to already: the IK of that foot gave the goals they have */
    while (k->leg < LEGS && k->phase == 0 && !k->job_on && ((m->solved >> k->leg) & 1u) &&
           same_foot(k->in[k->leg], m->feet[k->leg]) && !(k->lift && k->in[k->leg].h > HW_GROUNDED_HEIGHT)) {
        leg = k->leg;
        for (j = 0; j < 3; j++)
            k->goal[leg][j] = m->servos->goal[leg_servo_ids[leg][j] - 1u];
        k->result[leg] = (uint8_t)IK_OK;
        k->out[leg] = k->in[leg];
        k->leg++;
    }
    if (k->leg >= LEGS)
        return;
    leg = k->leg;
    f = k->in[leg];
    switch (k->phase) {
    case 0:
        if (!ik_part(k, f, &r))
            return;
        k->t = f;
        if (r != IK_OK || !k->lift || !(f.h > HW_GROUNDED_HEIGHT)) {
            ik_leg_done(k, r);
            return;
        }
        k->lo = f.h;
        k->hi = HW_GROUNDED_HEIGHT + (f.h - HW_GROUNDED_HEIGHT) / HW_GAIT_SWING_LIFT_HEIGHT * HW_GAIT_OBSTACLE_LIFT_HEIGHT;
        k->phase = 1;
        return;
    case 1:
        k->t.h = k->hi;
        if (!ik_part(k, k->t, &r))
            return;
        if (r == IK_OK) {
            ik_leg_done(k, IK_OK);
            return;
        }
        k->iter = 0;
        k->phase = 2;
        return;
    case 2:
        if (!k->job_on)
            k->t.h = 0.5f * (k->lo + k->hi);
        if (!ik_part(k, k->t, &r))
            return;
        if (r == IK_OK)
            k->lo = k->t.h;
        else
            k->hi = k->t.h;
        if (++k->iter >= LIFT_SEARCH)
            k->phase = 3;
        return;
    default:
        k->t.h = k->lo;
        if (!ik_part(k, k->t, &r))
            return;
        ik_leg_done(k, IK_OK);
        return;
    }
}

/* 1 when k was begun for these feet and this lift */
static uint8_t ik_matches(const motion_ik_t *k, const foot3_t feet[LEGS], uint8_t lift)
{
    uint8_t leg;
    if (!k->valid || k->lift != lift)
        return 0;
    for (leg = 0; leg < LEGS; leg++)
        if (!(k->in[leg].x == feet[leg].x && k->in[leg].y == feet[leg].y && k->in[leg].h == feet[leg].h))
            return 0;
    return 1;
}

/* the solved goals to the servos; a foot the IK refused keeps its goals and is reported */
static void ik_apply(motion_t *m)
{
    const motion_ik_t *k = &m->ik;
    uint8_t leg, j;
    for (leg = 0; leg < LEGS; leg++) {
        ik_result_t r = (ik_result_t)k->result[leg];
        if (r != IK_OK) {
            if (m->ik_failures != 0xFFFFu)
                m->ik_failures++;
            report_ik(m->log, leg, r);
            continue;
        }
        for (j = 0; j < 3; j++)
            m->servos->goal[leg_servo_ids[leg][j] - 1u] = k->goal[leg][j];
        m->feet[leg] = k->out[leg];
        m->solved = (uint8_t)(m->solved | (1u << leg));
    }
}

static uint8_t lift_on(const motion_t *m)
{
    return (uint8_t)(m->obstacle && m->kind == MOVE_STEP);
}

void motion_expect_next(motion_t *m, const step_plan_t *plan)
{
    m->next = *plan;
    m->next_on = 1;
}

/* while the servos are busy with a step's sub-step: the next sub-step's goals, a leg at a time
 * (after the last one, the first of the step expected next) */
static void solve_ahead(motion_t *m)
{
    uint8_t next = (uint8_t)(m->substep + 1u);
    if (m->kind != MOVE_STEP || m->sweeping == 2 || m->stop || next > SWING_SUBSTEPS ||
        (next == SWING_SUBSTEPS && (!m->next_on || m->cut)))
        return;
    if (m->ik.ahead_for != next) {
        foot3_t feet[LEGS];
        if (next < SWING_SUBSTEPS)
            (void)swing_substep(&m->plan, next, feet);
        else
            (void)swing_substep(&m->next, 0, feet);
        ik_begin(&m->ik, feet, lift_on(m));
        m->ik.ahead_for = next;
        return; /* the feet are this loop's work */
    }
    if (!ik_done(&m->ik))
        ik_work(m);
}

static uint16_t phase_threshold(swing_phase_t p)
{
    switch (p) {
    case PHASE_LIFT: return HW_THRESHOLD_LIFT;
    case PHASE_CARRY: return HW_THRESHOLD_CARRY;
    default: return HW_THRESHOLD_LOWER;
    }
}

/* 1 when the sub-step's goals are with the servos' goals (solved ahead, or a leg per call now) */
static uint8_t prepare_substep(motion_t *m, uint32_t now_ms)
{
    if (!m->preparing) {
        foot3_t feet[LEGS];
        uint8_t leg;
        if (m->kind == MOVE_STEP) {
            m->threshold = phase_threshold(swing_substep(&m->plan, m->substep, feet));
        } else {
            m->threshold = HW_THRESHOLD_POSE;
            for (leg = 0; leg < LEGS; leg++)
                feet[leg] = m->pose[leg];
        }
        if (!ik_matches(&m->ik, feet, lift_on(m)))
            ik_begin(&m->ik, feet, lift_on(m));
        m->ik.ahead_for = 0xFF;
        m->preparing = 1;
        if (!ik_done(&m->ik))
            return 0; /* the feet are this loop's work */
    }
    if (!ik_done(&m->ik)) {
        ik_work(m);
        if (!ik_done(&m->ik))
            return 0;
    }
    m->preparing = 0;
    m->ik.valid = 0;
    ik_apply(m);
    m->sweeping = 0;
    m->substep_from_ms = now_ms;
    return 1;
}

void motion_start_pose(motion_t *m, const foot3_t pose[LEGS])
{
    uint8_t leg;
    for (leg = 0; leg < LEGS; leg++)
        m->pose[leg] = pose[leg];
    m->kind = MOVE_POSE;
    m->substep = 0;
    m->preparing = 0;
    m->timeout_ms = HW_THRESHOLD_POSE_TIMEOUT_MS;
    m->sweeping = 2; /* 2: goals not yet computed */
}

void motion_start_step(motion_t *m, const step_plan_t *plan)
{
    m->plan = *plan;
    m->next_on = 0;
    m->kind = MOVE_STEP;
    m->substep = 0;
    m->preparing = 0;
    m->ik.ahead_for = 0xFF;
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
    m->preparing = 0;
    m->ik.ahead_for = 0xFF;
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
    if (!servos_poll(s, now_us, now_ms)) {
        solve_ahead(m);
        return 0;
    }
    if (m->speed_dirty) { /* between sub-steps, or at once when standing */
        m->speed_dirty = 0;
        (void)servos_start(s, JOB_SPEED);
        return 0;
    }
    if (m->kind == MOVE_NONE)
        return 1;
    if (m->sweeping == 2) {
        if (prepare_substep(m, now_ms))
            (void)servos_start(s, JOB_GOALS);
        return 0;
    }
    if (!m->sweeping) {
        m->sweeping = 1;
        (void)servos_start(s, JOB_SWEEP);
        return 0;
    }
    /* a sweep has finished. Within a sub-step the goals stand still and a servo closes on its
     * goal, so one found within the threshold stays there: the sweeps after the sub-step's first
     * (which reads all 18) read only the servos still short of it, and the sub-step ends within
     * a READ (about 0.25 ms at 1 Mbaud) of its last servo arriving, not of a whole sweep (4.5 ms) */
    if (!servos_within(s, m->threshold)) {
        if ((uint32_t)(now_ms - m->substep_from_ms) < m->timeout_ms) {
            (void)servos_start_sweep_of(s, servos_short_of(s, m->threshold));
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
