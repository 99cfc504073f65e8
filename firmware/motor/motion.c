#include <string.h>

#include "motion.h"
#include "ax12_units.h"

static const char *const leg_names[LEGS] = {"LF", "RF", "LM", "RM", "LB", "RB"};

void motion_init(motion_t *m, servos_t *servos, debug_log_t *log)
{
    uint8_t leg;
    m->servos = servos;
    m->log = log;
    m->kind = MOVE_NONE;
    m->substep = m->sweeping = m->speed_dirty = m->obstacle = m->spread = 0;
    m->gait = SWING_NORMAL;
    m->stop = m->cut = 0;
    m->preparing = m->solved = 0;
    m->next_on = 0;
    m->ik.valid = 0;
    m->ik.ahead_for = 0xFF;
    m->carried = 0.0f;
    m->threshold = HW_THRESHOLD_POSE;
    m->corner = 0;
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

static void ik_begin(motion_ik_t *k, const foot3_t feet[LEGS])
{
    uint8_t leg;
    for (leg = 0; leg < LEGS; leg++)
        k->in[leg] = feet[leg];
    k->leg = k->job_on = 0;
    k->valid = 1;
}

static uint8_t ik_done(const motion_ik_t *k)
{
    return (uint8_t)(k->leg >= LEGS);
}

static void ik_leg_done(motion_ik_t *k, ik_result_t r)
{
    k->result[k->leg] = (uint8_t)r;
    if (r == IK_OK)
        ax12_leg_goals(k->leg, &k->a, k->goal[k->leg]);
    k->leg++;
}

/* a third of the IK of the foot of the leg under way; 1 when done */
static uint8_t ik_part(motion_ik_t *k, ik_result_t *r)
{
    if (!k->job_on) {
        ik_job_begin(&k->job, k->leg, k->in[k->leg]);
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
    ik_result_t r;
    /* feet where they are commanded to already: the IK of that foot gave the goals they have */
    while (k->leg < LEGS && !k->job_on && ((m->solved >> k->leg) & 1u) && same_foot(k->in[k->leg], m->feet[k->leg])) {
        leg = k->leg;
        for (j = 0; j < 3; j++)
            k->goal[leg][j] = m->servos->goal[leg_servo_ids[leg][j] - 1u];
        k->result[leg] = (uint8_t)IK_OK;
        k->leg++;
    }
    if (k->leg >= LEGS)
        return;
    if (ik_part(k, &r))
        ik_leg_done(k, r);
}

/* 1 when k was begun for these feet */
static uint8_t ik_matches(const motion_ik_t *k, const foot3_t feet[LEGS])
{
    uint8_t leg;
    if (!k->valid)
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
        m->feet[leg] = k->in[leg];
        m->solved = (uint8_t)(m->solved | (1u << leg));
    }
}

static swing_gait_t gait_asked(const motion_t *m)
{
    return m->obstacle ? SWING_OBSTACLE : SWING_NORMAL;
}

static uint8_t substeps(const motion_t *m)
{
    return m->kind == MOVE_STEP ? swing_gait_substeps((swing_gait_t)m->gait) : 1u;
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
    uint8_t next = (uint8_t)(m->substep + 1u), n = substeps(m);
    if (m->kind != MOVE_STEP || m->sweeping == 2 || m->stop || next > n || (next == n && (!m->next_on || m->cut)))
        return;
    if (m->ik.ahead_for != next) {
        foot3_t feet[LEGS];
        if (next < n)
            (void)swing_gait_substep((swing_gait_t)m->gait, &m->plan, next, feet);
        else /* in the gait the next step will take if it is asked for until then */
            (void)swing_gait_substep(gait_asked(m), &m->next, 0, feet);
        ik_begin(&m->ik, feet);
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

/* the servos of a tripod's legs (bit i: ID i+1) */
static uint32_t tripod_servos(uint8_t tripod)
{
    uint32_t mask = 0;
    uint8_t i, j;
    for (i = 0; i < TRIPOD_LEGS; i++)
        for (j = 0; j < 3; j++)
            mask |= 1ul << (leg_servo_ids[tripod_legs[tripod][i]][j] - 1u);
    return mask;
}

/* the servos that stand short of the sub-step's end: every servo by the phase's threshold, and
 * where the obstacle gait's raised feet go vertically or turn (swing_gait_vertical) the raised
 * tripod's by HW_GAIT_OBSTACLE_CORNER_THRESHOLD */
static uint32_t servos_short(const motion_t *m)
{
    uint32_t out = servos_short_of(m->servos, m->threshold);
    if (m->corner)
        out |= servos_short_of(m->servos, HW_GAIT_OBSTACLE_CORNER_THRESHOLD) & m->corner;
    return out;
}

/* The obstacle gait's moving speeds: each servo's in proportion to its travel to the new goal
 * (from where the last sweep found it, else from its last goal), the commanded speed for the one
 * going furthest, so all arrive together and each foot goes the straight line in joint space
 * between two sub-steps' goals. At one speed for all, a joint with less to go arrives first and
 * the foot leaves that line: the femur 60 units and the tibia 74 in a rise of 1.75 cm put the foot
 * 8 mm off the vertical. */
static uint8_t sync_on(const motion_t *m)
{
    return (uint8_t)(m->kind == MOVE_STEP && m->gait == SWING_OBSTACLE);
}

static void sync_speeds(servos_t *s, const uint16_t last_goal[SERVOS])
{
    uint16_t most = 0, d[SERVOS];
    uint8_t i;
    for (i = 0; i < SERVOS; i++) {
        uint16_t from = (s->swept >> i) & 1u ? s->present[i] : last_goal[i];
        d[i] = s->goal[i] > from ? (uint16_t)(s->goal[i] - from) : (uint16_t)(from - s->goal[i]);
        if (d[i] > most)
            most = d[i];
    }
    for (i = 0; i < SERVOS; i++) {
        uint32_t v = most ? ((uint32_t)s->speed * d[i] + most / 2u) / most : s->speed;
        s->goal_speed[i] = (uint16_t)(v ? v : 1u); /* 0 would be the AX-12's full speed */
    }
}

/* 1 when the sub-step's goals are with the servos' goals (solved ahead, or a leg per call now) */
static uint8_t prepare_substep(motion_t *m, uint32_t now_ms)
{
    uint16_t from[SERVOS];
    if (!m->preparing) {
        foot3_t feet[LEGS];
        uint8_t leg;
        m->corner = 0;
        if (m->kind == MOVE_STEP) {
            m->threshold = phase_threshold(swing_gait_substep((swing_gait_t)m->gait, &m->plan, m->substep, feet));
            if (swing_gait_vertical((swing_gait_t)m->gait, m->substep))
                m->corner = tripod_servos(m->plan.raised);
        } else {
            m->threshold = HW_THRESHOLD_POSE;
            for (leg = 0; leg < LEGS; leg++)
                feet[leg] = m->pose[leg];
        }
        if (!ik_matches(&m->ik, feet))
            ik_begin(&m->ik, feet);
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
    memcpy(from, m->servos->goal, sizeof from);
    ik_apply(m);
    if (sync_on(m))
        sync_speeds(m->servos, from);
    m->sweeping = 0;
    m->substep_from_ms = now_ms;
    return 1;
}

/* a move at the one commanded speed after the obstacle gait's spread ones: the speed first */
static void after_spread(motion_t *m)
{
    if (m->spread)
        m->speed_dirty = 1;
    m->spread = 0;
}

void motion_start_pose(motion_t *m, const foot3_t pose[LEGS])
{
    uint8_t leg;
    for (leg = 0; leg < LEGS; leg++)
        m->pose[leg] = pose[leg];
    m->kind = MOVE_POSE;
    after_spread(m);
    m->substep = 0;
    m->preparing = 0;
    m->timeout_ms = HW_THRESHOLD_POSE_TIMEOUT_MS;
    m->sweeping = 2; /* 2: goals not yet computed */
}

void motion_start_step(motion_t *m, const step_plan_t *plan)
{
    m->plan = *plan;
    m->gait = (uint8_t)gait_asked(m);
    if (m->gait == SWING_NORMAL)
        after_spread(m);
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
    m->carried = swing_gait_carried((swing_gait_t)m->gait, k);
    m->substep = swing_gait_cut((swing_gait_t)m->gait, &m->plan, k);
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
        if (m->substep >= substeps(m))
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

uint8_t motion_poll(motion_t *m, uint32_t now_us, uint32_t now_ms)
{
    servos_t *s = m->servos;
    uint32_t short_of;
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
        if (prepare_substep(m, now_ms)) {
            m->spread = (uint8_t)(m->spread | sync_on(m));
            (void)servos_start(s, sync_on(m) ? JOB_GOALS_SPEEDS : JOB_GOALS);
        }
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
    short_of = servos_short(m);
    if (short_of) {
        if ((uint32_t)(now_ms - m->substep_from_ms) < m->timeout_ms) {
            (void)servos_start_sweep_of(s, short_of);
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
