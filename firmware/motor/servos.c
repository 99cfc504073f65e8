#include "servos.h"

#define ALL_SERVOS ((1ul << SERVOS) - 1ul)

static void count(uint16_t *c)
{
    if (*c != 0xFFFFu)
        (*c)++;
}

void servos_init(servos_t *s)
{
    uint8_t i;
    ax12_bus_init(&s->bus);
    s->job = JOB_NONE;
    s->index = s->tries = s->waiting_gap = 0;
    s->gap_from_ms = 0;
    s->speed = HW_SERVO_SPEED_DEFAULT;
    for (i = 0; i < SERVOS; i++) {
        s->goal[i] = HW_AX12_CENTRE;
        s->present[i] = HW_AX12_CENTRE;
        s->temperature[i] = 0;
        s->voltage[i] = 0;
    }
    s->answering = s->swept = s->sweeping = s->duplicated = s->error_any = 0;
    s->mask = ALL_SERVOS;
    s->last_error_id = s->last_error_flags = 0;
    s->rx_timeouts = s->rx_bad = 0;
}

uint8_t servos_idle(const servos_t *s)
{
    return (uint8_t)(s->job == JOB_NONE);
}

void servos_set_speed(servos_t *s, uint16_t speed)
{
    if (speed < HW_SERVO_SPEED_MIN)
        speed = HW_SERVO_SPEED_MIN;
    if (speed > HW_SERVO_SPEED_MAX)
        speed = HW_SERVO_SPEED_MAX;
    s->speed = speed;
}

uint8_t servos_start(servos_t *s, servo_job_t job)
{
    if (s->job != JOB_NONE || job == JOB_NONE)
        return 0;
    s->job = (uint8_t)job;
    s->index = 0;
    s->tries = 0;
    s->waiting_gap = 0;
    s->sweeping = 0;
    s->mask = ALL_SERVOS;
    return 1;
}

/* the first ID at or after index i that the job reads (SERVOS when none is left) */
static uint8_t next_in_mask(const servos_t *s, uint8_t i)
{
    while (i < SERVOS && !((s->mask >> i) & 1ul))
        i++;
    return i;
}

uint8_t servos_start_sweep_of(servos_t *s, uint32_t mask)
{
    mask &= ALL_SERVOS;
    if (!mask || !servos_start(s, JOB_SWEEP))
        return 0;
    s->mask = mask;
    s->index = next_in_mask(s, 0);
    return 1;
}

static uint8_t send_broadcast_write(servos_t *s, uint8_t addr, const uint8_t *data, uint8_t n, uint32_t now_us)
{
    uint8_t len = ax12_write(s->pkt, sizeof s->pkt, HW_AX12_BROADCAST_ID, addr, data, n);
    return ax12_bus_send(&s->bus, s->pkt, len, now_us);
}

#define CONFIGURE_STEPS 5u

/* configure step i: 1 when sent, 0 to retry */
static uint8_t configure_step(servos_t *s, uint8_t i, uint32_t now_us)
{
    uint8_t d[4];
    switch (i) {
    case 0:
        d[0] = HW_AX12_STATUS_RETURN_READ_ONLY;
        return send_broadcast_write(s, HW_AX12_ADDR_STATUS_RETURN_LEVEL, d, 1, now_us);
    case 1:
        d[0] = (uint8_t)(HW_MOTOR_RETURN_DELAY_US / 2u);  /* 2 us a unit */
        return send_broadcast_write(s, HW_AX12_ADDR_RETURN_DELAY, d, 1, now_us);
    case 2:
        d[0] = 0;  /* CW limit 0, low byte first */
        d[1] = 0;
        d[2] = (uint8_t)(HW_AX12_POSITION_MAX & 0xFFu);  /* CCW limit 1023 = FF 03 */
        d[3] = (uint8_t)(HW_AX12_POSITION_MAX >> 8);
        return send_broadcast_write(s, HW_AX12_ADDR_CW_ANGLE_LIMIT, d, 4, now_us);
    case 3:
        d[0] = HW_COMPLIANCE_MARGIN;
        d[1] = HW_COMPLIANCE_MARGIN;
        d[2] = HW_COMPLIANCE_SLOPE;
        d[3] = HW_COMPLIANCE_SLOPE;
        return send_broadcast_write(s, HW_AX12_ADDR_CW_COMPLIANCE_MARGIN, d, 4, now_us);
    default:
        d[0] = (uint8_t)(s->speed & 0xFFu);
        d[1] = (uint8_t)(s->speed >> 8);
        return send_broadcast_write(s, HW_AX12_ADDR_MOVING_SPEED, d, 2, now_us);
    }
}

static uint8_t start_read(servos_t *s, uint8_t listen_full, uint32_t now_us)
{
    uint8_t id = (uint8_t)(s->index + 1u);
    uint8_t len = ax12_read(s->pkt, sizeof s->pkt, id, HW_AX12_ADDR_PRESENT_POSITION, SWEEP_BYTES);
    return ax12_bus_transact(&s->bus, s->pkt, len, id, SWEEP_BYTES, listen_full, now_us);
}

static void took_reply(servos_t *s, uint8_t i)
{
    const ax12_status_t *r = ax12_bus_reply(&s->bus);
    uint32_t bit = 1ul << i;
    s->present[i] = (uint16_t)(r->params[0] | ((uint16_t)r->params[1] << 8));
    s->voltage[i] = r->params[6];
    s->temperature[i] = r->params[7];
    s->answering |= bit;
    s->sweeping |= bit;
    if (r->error) {
        s->error_any |= bit;
        s->last_error_id = (uint8_t)(i + 1u);
        s->last_error_flags = r->error;
    } else {
        s->error_any &= ~bit;
    }
}

