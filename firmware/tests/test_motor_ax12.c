/* AX-12 packets against schemas/vectors/ax12.txt (the builders and the status parser), the bus
 * transaction with its timeout over the host UART, and the init writes. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "ax12_bus.h"
#include "ax12_packet.h"
#include "hal_host_motor.h"
#include "hal_uart.h"
#include "servos.h"
#include "vectors.h"

static uint8_t pkt[HAL_UART_TX_CAP];

/* ---- schemas/vectors/ax12.txt (format in its header), shared with tests/test_ax12_vectors.py ---- */

#define AXV_MAX 128
#define AXV_BYTES 128

typedef struct {
    int line;
    char name[64];
    int status;            /* 0: instruction packet, 1: status packet */
    uint8_t bytes[AXV_BYTES];
    size_t n;
    char verdict[16];      /* ok | bad_checksum | bad_header | bad_length | truncated */
    int has_fields;
    unsigned id, error;    /* error: status packets */
    char instr[16];        /* instruction packets: the instruction's name */
    uint8_t params[AXV_BYTES];
    size_t np;
} axv_t;

static axv_t axv[AXV_MAX];
static size_t n_axv;
static char axv_path[512] = "schemas/vectors/ax12.txt";

static int hex_bytes(char *text, uint8_t *out, size_t *n)
{
    char *tok;
    *n = 0;
    for (tok = strtok(text, " "); tok; tok = strtok(NULL, " ")) {
        char *end;
        unsigned long b = strtoul(tok, &end, 16);
        if (*end || strlen(tok) != 2 || *n >= AXV_BYTES)
            return -1;
        out[(*n)++] = (uint8_t)b;
    }
    return 0;
}

static int axv_bad(int line, const char *why)
{
    fprintf(stderr, "%s:%d: %s\n", axv_path, line, why);
    return -1;
}

static int axv_parse(int lineno, char *line, axv_t *v)
{
    char *col[5], *p = line, *params, *tok;
    int i;
    for (i = 0; i < 5; i++) {
        col[i] = p;
        p = strchr(p, '|');
        if (p == NULL && i < 4)
            return axv_bad(lineno, "expected 5 columns separated by '|'");
        if (p)
            *p++ = '\0';
    }
    if (p)
        return axv_bad(lineno, "expected 5 columns separated by '|'");
    memset(v, 0, sizeof *v);
    v->line = lineno;
    snprintf(v->name, sizeof v->name, "%s", vec_trim(col[0]));
    if (strcmp(vec_trim(col[1]), "status") == 0)
        v->status = 1;
    else if (strcmp(vec_trim(col[1]), "instruction") != 0)
        return axv_bad(lineno, "packet column: expected instruction or status");
    if (hex_bytes(vec_trim(col[2]), v->bytes, &v->n) != 0)
        return axv_bad(lineno, "bytes column: expected two-digit hex bytes");
    snprintf(v->verdict, sizeof v->verdict, "%s", vec_trim(col[3]));
    if (strcmp(v->verdict, "ok") && strcmp(v->verdict, "bad_checksum") && strcmp(v->verdict, "bad_header") &&
        strcmp(v->verdict, "bad_length") && strcmp(v->verdict, "truncated"))
        return axv_bad(lineno, "verdict column: expected ok, bad_checksum, bad_header, bad_length or truncated");
    p = vec_trim(col[4]);
    if (!*p)
        return strcmp(v->verdict, "ok") && strcmp(v->verdict, "bad_checksum") ? 0 : axv_bad(lineno, "fields missing");
    params = strstr(p, "params=");
    if (!params)
        return axv_bad(lineno, "fields column: expected params=");
    *params = '\0';
    if (hex_bytes(params + 7, v->params, &v->np) != 0)
        return axv_bad(lineno, "params: expected two-digit hex bytes");
    for (tok = strtok(p, " "); tok; tok = strtok(NULL, " ")) {
        if (sscanf(tok, "id=%u", &v->id) == 1 && v->id <= 0xFFu)
            v->has_fields |= 1;
        else if (!v->status && sscanf(tok, "instr=%15s", v->instr) == 1)
            v->has_fields |= 2;
        else if (v->status && sscanf(tok, "error=%u", &v->error) == 1 && v->error <= 0xFFu)
            v->has_fields |= 2;
        else
            return axv_bad(lineno, "fields column: expected id=, then instr= (instruction) or error= (status)");
    }
    return v->has_fields == 3 ? 0 : axv_bad(lineno, "fields column: id and instr/error needed");
}

