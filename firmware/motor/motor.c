#include <math.h>

#include "motor.h"
#include "debug_log.h"
#include "fmath.h"
#include "gait.h"
#include "hal_clock.h"
#include "hal_critical.h"
#include "hal_uart.h"
#include "motion.h"
#include "servos.h"
#include "spi_link.h"
#include "standup.h"
#include "swing.h"

#define PI_F 3.14159265358979f
#define AT_NEUTRAL_M 0.001f

/* the planner ahead of a walk or strict-rotation step (ahead_poll): idle, planning the next step,
 * done with a step, done without one */
enum { AHEAD_NONE = 0, AHEAD_PLANNING, AHEAD_STEP, AHEAD_NOTHING };

typedef enum { ST_BOOT, ST_CONFIGURE, ST_SCAN, ST_STANDUP, ST_STANCE, ST_READY, ST_STEP, ST_ROTATE } state_t;

static const char *const state_names[] = {"boot", "configure", "scan", "standup", "stance", "ready", "step", "rotate"};

static struct {
    state_t state, after_stance;
    servos_t servos;
    motion_t motion;
    debug_log_t log;
    leg_regions_t regions;
    spi_mailbox_t mb;
    uint8_t seen_walks, seen_neutrals, seen_speeds, seen_obstacle, walked;
    uint8_t pending_neutral, deadman_reported, blocked_reported;
    uint8_t busy, rotation_armed, rotation_steps, standup_index, stance_tripod, last_raised;
    int8_t rotation_cmd;
    float rotation_left;
    uint8_t step_in_flight, rotation_stop;
    uint8_t stance_owed;       /* a strict rotation ended off the standard stance (rotation_done) */
    uint8_t planning;          /* a step toward plan_next is being planned, a probe per loop */
    uint8_t ahead;             /* the next step planned while this one is under way (AHEAD_*) */
    int8_t step_cmd[3];        /* the walk command of the step under way (x, y, rot) */
    state_t plan_next;
    gait_planner_t planner;
    uint16_t steps, speed_cmd;
    uint32_t boot_ms, last_walk_ms, last_health_ms, last_publish_ms, now_ms, rotation_end_ms;
    float odo[3];
} g;

static void publish(void)
{
    hw_msg_servo_status_t st;
    hw_msg_debug_string_t dbg;
    servos_status(&g.servos, &st);
    st.step_count = g.steps;
    debug_log_peek(&g.log, &dbg);
    spi_link_publish(g.busy, &st, &dbg);
}

void motor_init(void)
{
    hal_clock_init();
    hal_uart_init();
    g.state = ST_BOOT;
    g.after_stance = ST_READY;
    servos_init(&g.servos);
    debug_log_init(&g.log);
    motion_init(&g.motion, &g.servos, &g.log);
    leg_regions_build(&g.regions);
    g.seen_walks = g.seen_neutrals = g.seen_speeds = g.seen_obstacle = g.walked = 0;
    g.pending_neutral = g.deadman_reported = g.blocked_reported = 0;
    g.busy = 0;
    g.rotation_armed = 1;
    g.rotation_steps = g.standup_index = g.stance_tripod = g.last_raised = 0;
    g.rotation_cmd = 0;
    g.rotation_left = 0.0f;
    g.step_in_flight = g.rotation_stop = 0;
    g.stance_owed = 0;
    g.planning = 0;
    g.ahead = AHEAD_NONE;
    g.step_cmd[0] = g.step_cmd[1] = g.step_cmd[2] = 0;
    g.plan_next = ST_READY;
    g.steps = 0;
    g.speed_cmd = HW_SERVO_SPEED_DEFAULT;
    g.odo[0] = g.odo[1] = g.odo[2] = 0.0f;
    g.boot_ms = g.last_walk_ms = g.last_health_ms = g.last_publish_ms = hal_millis();
    g.now_ms = g.rotation_end_ms = g.boot_ms;
    spi_link_init();
    spi_link_take(&g.mb);
    publish();
    hal_irq_enable();
}