static void lost_reply(servos_t *s, uint8_t i, ax12_bus_result_t r)
{
    s->answering &= ~(1ul << i);
    count(r == BUS_TIMEOUT ? &s->rx_timeouts : &s->rx_bad);
}

static uint8_t done(servos_t *s)
{
    s->job = JOB_NONE;
    return 1;
}

/* READ jobs: scan (tries per ID, listening the full window) and sweep */
static uint8_t poll_reads(servos_t *s, ax12_bus_result_t r, uint32_t now_us)
{
    uint8_t scan = (uint8_t)(s->job == JOB_SCAN), i = s->index;
    if (r == BUS_OK) {
        took_reply(s, i);
    } else {
        lost_reply(s, i, r);
        if (scan && r == BUS_BAD)
            s->duplicated |= 1ul << i;
    }
    s->tries++;
    if (!scan || s->tries >= HW_MOTOR_SCAN_TRIES || r == BUS_OK) {
        s->tries = 0;
        s->index = next_in_mask(s, (uint8_t)(s->index + 1u));
    }
    if (s->index >= SERVOS) {
        s->swept = (s->swept & ~s->mask) | s->sweeping;
        return done(s);
    }
    (void)start_read(s, scan, now_us);
    return 0;
}

uint8_t servos_poll(servos_t *s, uint32_t now_us, uint32_t now_ms)
{
    ax12_bus_result_t r;
    uint8_t i, ids[SERVOS], data[4u * SERVOS], len, with_speed;
    if (s->job == JOB_NONE)
        return 1;
    if (!ax12_bus_idle(&s->bus)) {
        r = ax12_bus_poll(&s->bus, now_us);
        if (r == BUS_BUSY)
            return 0;
        if (s->job == JOB_SCAN || s->job == JOB_SWEEP)
            return poll_reads(s, r, now_us);
        if (s->job != JOB_CONFIGURE)
            return done(s);
        s->waiting_gap = 1;
        s->gap_from_ms = now_ms;
        s->index++;
        return 0;
    }
    switch (s->job) {
    case JOB_CONFIGURE:
        if (s->waiting_gap && (uint32_t)(now_ms - s->gap_from_ms) < HW_MOTOR_INIT_GAP_MS)
            return 0;
        s->waiting_gap = 0;
        if (s->index >= CONFIGURE_STEPS)
            return done(s);
        (void)configure_step(s, s->index, now_us);
        return 0;
    case JOB_SCAN:
    case JOB_SWEEP:
        (void)start_read(s, (uint8_t)(s->job == JOB_SCAN), now_us);
        return 0;
    case JOB_GOALS:
    case JOB_GOALS_SPEEDS:
        with_speed = (uint8_t)(s->job == JOB_GOALS_SPEEDS);
        for (i = 0; i < SERVOS; i++) {
            uint8_t *d = &data[(with_speed ? 4u : 2u) * i];
            ids[i] = (uint8_t)(i + 1u);
            d[0] = (uint8_t)(s->goal[i] & 0xFFu);
            d[1] = (uint8_t)(s->goal[i] >> 8);
            if (with_speed) {
                d[2] = (uint8_t)(s->goal_speed[i] & 0xFFu);
                d[3] = (uint8_t)(s->goal_speed[i] >> 8);
            }
        }
        len = ax12_sync_write(s->pkt, sizeof s->pkt, HW_AX12_ADDR_GOAL_POSITION, with_speed ? 4u : 2u, ids, data, SERVOS);
        (void)ax12_bus_send(&s->bus, s->pkt, len, now_us);
        return 0;
    default: /* JOB_SPEED */
        data[0] = (uint8_t)(s->speed & 0xFFu);
        data[1] = (uint8_t)(s->speed >> 8);
        (void)send_broadcast_write(s, HW_AX12_ADDR_MOVING_SPEED, data, 2, now_us);
        return 0;
    }
}

uint32_t servos_short_of(const servos_t *s, uint16_t threshold)
{
    uint8_t i;
    uint32_t out = 0;
    for (i = 0; i < SERVOS; i++) {
        uint16_t g = s->goal[i], p = s->present[i];
        if (!(s->swept & (1ul << i)))
            continue;
        if ((g > p ? g - p : p - g) > threshold)
            out |= 1ul << i;
    }
    return out;
}

uint8_t servos_within(const servos_t *s, uint16_t threshold)
{
    return (uint8_t)(servos_short_of(s, threshold) == 0u);
}

void servos_status(const servos_t *s, hw_msg_servo_status_t *out)
{
    uint8_t i, any = 0;
    out->answering = s->answering & ALL_SERVOS;
    out->duplicated = s->duplicated & ALL_SERVOS;
    out->error_flags_any = s->error_any & ALL_SERVOS;
    out->last_error_id = s->last_error_id;
    out->last_error_flags = s->last_error_flags;
    out->max_temperature = 0;
    out->min_voltage = 0;
    for (i = 0; i < SERVOS; i++) {
        if (!(s->answering & (1ul << i)))
            continue;
        if (s->temperature[i] > out->max_temperature)
            out->max_temperature = s->temperature[i];
        if (!any || s->voltage[i] < out->min_voltage)
            out->min_voltage = s->voltage[i];
        any = 1;
    }
    out->rx_timeouts = s->rx_timeouts;
    out->rx_bad_packets = s->rx_bad;
    out->step_count = 0;  /* the motor loop fills it in */
}