static int axv_load(void)
{
    char line[1024];
    int lineno = 0;
    FILE *f = fopen(axv_path, "r");
    if (!f) {
        fprintf(stderr, "%s: cannot open\n", axv_path);
        return -1;
    }
    while (fgets(line, sizeof line, f)) {
        char *s = vec_trim(line);
        lineno++;
        if (!*s || *s == '#')
            continue;
        if (n_axv == AXV_MAX || axv_parse(lineno, s, &axv[n_axv]) != 0) {
            if (n_axv == AXV_MAX)
                axv_bad(lineno, "too many lines");
            fclose(f);
            return -1;
        }
        n_axv++;
    }
    fclose(f);
    return n_axv ? 0 : axv_bad(lineno, "no vectors");
}

/* the bytes of one line, by packet kind and name (tests take packets from the file, not by hand) */
static const uint8_t *axv_bytes(const char *packet, const char *name, size_t *n)
{
    size_t i;
    int status = strcmp(packet, "status") == 0;
    for (i = 0; i < n_axv; i++)
        if (axv[i].status == status && strcmp(axv[i].name, name) == 0) {
            *n = axv[i].n;
            return axv[i].bytes;
        }
    fail_msg("no %s vector %s in %s", packet, name, axv_path);
    return NULL;
}

static uint8_t instr_code(const axv_t *v)
{
    static const struct { const char *name; uint8_t code; } codes[] = {
        {"ping", HW_AX12_INSTR_PING}, {"read", HW_AX12_INSTR_READ}, {"write", HW_AX12_INSTR_WRITE},
        {"reg_write", HW_AX12_INSTR_REG_WRITE}, {"action", HW_AX12_INSTR_ACTION},
        {"reset", 0x06u}, {"sync_write", HW_AX12_INSTR_SYNC_WRITE}};
    size_t i;
    for (i = 0; i < sizeof codes / sizeof codes[0]; i++)
        if (strcmp(v->instr, codes[i].name) == 0)
            return codes[i].code;
    fail_msg("ax12.txt:%d %s: unknown instruction %s", v->line, v->name, v->instr);
    return 0;
}

/* the line's packet from the builder the firmware uses for that instruction, into cap bytes */
static uint8_t build(const axv_t *v, uint8_t *out, uint8_t cap)
{
    const uint8_t *p = v->params;
    uint8_t n = (uint8_t)v->np, code = instr_code(v);
    if (code == HW_AX12_INSTR_PING && n == 0u)
        return ax12_ping(out, cap, (uint8_t)v->id);
    if (code == HW_AX12_INSTR_READ && n == 2u)
        return ax12_read(out, cap, (uint8_t)v->id, p[0], p[1]);
    if (code == HW_AX12_INSTR_WRITE && n >= 1u)
        return ax12_write(out, cap, (uint8_t)v->id, p[0], p + 1, (uint8_t)(n - 1u));
    if (code == HW_AX12_INSTR_SYNC_WRITE && v->id == HW_AX12_BROADCAST_ID && n >= 2u &&
        (n - 2u) % (p[1] + 1u) == 0u) {
        uint8_t ids[AXV_BYTES], data[AXV_BYTES], count = (uint8_t)((n - 2u) / (p[1] + 1u)), i, j;
        for (i = 0; i < count; i++) {
            ids[i] = p[2u + i * (p[1] + 1u)];
            for (j = 0; j < p[1]; j++)
                data[i * p[1] + j] = p[3u + i * (p[1] + 1u) + j];
        }
        return ax12_sync_write(out, cap, p[0], p[1], ids, data, count);
    }
    return ax12_packet(out, cap, (uint8_t)v->id, code, p, n);
}