/* ---- commands ------------------------------------------------------------------------------ */

static uint8_t ready_for_commands(void)
{
    return (uint8_t)(g.state >= ST_READY || (g.state == ST_STANCE && g.after_stance != ST_STANDUP));
}

static void take_mailbox(uint32_t now_ms)
{
    spi_link_take(&g.mb);
    if (g.mb.walks != g.seen_walks) {
        g.seen_walks = g.mb.walks;
        g.last_walk_ms = now_ms;
        g.walked = 1;
        g.deadman_reported = 0;
    }
    if (g.mb.speeds != g.seen_speeds) {
        g.seen_speeds = g.mb.speeds;
        g.speed_cmd = g.mb.speed;
        if (g.state >= ST_READY) {
            servos_set_speed(&g.servos, g.speed_cmd);
            motion_request_speed(&g.motion);
        }
    }
    if (g.mb.neutrals != g.seen_neutrals) {
        g.seen_neutrals = g.mb.neutrals;
        g.pending_neutral = 1;
    }
    if (g.mb.obstacle != g.seen_obstacle) {
        g.seen_obstacle = g.mb.obstacle;
        g.motion.obstacle = g.mb.obstacle;
        debug_log_push(&g.log, g.mb.obstacle ? "obstacle gait on" : "obstacle gait off");
    }
}

/* the command in force: the mailbox, or zero after the deadman */
static void command(uint32_t now_ms, int8_t *x, int8_t *y, int8_t *rot, uint8_t *auto_)
{
    if (!g.walked || (uint32_t)(now_ms - g.last_walk_ms) > HW_MOTOR_DEADMAN_MS) {
        if (g.walked && !g.deadman_reported) {
            debug_log_push(&g.log, "deadman: stand still");
            g.deadman_reported = 1;
        }
        *x = *y = *rot = 0;
        *auto_ = g.mb.auto_;
        return;
    }
    *x = g.mb.x;
    *y = g.mb.y;
    *rot = g.mb.rot;
    *auto_ = g.mb.auto_;
}

/* ---- moves --------------------------------------------------------------------------------- */

static void start_step(const step_plan_t *p, state_t next)
{
    g.ahead = AHEAD_NONE;
    g.step_in_flight = 1;
    motion_start_step(&g.motion, p);
    g.state = next;
}

/* a step finished: the body moved by what the step did (open loop, in the robot's own frame; a
 * step cut short by a stop did its share of the plan). A step dropped before it began is none. */
static void account_step(void)
{
    const step_plan_t *p = &g.motion.plan;
    float c, s;
    fm_sincos(g.odo[2], &s, &c);
    if (!g.step_in_flight)
        return;
    g.step_in_flight = 0;
    if (g.motion.carried <= 0.0f)
        return;
    g.odo[0] += c * p->body.x - s * p->body.y;
    g.odo[1] += s * p->body.x + c * p->body.y;
    g.odo[2] += p->body.rot;
    g.last_raised = p->raised;
    g.steps++;
}

/* a stop frame (walk 0, 0, 0) or the deadman while a step is under way: it ends at the next
 * sub-step boundary with all feet down instead of being finished */
static void stop_on_zero_command(uint32_t now_ms)
{
    int8_t x, y, rot;
    uint8_t auto_;
    command(now_ms, &x, &y, &rot, &auto_);
    if (x == 0 && y == 0 && rot == 0)
        motion_stop(&g.motion);
}

/* a zero walk in manual form (the edge's Stop latch, a switch to manual, its deadman): the one
 * command that ends a strict rotation. In auto mode the brain waits one out with zero walks, and a
 * 2016 central unit sends the turn once and polls the busy flag, so neither those nor the
 * firmware's own deadman end it. */
static uint8_t rotation_stop_wanted(uint32_t now_ms)
{
    int8_t x, y, rot;
    uint8_t auto_;
    command(now_ms, &x, &y, &rot, &auto_);
    return (uint8_t)(x == 0 && y == 0 && rot == 0 && !auto_);
}

