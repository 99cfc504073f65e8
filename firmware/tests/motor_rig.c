#include <string.h>

#include "hal_host_motor.h"
#include "hw_frame.h"
#include "hw_schema.h"
#include "motor_rig.h"

rig_t rig;

#define TICK_US 100u
#define REPLY_DELAY_US 40u

static uint8_t pending[256];
static uint16_t pending_len;
static uint64_t pending_at;

static uint8_t checksum(const uint8_t *b, size_t n)
{
    uint8_t s = 0;
    size_t i;
    for (i = 0; i < n; i++)
        s = (uint8_t)(s + b[i]);
    return (uint8_t)~s;
}

static void reply_from(uint8_t id, uint8_t addr, uint8_t count)
{
    uint8_t p[32], regs[64] = {0};
    size_t i, n = 0;
    regs[0x24] = (uint8_t)(rig.position[id] & 0xFF);
    regs[0x25] = (uint8_t)(rig.position[id] >> 8);
    regs[0x2A] = 117;
    regs[0x2B] = (uint8_t)(38 + id % 5);
    if (addr + count > 64 || count > 20)
        return;
    p[n++] = 0xFF;
    p[n++] = 0xFF;
    p[n++] = id;
    p[n++] = (uint8_t)(count + 2);
    p[n++] = 0;
    for (i = 0; i < count; i++)
        p[n++] = regs[addr + i];
    p[n] = checksum(p + 2, n - 2);
    if (rig.corrupt_checksum)
        p[n] ^= 0x5A;
    n++;
    memcpy(pending + pending_len, p, n);
    pending_len = (uint16_t)(pending_len + n);
    if (rig.duplicated[id]) { /* the twin answers right after, from another position */
        p[5] ^= 0x03;
        p[n - 1] = (uint8_t)(checksum(p + 2, n - 3) ^ (rig.corrupt_checksum ? 0x5A : 0));
        memcpy(pending + pending_len, p, n);
        pending_len = (uint16_t)(pending_len + n);
    }
}

static void instruction(const uint8_t *pk, size_t n)
{
    uint8_t id = pk[2], instr = pk[4];
    const uint8_t *par = pk + 5;
    size_t np = (size_t)pk[3] - 2, i, k;
    (void)n;
    if (instr == 0x02 && id >= 1 && id <= RIG_SERVOS && rig.present[id]) {
        rig.reads[id]++;
        reply_from(id, par[0], par[1]);
    } else if (instr == 0x83) {
        uint8_t addr = par[0], len = par[1];
        rig.sync_writes++;
        for (k = 2; k + len < np + 1; k += (size_t)len + 1) {
            uint8_t sid = par[k];
            if (addr == 0x1E && sid >= 1 && sid <= RIG_SERVOS)
                rig.goal[sid] = (uint16_t)(par[k + 1] | (par[k + 2] << 8));
            if (addr == 0x1E && len >= 4 && sid >= 1 && sid <= RIG_SERVOS) /* and the moving speed */
                rig.speed[sid] = (uint16_t)(par[k + 3] | (par[k + 4] << 8));
        }
    } else if (instr == 0x03 && id == 0xFE) {
        uint8_t addr = par[0];
        rig.broadcast_writes++;
        for (i = 1; i < np; i++) {
            uint8_t a = (uint8_t)(addr + i - 1), v = par[i];
            if (a == 0x10) rig.status_return_level = v;
            if (a == 0x05) rig.return_delay = v;
            if (a == 0x06 || a == 0x07) rig.cw_limit[a - 0x06] = v;
            if (a == 0x08 || a == 0x09) rig.ccw_limit[a - 0x08] = v;
            if (a >= 0x1A && a <= 0x1D) rig.compliance[a - 0x1A] = v;
            if (a == 0x20) for (k = 1; k <= RIG_SERVOS; k++) rig.speed[k] = (uint16_t)((rig.speed[k] & 0xFF00) | v);
            if (a == 0x21) for (k = 1; k <= RIG_SERVOS; k++) rig.speed[k] = (uint16_t)((rig.speed[k] & 0xFF) | (v << 8));
        }
    }
}

static void emulate_bus(void)
{
    static uint8_t buf[512];
    static size_t have;
    uint16_t n = hal_host_uart_take_tx(buf + have, (uint16_t)(sizeof buf - have));
    size_t start = 0;
    have += n;
    while (have - start >= 6) {
        size_t len;
        if (buf[start] != 0xFF || buf[start + 1] != 0xFF) {
            rig.bad_packets++;
            start++;
            continue;
        }
        len = (size_t)buf[start + 3] + 4;
        if (have - start < len)
            break;
        if (checksum(buf + start + 2, len - 3) != buf[start + len - 1])
            rig.bad_packets++;
        else
            instruction(buf + start, len);
        start += len;
        if (pending_len)
            pending_at = rig.now_us + (uint64_t)len * 10u + REPLY_DELAY_US;
    }
    memmove(buf, buf + start, have - start);
    have -= start;
}