static void test_vectors_instruction_packets_from_the_builders(void **state)
{
    size_t i, checked = 0;
    (void)state;
    for (i = 0; i < n_axv; i++) {
        const axv_t *v = &axv[i];
        uint8_t n;
        if (v->status || strcmp(v->verdict, "ok") != 0)
            continue;
        memset(pkt, 0xAA, sizeof pkt);
        n = build(v, pkt, sizeof pkt);
        if (n != v->n || memcmp(pkt, v->bytes, v->n) != 0)
            fail_msg("ax12.txt:%d %s: the builder gives %u bytes, not the line's %u (or other bytes)",
                     v->line, v->name, n, (unsigned)v->n);
        if (build(v, pkt, (uint8_t)(v->n - 1u)) != 0u)
            fail_msg("ax12.txt:%d %s: built into one byte too few", v->line, v->name);
        checked++;
    }
    assert_true(checked > 0);
}

static const char *rx_name(ax12_rx_t v)
{
    switch (v) {
    case AX12_RX_PACKET: return "ok";
    case AX12_RX_BAD_CHECKSUM: return "bad_checksum";
    case AX12_RX_BAD_HEADER: return "bad_header";
    case AX12_RX_BAD_LENGTH: return "bad_length";
    default: return "truncated";
    }
}

static void test_vectors_status_packets_through_the_parser(void **state)
{
    size_t i, k, checked = 0;
    (void)state;
    for (i = 0; i < n_axv; i++) {
        const axv_t *v = &axv[i];
        ax12_status_t p;
        ax12_rx_t r = AX12_RX_MORE;
        if (!v->status)
            continue;
        ax12_status_reset(&p);
        for (k = 0; k < v->n && r == AX12_RX_MORE; k++)
            r = ax12_status_feed(&p, v->bytes[k]);
        if (strcmp(rx_name(r), v->verdict) != 0)
            fail_msg("ax12.txt:%d %s: the parser says %s, the line %s", v->line, v->name, rx_name(r), v->verdict);
        if (!v->has_fields)
            continue;
        /* a whole packet: the verdict comes at its last byte, never earlier */
        if (k != v->n || p.id != v->id || p.error != v->error || ax12_status_param_count(&p) != v->np ||
            memcmp(p.params, v->params, v->np) != 0)
            fail_msg("ax12.txt:%d %s: verdict at byte %u of %u, id %u error %u with %u params: not the line's",
                     v->line, v->name, (unsigned)k, (unsigned)v->n, p.id, p.error, ax12_status_param_count(&p));
        checked++;
    }
    assert_true(checked > 0);
}

/* ---- the bus over the host UART ---- */

static ax12_bus_t bus;
static uint64_t now;

static int setup_bus(void **state)
{
    (void)state;
    now = 1000;
    hal_host_set_time_us(now);
    hal_uart_init();
    ax12_bus_init(&bus);
    return 0;
}

static void advance(uint32_t us)
{
    now += us;
    hal_host_set_time_us(now);
}

static void start_temperature_read(void)
{
    uint8_t n = ax12_read(pkt, sizeof pkt, 1, HW_AX12_ADDR_PRESENT_TEMPERATURE, 1), out[16];
    assert_true(ax12_bus_transact(&bus, pkt, n, 1, 1, 0, (uint32_t)now));
    assert_int_equal(hal_host_uart_take_tx(out, sizeof out), n);
    assert_memory_equal(out, pkt, n);
}

static void test_turnaround_only_after_the_last_byte_left(void **state)
{
    size_t n;
    const uint8_t *status = axv_bytes("status", "manual_status_temperature_32_id1", &n);
    (void)state;
    start_temperature_read();
    assert_false(hal_host_uart_receiving());
    advance(79); /* 8 bytes take 80 us at 1 Mbaud */
    assert_false(hal_host_uart_receiving());
    hal_host_uart_put_rx(status, (uint16_t)n); /* lost: the buffer still points out */
    assert_int_equal(hal_host_uart_dropped(), n);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_BUSY);
    advance(1);
    assert_true(hal_host_uart_receiving());
    assert_false(ax12_bus_transact(&bus, pkt, 8, 1, 1, 0, (uint32_t)now)); /* one at a time */
}