/* the stand-up's next pose (standup.h), from wherever the legs lie for the first */
static void standup_next(void)
{
    foot3_t pose[LEGS];
    standup_pose(g.standup_index++, pose);
    motion_start_pose(&g.motion, pose);
}

static void begin_stance(state_t after)
{
    g.after_stance = after;
    g.stance_tripod = 0;
    g.state = ST_STANCE;
}

/* one tripod after the other to neutral (skipping a tripod already there); 1 when done */
static uint8_t stance_next(void)
{
    vec2_t feet[LEGS];
    step_plan_t p;
    motion_feet2(&g.motion, feet);
    while (g.stance_tripod < 2u) {
        uint8_t t = (uint8_t)(g.last_raised ? 1u - g.stance_tripod : g.stance_tripod);
        g.stance_tripod++;
        if (!gait_tripod_at_neutral(feet, t, AT_NEUTRAL_M)) {
            gait_plan_reposition(feet, t, &p);
            start_step(&p, ST_STANCE);
            return 0;
        }
    }
    return 1;
}

static void plan_poll(void);

/* A step toward request, or a repositioning step when no tripod can make progress: planned a
 * probe per main loop (gait_planner_poll; the first one now), the state already `next`;
 * plan_poll finishes it. */
static void step_toward(body_motion_t request, state_t next)
{
    vec2_t feet[LEGS];
    motion_feet2(&g.motion, feet);
    g.ahead = AHEAD_NONE;
    gait_planner_begin(&g.planner, &g.regions, feet, request, g.last_raised);
    g.planning = 1;
    g.plan_next = next;
    g.state = next;
    plan_poll();
}

/* the planner's probe of this loop; when it is done, the step (or reposition) starts, and with
 * neither the strict rotation ends and a walk waits for the next loop's command */
static void plan_poll(void)
{
    uint8_t r = gait_planner_poll(&g.planner);
    vec2_t feet[LEGS];
    step_plan_t p;
    if (r == GAIT_PLANNING)
        return;
    g.planning = 0;
    if (r) {
        g.blocked_reported = 0;
        start_step(&g.planner.plan, g.plan_next);
    } else {
        uint8_t t;
        motion_feet2(&g.motion, feet);
        t = gait_tripod_furthest_from_neutral(feet);
        if (!gait_tripod_at_neutral(feet, t, AT_NEUTRAL_M)) {
            gait_plan_reposition(feet, t, &p);
            start_step(&p, g.plan_next);
        } else {
            if (!g.blocked_reported) {
                debug_log_push(&g.log, "step blocked");
                g.blocked_reported = 1;
            }
            if (g.plan_next == ST_ROTATE)
                begin_stance(ST_READY);
            else
                g.state = ST_READY;
            return;
        }
    }
    if (g.plan_next == ST_ROTATE)
        g.rotation_left -= g.motion.plan.body.rot;
}

/* a plan under way that its command no longer asks for (a stop frame, the deadman, a manual-form
 * zero during a strict rotation) is dropped: nothing has moved yet */
static uint8_t plan_cancelled(uint32_t now_ms)
{
    int8_t x, y, rot;
    uint8_t auto_;
    if (g.plan_next == ST_ROTATE) {
        if (!rotation_stop_wanted(now_ms))
            return 0;
        debug_log_push(&g.log, "rotation: stopped");
        g.rotation_stop = 0;
        g.rotation_left = 0.0f;
        g.busy = 0;
    } else {
        command(now_ms, &x, &y, &rot, &auto_);
        if (x != 0 || y != 0 || rot != 0)
            return 0;
    }
    g.planning = 0;
    g.state = ST_READY;
    return 1;
}

/* A strict rotation is done when its last step is down: busy clears at once and the feet stay
 * where that step left them (all down, inside their regions), so the walk that usually follows
 * starts from there without first returning both tripods to neutral (two reposition steps, about
 * 0.7 s at servo speed 511). Standing with zero walks for HW_MOTOR_ROTATION_STANCE_MS after it,
 * the unit takes the standard stance then (ready). */