float rig_ax12_units_per_s(uint16_t speed)
{
    float rpm = speed == 0 ? 59.0f : (float)speed * HW_AX12_RPM_PER_SPEED_UNIT;
    return rpm / 60.0f * 2.0f * 3.14159265f * HW_AX12_UNITS_PER_RAD;
}

/* how far servo id may move in one tick */
static int tick_travel(int id)
{
    uint32_t whole;
    if (!rig.ax12_speed)
        return rig.units_per_ms / 10 + 1;
    rig.travel_uu[id] += (uint32_t)(rig_ax12_units_per_s(rig.speed[id]) * (float)TICK_US);
    whole = rig.travel_uu[id] / 1000000u;
    rig.travel_uu[id] -= whole * 1000000u;
    return (int)whole;
}

static void move_servos(void)
{
    int id;
    for (id = 1; id <= RIG_SERVOS; id++) {
        int d = (int)rig.goal[id] - (int)rig.position[id], step;
        if (d == 0) {
            rig.travel_uu[id] = 0; /* standing: no travel saved up */
            continue;
        }
        step = tick_travel(id);
        if (d > step) d = step;
        if (d < -step) d = -step;
        rig.position[id] = (uint16_t)(rig.position[id] + d);
    }
}

void rig_boot(void)
{
    int id;
    memset(&rig, 0, sizeof rig);
    for (id = 1; id <= RIG_SERVOS; id++) {
        rig.present[id] = 1;
        rig.goal[id] = rig.position[id] = 511;
    }
    rig.status_return_level = 2;
    rig.units_per_ms = 200;
    pending_len = 0;
    hal_host_set_time_us(0);
    motor_init();
}

static void tick(void)
{
    int i;
    hal_host_set_time_us(rig.now_us);
    for (i = 0; i < 3; i++)
        motor_poll();
    emulate_bus();
    if (pending_len && rig.now_us >= pending_at) {
        hal_host_uart_put_rx(pending, pending_len);
        pending_len = 0;
    }
    move_servos();
    rig.now_us += TICK_US;
}

void rig_run_ms(uint32_t ms)
{
    uint32_t i;
    for (i = 0; i < ms * (1000u / TICK_US); i++)
        tick();
}

int rig_run_until_state(const char *name, uint32_t max_ms)
{
    uint32_t i;
    for (i = 0; i < max_ms * (1000u / TICK_US); i++) {
        if (strcmp(motor_state_name(), name) == 0)
            return 1;
        tick();
    }
    return strcmp(motor_state_name(), name) == 0;
}

void rig_spi(const uint8_t *mosi, uint8_t *miso, size_t n)
{
    size_t i;
    hal_host_set_time_us(rig.now_us);
    for (i = 0; i < n; i++) {
        uint8_t b = hal_host_spi_transfer(mosi[i]);
        if (miso)
            miso[i] = b;
    }
}

uint8_t rig_spi_read1(void)
{
    uint8_t z = 0, b;
    rig_spi(&z, &b, 1);
    return b;
}

int rig_walk(int x, int y, int rot, int auto_)
{
    uint8_t payload[4], frame[8];
    size_t n;
    payload[0] = hw_unit_u8_from_hundredths((int16_t)x);
    payload[1] = hw_unit_u8_from_hundredths((int16_t)y);
    payload[2] = hw_unit_u8_from_hundredths((int16_t)rot);
    payload[3] = (uint8_t)auto_;
    frame[0] = 0;
    n = hw_encode(HW_ID_WALK, payload, 4, frame + 1, sizeof frame - 1);
    rig_spi(frame, NULL, n + 1);
    return rig_spi_read1() == HW_RAW_ACK;
}

size_t rig_request(uint8_t id, uint8_t *out, size_t cap)
{
    uint8_t frame[3] = {0, 0, id}, type, len, i;
    frame[1] = hw_type_byte(HW_ID_DATA_REQUEST, &id, 1);
    rig_spi(frame, NULL, 3);
    if (rig_spi_read1() != HW_RAW_ACK)
        return 0;
    type = rig_spi_read1();
    out[0] = type;
    if (!(type & 0x80)) {
        out[1] = rig_spi_read1();
        return 2;
    }
    len = rig_spi_read1();
    out[1] = len;
    for (i = 0; i < len && (size_t)i + 2 < cap; i++)
        out[2 + i] = rig_spi_read1();
    return (size_t)len + 2;
}