static void test_good_reply_completes_the_read(void **state)
{
    size_t n;
    const uint8_t *status = axv_bytes("status", "manual_status_temperature_32_id1", &n);
    (void)state;
    start_temperature_read();
    advance(600);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_BUSY);
    hal_host_uart_put_rx(status, (uint16_t)n);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_OK);
    assert_int_equal(ax12_bus_reply(&bus)->params[0], 0x20);
    assert_true(ax12_bus_idle(&bus));
}

static void test_missing_reply_times_out_on_micros(void **state)
{
    (void)state;
    start_temperature_read();
    advance(80 + HW_MOTOR_STATUS_TIMEOUT_US - 1);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_BUSY);
    advance(1);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_TIMEOUT);
}

static void test_timeout_is_right_across_the_micros_wrap(void **state)
{
    (void)state;
    now = 0xFFFFFF00ull;
    hal_host_set_time_us(now);
    start_temperature_read();
    advance(1000); /* hal_micros wrapped */
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_BUSY);
    advance(HW_MOTOR_STATUS_TIMEOUT_US);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_TIMEOUT);
}

static void test_bad_checksum_wrong_id_and_truncation_are_bad(void **state)
{
    size_t n_sum, n_other, n_trunc;
    const uint8_t *bad_sum = axv_bytes("status", "bad_checksum_temperature", &n_sum);
    const uint8_t *other_id = axv_bytes("status", "status_temperature_32_id2", &n_other);
    const uint8_t *truncated = axv_bytes("status", "truncated_after_length", &n_trunc);
    (void)state;
    start_temperature_read();
    advance(200);
    hal_host_uart_put_rx(bad_sum, (uint16_t)n_sum);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_BAD);
    start_temperature_read();
    advance(200);
    hal_host_uart_put_rx(other_id, (uint16_t)n_other);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_BAD);
    start_temperature_read();
    advance(200);
    hal_host_uart_put_rx(truncated, (uint16_t)n_trunc);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_BUSY);
    advance(HW_MOTOR_STATUS_TIMEOUT_US);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_BAD);
}

static void test_listening_out_the_window_sees_a_second_servo(void **state)
{
    size_t na, nb;
    const uint8_t *a = axv_bytes("status", "manual_status_temperature_32_id1", &na);
    const uint8_t *b = axv_bytes("status", "status_temperature_33_id1", &nb);
    uint8_t n = ax12_read(pkt, sizeof pkt, 1, HW_AX12_ADDR_PRESENT_TEMPERATURE, 1);
    (void)state;
    assert_true(ax12_bus_transact(&bus, pkt, n, 1, 1, 1, (uint32_t)now));
    advance(200);
    hal_host_uart_put_rx(a, (uint16_t)na);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_BUSY); /* waits out the window */
    hal_host_uart_put_rx(b, (uint16_t)nb);
    advance(HW_MOTOR_STATUS_TIMEOUT_US);
    assert_int_equal(ax12_bus_poll(&bus, (uint32_t)now), BUS_BAD);
}

/* ---- init writes ---- */

static size_t run_job(servos_t *s, servo_job_t job, uint8_t *log, size_t cap)
{
    size_t n = 0;
    int i;
    assert_true(servos_start(s, job));
    for (i = 0; i < 20000 && !servos_idle(s); i++) {
        (void)servos_poll(s, (uint32_t)now, (uint32_t)(now / 1000));
        n += hal_host_uart_take_tx(log + n, (uint16_t)(cap - n));
        advance(50);
    }
    assert_true(servos_idle(s));
    return n;
}