static void rotation_done(void)
{
    g.busy = 0;
    g.state = ST_READY;
    g.stance_owed = 1;
    g.rotation_end_ms = g.now_ms;
}

/* The rest of the turn in equal steps of at most HW_GAIT_STRICT_ROTATION_STEP: the fewest steps
 * (a quarter turn in 4 at 0.4 rad), each re-divided after a step the regions cut short. 0 when the
 * turn is done (within the tolerance, or at the step limit). */
static uint8_t rotation_request(body_motion_t *r)
{
    float want = g.rotation_left, left = fabsf(want);
    uint8_t n;
    if (left <= HW_GAIT_STRICT_ROTATION_TOLERANCE || g.rotation_steps >= HW_GAIT_STRICT_ROTATION_MAX_STEPS)
        return 0;
    n = (uint8_t)(left / HW_GAIT_STRICT_ROTATION_STEP);
    if ((float)n * HW_GAIT_STRICT_ROTATION_STEP < left)
        n++;
    r->x = r->y = 0.0f;
    r->rot = want / (float)n;
    return 1;
}

/* While a walk or rotation step is under way the planner is free: it plans the next step, a probe
 * per loop, for the same command (a walk) or the rest of the turn (a strict rotation) from where
 * this step will leave the feet (its last sub-step's feet, as motion commands them), so that the
 * next step starts as soon as this one is down instead of after its planning (about 24 loops,
 * 24 ms in the simulator and on the chip). The plan is the one planning then would give (the same
 * inputs), taken only if the request is the same and the feet are where it assumed (no stop, no
 * refused IK); otherwise it is planned then as before. */
static void ahead_poll(void)
{
    uint8_t r;
    if (g.ahead == AHEAD_NONE) {
        foot3_t f[LEGS];
        vec2_t feet[LEGS];
        body_motion_t req;
        uint8_t leg;
        if (g.motion.kind != MOVE_STEP || g.motion.cut || g.motion.stop || g.rotation_stop)
            return;
        if (g.state == ST_ROTATE) {
            if (!rotation_request(&req))
                return;
        } else {
            req = gait_request_from_command(g.step_cmd[0], g.step_cmd[1], g.step_cmd[2]);
        }
        (void)swing_substep(&g.motion.plan, SWING_SUBSTEPS - 1u, f);
        for (leg = 0; leg < LEGS; leg++)
            feet[leg] = vec2(f[leg].x, f[leg].y);
        gait_planner_begin(&g.planner, &g.regions, feet, req, g.motion.plan.raised);
        g.ahead = AHEAD_PLANNING;
        return; /* the feet are this loop's work */
    }
    if (g.ahead != AHEAD_PLANNING)
        return;
    r = gait_planner_poll(&g.planner);
    if (r == GAIT_PLANNING)
        return;
    g.ahead = r ? AHEAD_STEP : AHEAD_NOTHING;
    if (r)
        motion_expect_next(&g.motion, &g.planner.plan);
}

/* the step planned ahead for request, finished or still being planned, toward state next; 1 when
 * taken */
static uint8_t ahead_take(body_motion_t req, state_t next)
{
    vec2_t feet[LEGS];
    uint8_t leg, ahead = g.ahead;
    const gait_planner_t *p = &g.planner;
    g.ahead = AHEAD_NONE;
    if ((ahead != AHEAD_STEP && ahead != AHEAD_PLANNING) || p->last_raised != g.last_raised ||
        !(p->request.x == req.x && p->request.y == req.y && p->request.rot == req.rot))
        return 0;
    motion_feet2(&g.motion, feet);
    for (leg = 0; leg < LEGS; leg++)
        if (!(feet[leg].x == p->feet[leg].x && feet[leg].y == p->feet[leg].y))
            return 0;
    if (ahead == AHEAD_STEP) {
        g.blocked_reported = 0;
        start_step(&g.planner.plan, next);
        if (next == ST_ROTATE)
            g.rotation_left -= g.motion.plan.body.rot;
        return 1;
    }
    g.planning = 1;
    g.plan_next = next;
    g.state = next;
    plan_poll();
    return 1;
}