static void test_configure_writes_the_right_addresses_low_byte_first(void **state)
{
    static servos_t s;
    uint8_t log[256], expect[32];
    const uint8_t level = 1, delay = HW_MOTOR_RETURN_DELAY_US / 2u, limits[] = {0x00, 0x00, 0xFF, 0x03}, compliance[] = {1, 1, 32, 32};
    const uint8_t speed[] = {0xC8, 0x00};
    size_t n, pos = 0, k;
    (void)state;
    servos_init(&s);
    servos_set_speed(&s, 200);
    n = run_job(&s, JOB_CONFIGURE, log, sizeof log);
    k = ax12_write(expect, sizeof expect, 0xFE, 0x10, &level, 1);
    assert_memory_equal(log + pos, expect, k);
    pos += k;
    k = ax12_write(expect, sizeof expect, 0xFE, 0x05, &delay, 1);
    assert_memory_equal(log + pos, expect, k);  /* the return delay, 2 us a unit */
    pos += k;
    k = ax12_write(expect, sizeof expect, 0xFE, 0x06, limits, 4);
    assert_memory_equal(log + pos, expect, k);  /* CCW limit 1023 as FF 03, not 2016's 03 FF */
    pos += k;
    k = ax12_write(expect, sizeof expect, 0xFE, 0x1A, compliance, 4);
    assert_memory_equal(log + pos, expect, k);  /* margins and slopes from 0x1A, not into 0x1E */
    pos += k;
    k = ax12_write(expect, sizeof expect, 0xFE, 0x20, speed, 2);
    assert_memory_equal(log + pos, expect, k);
    pos += k;
    assert_int_equal(n, pos);
}

static void test_speed_is_clamped_as_in_2016(void **state)
{
    static servos_t s;
    (void)state;
    servos_init(&s);
    servos_set_speed(&s, 0);
    assert_int_equal(s.speed, 1);
    servos_set_speed(&s, 1023);
    assert_int_equal(s.speed, 511);
}

static void test_sweep_reads_every_id_and_counts_timeouts(void **state)
{
    static servos_t s;
    uint8_t log[512];
    size_t n, i;
    int seen[19] = {0};
    (void)state;
    servos_init(&s);
    n = run_job(&s, JOB_SWEEP, log, sizeof log);
    for (i = 0; i + 8 <= n; i += 8) {
        assert_int_equal(log[i + 4], HW_AX12_INSTR_READ);
        assert_int_equal(log[i + 5], HW_AX12_ADDR_PRESENT_POSITION);
        seen[log[i + 2]]++;
    }
    for (i = 1; i <= 18; i++)
        assert_int_equal(seen[i], 1);
    assert_int_equal(s.rx_timeouts, 18);
    assert_int_equal(s.answering, 0);
}

/* argv[1]: schemas/vectors/frames.txt (every host test gets it); ax12.txt sits beside it */
int main(int argc, char **argv)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_vectors_instruction_packets_from_the_builders),
        cmocka_unit_test(test_vectors_status_packets_through_the_parser),
        cmocka_unit_test_setup(test_turnaround_only_after_the_last_byte_left, setup_bus),
        cmocka_unit_test_setup(test_good_reply_completes_the_read, setup_bus),
        cmocka_unit_test_setup(test_missing_reply_times_out_on_micros, setup_bus),
        cmocka_unit_test_setup(test_timeout_is_right_across_the_micros_wrap, setup_bus),
        cmocka_unit_test_setup(test_bad_checksum_wrong_id_and_truncation_are_bad, setup_bus),
        cmocka_unit_test_setup(test_listening_out_the_window_sees_a_second_servo, setup_bus),
        cmocka_unit_test_setup(test_configure_writes_the_right_addresses_low_byte_first, setup_bus),
        cmocka_unit_test(test_speed_is_clamped_as_in_2016),
        cmocka_unit_test_setup(test_sweep_reads_every_id_and_counts_timeouts, setup_bus),
    };
    if (argc > 1) {
        const char *slash = strrchr(argv[1], '/');
        int dir = slash ? (int)(slash - argv[1]) + 1 : 0;
        snprintf(axv_path, sizeof axv_path, "%.*sax12.txt", dir, argv[1]);
    }
    if (axv_load() != 0)
        return 1;
    return cmocka_run_group_tests_name("motor_ax12", tests, NULL, NULL);
}