static void rotate_next(void)
{
    body_motion_t r;
    if (!rotation_request(&r)) {
        if (g.rotation_steps >= HW_GAIT_STRICT_ROTATION_MAX_STEPS)
            debug_log_push(&g.log, "rotation: step limit");
        rotation_done();
        return;
    }
    g.rotation_steps++;
    if (ahead_take(r, ST_ROTATE))
        return;
    step_toward(r, ST_ROTATE);
}

static void ready(uint32_t now_ms)
{
    int8_t x, y, rot;
    uint8_t auto_;
    if (g.pending_neutral) {
        g.pending_neutral = 0;
        g.stance_owed = 0;
        begin_stance(ST_READY);
        return;
    }
    command(now_ms, &x, &y, &rot, &auto_);
    if (auto_ && x == 0 && y == 0 && rot != 0) {
        if (g.rotation_armed || rot != g.rotation_cmd) {
            g.rotation_armed = 0;
            g.stance_owed = 0;
            g.rotation_cmd = rot;
            g.rotation_left = (float)rot / 100.0f * PI_F;
            g.rotation_steps = 0;
            g.rotation_stop = 0;
            g.busy = 1;
            g.state = ST_ROTATE;
            rotate_next();
        }
        return;
    }
    g.rotation_armed = 1;
    if (x == 0 && y == 0 && rot == 0) {
        if (g.stance_owed && (uint32_t)(now_ms - g.rotation_end_ms) >= HW_MOTOR_ROTATION_STANCE_MS) {
            g.stance_owed = 0;
            begin_stance(ST_READY);
        }
        return;
    }
    g.stance_owed = 0;
    g.step_cmd[0] = x;
    g.step_cmd[1] = y;
    g.step_cmd[2] = rot;
    if (ahead_take(gait_request_from_command(x, y, rot), ST_STEP))
        return;
    step_toward(gait_request_from_command(x, y, rot), ST_STEP);
}

static void report_scan(void)
{
    uint8_t i, missing = 0;
    for (i = 0; i < SERVOS; i++) {
        uint32_t bit = 1ul << i;
        if (g.servos.duplicated & bit)
            debug_log_push_number(&g.log, "duplicated id ", (uint16_t)(i + 1u));
        else if (!(g.servos.answering & bit)) {
            debug_log_push_number(&g.log, "missing id ", (uint16_t)(i + 1u));
            missing++;
        }
    }
    debug_log_push_number(&g.log, "servos answering ", (uint16_t)(SERVOS - missing));
}

static void advance(uint32_t now_ms)
{
    uint8_t idle_servos = servos_idle(&g.servos), idle = (uint8_t)(motion_idle(&g.motion) && idle_servos);
    if (g.planning) {
        if (!plan_cancelled(now_ms))
            plan_poll();
        return;
    }
    switch (g.state) {
    case ST_BOOT:
        if ((uint32_t)(now_ms - g.boot_ms) >= HW_MOTOR_BOOT_DELAY_MS) {
            servos_set_speed(&g.servos, HW_STANDUP_SPEED);
            (void)servos_start(&g.servos, JOB_CONFIGURE);
            g.state = ST_CONFIGURE;
        }
        break;
    case ST_CONFIGURE:
        if (idle_servos) {
            (void)servos_start(&g.servos, JOB_SCAN);
            g.state = ST_SCAN;
        }
        break;
    case ST_SCAN:
        if (idle_servos) {
            report_scan();
            g.standup_index = 0;
            standup_next();
            g.state = ST_STANDUP;
        }
        break;
    case ST_STANDUP:
        if (!idle)
            break;
        if (g.standup_index < STANDUP_POSES) {
            standup_next();
            break;
        }
        /* the stance's reposition steps are gait steps on a standing body: at the walking speed,
         * not the stand-up poses' (2.2 s at 100 against about 0.7 s at 511) */
        servos_set_speed(&g.servos, g.speed_cmd);
        motion_request_speed(&g.motion);
        begin_stance(ST_STANDUP);
        break;
    case ST_STANCE:
        if (!idle)
            break;
        account_step();
        if (!stance_next())
            break;
        if (g.after_stance == ST_STANDUP) {
            debug_log_push(&g.log, "stand up done");
            servos_set_speed(&g.servos, g.speed_cmd);
            motion_request_speed(&g.motion);
        }
        g.busy = 0;
        g.state = ST_READY;
        break;
    case ST_STEP:
        if (!idle) {
            stop_on_zero_command(now_ms);
            ahead_poll();
            break;
        }
        account_step();
        g.state = ST_READY;
        ready(now_ms);
        break;
    case ST_ROTATE:
        if (!idle) {
            if (!g.rotation_stop && rotation_stop_wanted(now_ms)) {
                g.rotation_stop = 1; /* held: a later auto-form zero (a keep-alive) does not undo it */
                motion_stop(&g.motion);
            }
            ahead_poll();
            break;
        }
        account_step();
        if (g.rotation_stop || rotation_stop_wanted(now_ms)) {
            debug_log_push(&g.log, "rotation: stopped");
            g.rotation_stop = 0;
            g.rotation_left = 0.0f;
            g.busy = 0;
            g.state = ST_READY;
            break;
        }
        rotate_next();
        break;
    default: /* ST_READY */
        if (!idle)
            break;
        ready(now_ms);
        if (g.state == ST_READY && servos_idle(&g.servos) &&
            (uint32_t)(now_ms - g.last_health_ms) >= HW_MOTOR_HEALTH_PERIOD_MS) {
            g.last_health_ms = now_ms;
            (void)servos_start(&g.servos, JOB_SWEEP);
        }
        break;
    }
}

void motor_poll(void)
{
    uint32_t now_us = hal_micros(), now_ms = hal_millis();
    uint8_t seq;
    g.now_ms = now_ms;
    spi_link_set_time(now_ms);
    take_mailbox(now_ms);
    if (!ready_for_commands())
        g.pending_neutral = 0; /* the stand-up ends in the standard stance anyway */
    if (spi_link_debug_sent(&seq))
        debug_log_pop(&g.log, seq);
    (void)motion_poll(&g.motion, now_us, now_ms);
    advance(now_ms);
    if (now_ms != g.last_publish_ms || g.log.count) {
        g.last_publish_ms = now_ms;
        publish();
    }
}

/* ---- read-only views ------------------------------------------------------------------------ */

uint8_t motor_busy_rotating(void)
{
    return g.busy;
}

const char *motor_state_name(void)
{
    return state_names[g.state];
}

void motor_foot_targets(float out[18])
{
    uint8_t leg;
    for (leg = 0; leg < LEGS; leg++) {
        out[3u * leg] = g.motion.feet[leg].x;
        out[3u * leg + 1u] = g.motion.feet[leg].y;
        out[3u * leg + 2u] = g.motion.feet[leg].h;
    }
}

void motor_servo_goals(uint16_t out[18])
{
    uint8_t i;
    for (i = 0; i < SERVOS; i++)
        out[i] = g.servos.goal[i];
}

void motor_odometry(float out[3])
{
    out[0] = g.odo[0];
    out[1] = g.odo[1];
    out[2] = g.odo[2];
}

uint16_t motor_step_count(void)
{
    return g.steps;
}

uint8_t motor_last_raised_tripod(void)
{
    return g.last_raised;
}

uint8_t motor_servo_status_payload(uint8_t out[19])
{
    hw_msg_servo_status_t st;
    servos_status(&g.servos, &st);
    st.step_count = g.steps;
    return hw_pack_servo_status(&st, out);
}
