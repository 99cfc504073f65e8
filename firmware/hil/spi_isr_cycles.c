/* spi_isr_cycles: runs a unit's real AVR image (build/firmware/<unit>.elf) under simavr, acts as
 * the SPI master at 25 kHz and measures the SPI interrupt in cycles.
 *
 *   spi_isr_cycles ELF F_CPU VECTORS [ROUNDS]
 *
 * It refuses a missing file and an image that is not for the ATmega1284P (ELF machine AVR,
 * architecture avr51, __stack at the 1284P's RAMEND 0x40FF), runs the image until the PC first
 * reaches the unit's main loop (sensor_poll or motor_poll), then clocks in the MOSI bytes of the
 * vector file's valid frames (a first phase with the 2016-form frames, a second with the v2-form
 * ones, ROUNDS times each): after each frame one byte for the ACK slot, after a data request
 * HW_MAX_LENGTH + 5 more to clock the reply out, then 1 ms of quiet. Bytes are back to back at
 * the byte period of 25 kHz SCK (320 us: 5120 cycles at 16 MHz).
 *
 * Per byte: the cycle the byte arrived (SPIF set, the simulator's SPI input), the cycle the SPI
 * vector was taken (entry), the cycle the interrupt wrote SPDR and the cycle of its RETI. The
 * budget for the SPDR load is the time from a byte's last SCK edge to the next byte's first
 * sampling edge, half an SCK period: 20 us, 320 cycles at 16 MHz, 160 at 8 MHz. A late load
 * (after that edge) would be a write collision on the chip, and the byte the master reads next
 * would not be the one the engine meant (firmware/common/hw_spi_slave.h: the byte loaded after
 * byte k goes out on MISO during byte k+1).
 *
 * Output, one "key value..." line each (bench/bench_hil.py and tests/test_avr_spi_budget.py read
 * them): unit, bytes, entry_to_spdr worst/median, arrival_to_spdr worst/median, entry_to_reti
 * worst/median, margin_min (budget - worst arrival_to_spdr), late (loads after the budget),
 * missed (bytes that arrived before the previous byte's load), then per transaction of the first
 * round of each phase "miso NAME HEX..." (what the master read while clocking it). With
 * HIL_PROFILE=1 also "profile FUNCTION CYCLES": the cycles per byte spent in each function while
 * the SPI interrupt ran, and "profile_worst FUNCTION CYCLES": those of the slowest run up to its load.
 *
 * Interrupt latency, from the main loop on: "irq_off_worst CYCLES cycles pc 0xPC FUNCTION+OFFSET"
 * is the longest stretch with the global interrupt flag clear outside any interrupt (the main
 * loop's critical sections), from the instruction that cleared it; "latency CAUSE worst CYCLES
 * cycles bytes N [at FUNCTION+OFFSET]" splits the SPI bytes by what held their interrupt off longest between
 * the byte's arrival and the vector's entry (CAUSE: another vector by name, "irq_off" with the
 * function where that critical section began, or "none": only the response and the instruction
 * under way), with the worst arrival-to-entry wait among them.
 * With HIL_WARMUP_MS=N the image runs N ms of main loop before the master starts (the motor unit
 * past its boot delay, servo scan and stand-up, so its walk commands step; the MISO then differs
 * from the host build's in its boot state). With HIL_LIDAR_US=W the harness also drives the LIDAR's PWM line (PD5) from the main loop on: a
 * pulse of W us every 10 ms (a distance of W/10 cm), so the sensor unit's pin-change interrupt
 * runs as on the robot (the replies then carry that distance: not the host build's MISO).
 * Exit status 0 when it ran, 2 on bad input. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "elf_image.h"

#include "avr_ioport.h"
#include "avr_spi.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_interrupts.h"
#include "sim_io.h"

#define SCK_HZ 25000u
#define SPI_VECTOR 19u      /* SPI_STC_vect on the ATmega1284P */
#define SPDR_ADDR 0x4Eu     /* SPDR in data space */
#define MAX_LENGTH 20u      /* HW_MAX_LENGTH of schemas/messages.json */
#define MAX_TX 64
#define MAX_TX_BYTES 64
#define MAX_SAMPLES 200000
#define N_VECTORS 64
#define CAUSE_NONE N_VECTORS       /* latency causes: 1..N_VECTORS-1 a vector, then these */
#define CAUSE_IRQ_OFF (N_VECTORS + 1)
#define N_CAUSES (N_VECTORS + 2)

typedef struct {
    char name[48];
    uint8_t mosi[MAX_TX_BYTES];
    unsigned n;
} tx_t;

static tx_t txs[2][MAX_TX];
static unsigned ntx[2];

static struct {
    avr_t *avr;
    avr_irq_t *spi_in;
    avr_cycle_count_t period, budget;
    /* the master's schedule: a flat list of bytes, each with the quiet cycles before it */
    uint8_t *bytes;
    avr_cycle_count_t *gap;
    int *tx_of;                    /* index into names, or -1 */
    unsigned nbytes, next;
    /* per byte */
    avr_cycle_count_t arrival, entry;
    int in_isr, loaded, pending_load;
    uint32_t n_entry, n_load;
    uint32_t *entry_to_spdr, *arrival_to_spdr, *entry_to_reti;
    uint32_t late, missed;
    uint32_t worst_entry_to_spdr;
    unsigned worst_byte;           /* the byte (index into bytes) of that worst case */
    uint8_t *miso;
    int done;
    /* interrupt latency: the longest main-loop stretch with I clear, and per SPI byte the cycles
     * between its arrival and the vector's entry by cause */
    int off_active, waiting;
    avr_cycle_count_t off_start, off_worst;
    uint32_t off_pc, off_worst_pc, wait_off_pc;
    uint32_t off_from, off_worst_from, wait_off_from;  /* hal_irq_save's caller */
    avr_cycle_count_t wait[N_CAUSES];
    avr_cycle_count_t cause_worst[N_CAUSES];
    uint32_t cause_bytes[N_CAUSES], cause_pc[N_CAUSES], cause_from[N_CAUSES];
} h;

static void die(const char *msg, const char *arg)
{
    fprintf(stderr, "spi_isr_cycles: %s%s%s\n", msg, arg ? ": " : "", arg ? arg : "");
    exit(2);
}

/* ---- the ELF: machine, architecture and the symbols we need, read with <elf.h> ---------- */
static uint32_t sym_vector, sym_poll;
static char poll_name[32];
/* the functions, for the profile (HIL_PROFILE=1: cycles spent in each function while the SPI
 * interrupt runs, per byte) */
#define MAX_FUNCS ELF_IMAGE_MAX_FUNCS
static struct func {
    char name[40];
    uint32_t addr, size;
    unsigned long long cycles;
    uint32_t run, worst_run;  /* this interrupt run's cycles, and those of the slowest run to SPDR */
} funcs[MAX_FUNCS];
static unsigned nfuncs;
static uint32_t profile_best;  /* entry->SPDR of the run kept in worst_run */

static struct func *func_at(uint32_t pc)
{
    unsigned i;
    for (i = 0; i < nfuncs; i++)
        if (pc >= funcs[i].addr && pc < funcs[i].addr + funcs[i].size)
            return &funcs[i];
    return NULL;
}

/* pc and, for a critical section opened by hal_irq_save (a leaf that pushes nothing), its caller */
static void print_func(uint32_t pc, uint32_t from)
{
    struct func *fn = func_at(pc);
    if (fn)
        printf(" %s+0x%x", fn->name, pc - fn->addr);
    else
        printf(" ?");
    if (from && (fn = func_at(from)) != NULL)
        printf(" from %s+0x%x", fn->name, from - fn->addr);
}

/* the return address on top of the stack (2 bytes, word address, high byte first) when pc is in
 * hal_irq_save, else 0 */
static uint32_t caller(uint32_t pc)
{
    struct func *fn = func_at(pc);
    uint16_t sp;
    if (!fn || strcmp(fn->name, "hal_irq_save"))
        return 0;
    sp = (uint16_t)(h.avr->data[0x5D] | (h.avr->data[0x5E] << 8));
    return 2u * (uint32_t)((h.avr->data[sp + 1u] << 8) | h.avr->data[sp + 2u]);
}

/* the ATmega1284P's vectors the units use, by number */
static const char *vector_name(unsigned v)
{
    static char buf[16];
    switch (v) {
    case 7: return "PCINT3";
    case 15: return "TIMER1_OVF";
    case 19: return "SPI_STC";
    case 20: return "USART0_RX";
    case 21: return "USART0_UDRE";
    case 22: return "USART0_TX";
    case 24: return "ADC";
    default: snprintf(buf, sizeof buf, "vector_%u", v); return buf;
    }
}

static int cmp_cycles(const void *a, const void *b)
{
    const struct func *x = a, *y = b;
    return x->cycles < y->cycles ? 1 : x->cycles > y->cycles ? -1 : 0;
}

static void check_elf(const char *path)
{
    elf_image img;
    char err[320];
    unsigned i;
    if (elf_image_read_unit(path, NULL, &img, err, sizeof err) != 0) {
        fprintf(stderr, "spi_isr_cycles: %s\n", err);
        exit(2);
    }
    for (i = 0; i < img.nfuncs && i < MAX_FUNCS; i++) {
        snprintf(funcs[i].name, sizeof funcs[i].name, "%s", img.funcs[i].name);
        funcs[i].addr = img.funcs[i].addr;
        funcs[i].size = img.funcs[i].size;
    }
    nfuncs = i;
    sym_vector = img.spi_vector;
    sym_poll = img.poll;
    snprintf(poll_name, sizeof poll_name, "%s", img.poll_name);
    elf_image_free(&img);
}

/* ---- the vector file: valid MOSI frames, 2016 form and v2 form ------------------------- */
static void read_vectors(const char *path)
{
    FILE *f = fopen(path, "r");
    char line[1024];
    if (!f)
        die("no such vector file", path);
    while (fgets(line, sizeof line, f)) {
        char *col[5], *p = line, *tok;
        unsigned c = 0, form;
        tx_t *t;
        if (line[0] == '#' || line[0] == '\n')
            continue;
        while (c < 5 && (col[c] = strsep(&p, "|")) != NULL)
            c++;
        if (c < 4)
            continue;
        if (!strstr(col[1], "mosi") || strncmp(col[3] + strspn(col[3], " "), "frame ", 6))
            continue;
        /* the form: the first byte after the 0x00 garbage bytes */
        form = 0;
        {
            char *q = col[2];
            unsigned v;
            int used;
            while (sscanf(q, "%x%n", &v, &used) == 1) {
                if (v != 0) {
                    form = v == 0xE5u;
                    break;
                }
                q += used;
            }
        }
        if (ntx[form] == MAX_TX)
            die("too many frames in", path);
        t = &txs[form][ntx[form]++];
        sscanf(col[0], "%47s", t->name);
        t->n = 0;
        for (tok = strtok(col[2], " \t"); tok; tok = strtok(NULL, " \t")) {
            if (t->n == MAX_TX_BYTES)
                die("frame too long in", path);
            t->mosi[t->n++] = (uint8_t)strtoul(tok, NULL, 16);
        }
        /* the ACK slot, then for a data request the reply */
        t->mosi[t->n++] = 0;
        if (strstr(col[3], "data_request")) {
            unsigned k;
            for (k = 0; k < MAX_LENGTH + 5u; k++)
                t->mosi[t->n++] = 0;
        }
    }
    fclose(f);
    if (!ntx[0] || !ntx[1])
        die("no 2016-form or no v2-form MOSI frames in", path);
}

/* ---- simavr hooks ---------------------------------------------------------------------- */
static void on_running(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (value) {
        unsigned i;
        for (i = 0; i < nfuncs; i++)
            funcs[i].run = 0;
        h.in_isr = 1;
        h.loaded = 0;
        h.entry = h.avr->cycle;
        if (h.pending_load)
            h.n_entry++;
        if (h.waiting) {
            unsigned c, best = CAUSE_NONE;
            avr_cycle_count_t total = h.entry - h.arrival;
            h.waiting = 0;
            for (c = 1; c < N_CAUSES; c++)
                if (c != CAUSE_NONE && h.wait[c] > h.wait[best])
                    best = c;
            h.cause_bytes[best]++;
            if (total > h.cause_worst[best]) {
                h.cause_worst[best] = total;
                h.cause_pc[best] = h.wait_off_pc;
                h.cause_from[best] = h.wait_off_from;
            }
        }
    } else if (h.in_isr) {
        h.in_isr = 0;
        if (h.pending_load && h.n_entry <= MAX_SAMPLES)
            h.entry_to_reti[h.n_entry - 1] = (uint32_t)(h.avr->cycle - h.entry);
        if (h.pending_load && !h.loaded)
            die("the SPI interrupt returned without loading SPDR", NULL);
        h.pending_load = 0;
    }
}

static void on_spdr_write(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)addr;
    (void)v;
    (void)param;
    if (!h.in_isr || !h.pending_load || h.loaded)
        return;
    h.loaded = 1;
    if (h.n_load < MAX_SAMPLES) {
        uint32_t a = (uint32_t)(avr->cycle - h.arrival);
        h.entry_to_spdr[h.n_load] = (uint32_t)(avr->cycle - h.entry);
        if (h.entry_to_spdr[h.n_load] > h.worst_entry_to_spdr) {
            unsigned i;
            h.worst_entry_to_spdr = h.entry_to_spdr[h.n_load];
            h.worst_byte = h.next - 1u;
            for (i = 0; i < nfuncs; i++)  /* the cycles up to the load, by function */
                funcs[i].worst_run = funcs[i].run;
            profile_best = h.worst_entry_to_spdr;
        }
        h.arrival_to_spdr[h.n_load] = a;
        if (a > h.budget)
            h.late++;
        h.n_load++;
    }
}

static void on_miso(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (h.next > 0)
        h.miso[h.next - 1] = (uint8_t)value;
}

static avr_cycle_count_t master_byte(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    if (h.next == h.nbytes) {
        h.done = 1;
        return 0;
    }
    if (h.pending_load)
        h.missed++;  /* the previous byte's interrupt has not loaded SPDR yet */
    h.arrival = avr->cycle;
    h.pending_load = 1;
    h.waiting = 1;
    memset(h.wait, 0, sizeof h.wait);
    h.wait_off_pc = h.off_active ? h.off_pc : 0;
    h.wait_off_from = h.off_active ? h.off_from : 0;
    h.next++;
    avr_raise_irq(h.spi_in, h.bytes[h.next - 1]);
    if (h.next == h.nbytes)
        return when + h.period * 4u;  /* let the last interrupt finish */
    return when + h.period + h.gap[h.next];
}

/* After one instruction (at pc, from cycle c0, in the context depth/off it began in): the main
 * loop's stretches with I clear, and the cycles an SPI byte waits, by what the CPU was doing. */
static void irq_watch(uint32_t pc, avr_cycle_count_t c0, int depth, int off)
{
    avr_cycle_count_t c1 = h.avr->cycle;
    int now_off = h.avr->interrupts.running_ptr == 0 && !h.avr->sreg[S_I];
    if (h.waiting) {
        unsigned cause = depth ? h.avr->interrupts.running[depth - 1]->vector
                               : off ? CAUSE_IRQ_OFF : CAUSE_NONE;
        avr_cycle_count_t from = c0 > h.arrival ? c0 : h.arrival;
        if (cause >= N_CAUSES)
            cause = CAUSE_NONE;
        if (c1 > from)
            h.wait[cause] += c1 - from;
    }
    if (now_off && !h.off_active) {
        h.off_active = 1;
        h.off_start = c0;
        h.off_pc = pc;
        h.off_from = caller(pc);
        if (h.waiting && !h.wait_off_pc) {
            h.wait_off_pc = pc;
            h.wait_off_from = h.off_from;
        }
    } else if (!now_off && h.off_active && h.avr->interrupts.running_ptr == 0) {
        h.off_active = 0;
        if (c1 - h.off_start > h.off_worst) {
            h.off_worst = c1 - h.off_start;
            h.off_worst_pc = h.off_pc;
            h.off_worst_from = h.off_from;
        }
    }
}

/* the LIDAR's PWM output on PD5: high for lidar_high cycles, low for the rest of 10 ms */
static avr_irq_t *lidar_pin;
static avr_cycle_count_t lidar_high, lidar_period;
static int lidar_level;

static avr_cycle_count_t lidar_edge(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)param;
    lidar_level = !lidar_level;
    avr_raise_irq(lidar_pin, (uint32_t)lidar_level);
    return when + (lidar_level ? lidar_high : lidar_period - lidar_high);
}

/* ---- the master's schedule ------------------------------------------------------------- */
static void add_byte(uint8_t b, avr_cycle_count_t gap, int tx)
{
    h.bytes[h.nbytes] = b;
    h.gap[h.nbytes] = gap;
    h.tx_of[h.nbytes] = tx;
    h.nbytes++;
}

static int cmp_u32(const void *a, const void *b)
{
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return x < y ? -1 : x > y;
}

static void stats(const char *key, uint32_t *v, uint32_t n)
{
    qsort(v, n, sizeof *v, cmp_u32);
    printf("%s worst %u median %u cycles\n", key, n ? v[n - 1] : 0, n ? v[n / 2] : 0);
}

int main(int argc, char **argv)
{
    elf_firmware_t fw;
    avr_cycle_count_t quiet;
    unsigned long f_cpu;
    unsigned rounds = argc > 4 ? (unsigned)atoi(argv[4]) : 8u, r, form, i, j, total = 0;
    uint32_t worst;
    const char *unit;
    int profile, st_depth, st_off;
    if (argc < 4)
        die("usage: spi_isr_cycles ELF F_CPU VECTORS [ROUNDS]", NULL);
    f_cpu = strtoul(argv[2], NULL, 10);
    if (f_cpu != 8000000ul && f_cpu != 16000000ul)
        die("F_CPU must be 8000000 or 16000000", argv[2]);
    check_elf(argv[1]);
    read_vectors(argv[3]);
    if (rounds < 1 || rounds > 100)
        die("ROUNDS must be 1..100", argv[4]);

    for (form = 0; form < 2; form++)
        for (i = 0; i < ntx[form]; i++)
            total += txs[form][i].n;
    total *= rounds;
    h.bytes = malloc(total);
    h.miso = calloc(total, 1);
    h.gap = malloc(total * sizeof *h.gap);
    h.tx_of = malloc(total * sizeof *h.tx_of);
    h.entry_to_spdr = malloc(MAX_SAMPLES * sizeof(uint32_t));
    h.arrival_to_spdr = malloc(MAX_SAMPLES * sizeof(uint32_t));
    h.entry_to_reti = malloc(MAX_SAMPLES * sizeof(uint32_t));
    if (!h.bytes || !h.miso || !h.gap || !h.tx_of || !h.entry_to_spdr || !h.arrival_to_spdr || !h.entry_to_reti)
        die("out of memory", NULL);
    h.period = (avr_cycle_count_t)(f_cpu / SCK_HZ * 8u);
    h.budget = (avr_cycle_count_t)(f_cpu / SCK_HZ / 2u);
    quiet = (avr_cycle_count_t)(f_cpu / 1000u);
    for (form = 0; form < 2; form++)
        for (r = 0; r < rounds; r++)
            for (i = 0; i < ntx[form]; i++)
                for (j = 0; j < txs[form][i].n; j++)
                    add_byte(txs[form][i].mosi[j], j == 0 ? quiet : 0,
                             r == 0 ? (int)(form * MAX_TX + i) : -1);

    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(argv[1], &fw) != 0)
        die("simavr cannot load", argv[1]);
    fw.frequency = (uint32_t)f_cpu;
    h.avr = avr_make_mcu_by_name("atmega1284p");
    if (!h.avr)
        die("this simavr has no atmega1284p core", NULL);
    avr_init(h.avr);
    h.avr->log = LOG_ERROR;
    avr_load_firmware(h.avr, &fw);
    {
        uint32_t flags = 0;
        avr_ioctl(h.avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);  /* no console, no sleeping on polls */
        avr_ioctl(h.avr, AVR_IOCTL_UART_SET_FLAGS('1'), &flags);
    }
    h.spi_in = avr_io_getirq(h.avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(h.avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_OUTPUT), on_miso, NULL);
    avr_irq_register_notify(avr_get_interrupt_irq(h.avr, SPI_VECTOR) + AVR_INT_IRQ_RUNNING, on_running, NULL);
    avr_register_io_write(h.avr, SPDR_ADDR, on_spdr_write, &h);

    /* boot: until the main loop (at most 2 s of simulated time) */
    while (h.avr->pc != sym_poll) {
        int st = avr_run(h.avr);
        if (st == cpu_Done || st == cpu_Crashed)
            die("the image stopped before its main loop", argv[1]);
        if (h.avr->cycle > 2u * f_cpu)
            die("the image did not reach its main loop within 2 s", poll_name);
    }
    printf("main_loop %s at cycle %llu\n", poll_name, (unsigned long long)h.avr->cycle);
    if (getenv("HIL_WARMUP_MS")) {
        avr_cycle_count_t until = h.avr->cycle + (avr_cycle_count_t)strtoul(getenv("HIL_WARMUP_MS"), NULL, 10) * (f_cpu / 1000u);
        while (h.avr->cycle < until) {
            int st = avr_run(h.avr);
            if (st == cpu_Done || st == cpu_Crashed)
                die("the image stopped in its warm-up", argv[1]);
        }
    }
    avr_cycle_timer_register(h.avr, quiet, master_byte, NULL);
    if (getenv("HIL_LIDAR_US")) {
        unsigned long w = strtoul(getenv("HIL_LIDAR_US"), NULL, 10);
        if (w < 10 || w > 9000)
            die("HIL_LIDAR_US must be 10..9000", getenv("HIL_LIDAR_US"));
        lidar_pin = avr_io_getirq(h.avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 5);
        lidar_high = (avr_cycle_count_t)(w * (f_cpu / 1000000ul));
        lidar_period = (avr_cycle_count_t)(f_cpu / 100u);
        avr_cycle_timer_register(h.avr, 997, lidar_edge, NULL);  /* out of step with the bytes */
    }
    profile = getenv("HIL_PROFILE") && !strcmp(getenv("HIL_PROFILE"), "1");
    st_depth = h.avr->interrupts.running_ptr;
    st_off = !h.avr->sreg[S_I];
    while (!h.done) {
        uint32_t pc = h.avr->pc;
        avr_cycle_count_t c = h.avr->cycle;
        int in = h.in_isr, st = avr_run(h.avr);
        if (st == cpu_Done || st == cpu_Crashed)
            die("the image stopped while the master clocked", argv[1]);
        if (profile && in) {
            struct func *fn = func_at(pc);
            if (fn) {
                fn->cycles += h.avr->cycle - c;
                fn->run += (uint32_t)(h.avr->cycle - c);
            }
        }
        irq_watch(pc, c, st_depth, st_off);
        st_depth = h.avr->interrupts.running_ptr;
        st_off = !h.avr->sreg[S_I];
    }
    if (h.off_active)
        irq_watch(0, h.avr->cycle, 0, 0);

    unit = strstr(argv[1], "motor") ? "motor" : strstr(argv[1], "sensor") ? "sensor" : "unknown";
    printf("unit %s f_cpu %lu isr 0x%x byte_period %llu budget %llu cycles\n", unit, f_cpu, sym_vector,
           (unsigned long long)h.period, (unsigned long long)h.budget);
    printf("bytes %u loads %u\n", h.nbytes, h.n_load);
    stats("entry_to_spdr", h.entry_to_spdr, h.n_load);
    stats("arrival_to_spdr", h.arrival_to_spdr, h.n_load);
    worst = h.n_load ? h.arrival_to_spdr[h.n_load - 1] : 0;
    stats("entry_to_reti", h.entry_to_reti, h.n_entry < MAX_SAMPLES ? h.n_entry : MAX_SAMPLES);
    printf("margin_min %ld cycles\n", (long)h.budget - (long)worst);
    printf("late %u\nmissed %u\n", h.late, h.missed);
    printf("irq_off_worst %llu cycles pc 0x%x", (unsigned long long)h.off_worst, h.off_worst_pc);
    print_func(h.off_worst_pc, h.off_worst_from);
    printf("\n");
    for (i = 1; i < N_CAUSES; i++) {
        if (!h.cause_bytes[i])
            continue;
        printf("latency %s worst %llu cycles bytes %u", i == CAUSE_NONE ? "none" : i == CAUSE_IRQ_OFF ? "irq_off" : vector_name(i),
               (unsigned long long)h.cause_worst[i], h.cause_bytes[i]);
        if (i == CAUSE_IRQ_OFF) {
            printf(" at");
            print_func(h.cause_pc[i], h.cause_from[i]);
        }
        printf("\n");
    }
    {
        /* the transaction and the position in it of the worst entry_to_spdr */
        unsigned b = h.worst_byte, first = b;
        int t;
        while (first > 0 && h.gap[first] == 0)
            first--;
        t = h.tx_of[first];
        for (i = 0; t < 0 && i < h.nbytes; i++)  /* a later round: find the same bytes in round 0 */
            if (h.gap[i] && h.tx_of[i] >= 0 && !memcmp(&h.bytes[i], &h.bytes[first], b - first + 1u))
                t = h.tx_of[i];
        printf("worst_byte %s byte %u mosi %02X\n", t >= 0 ? txs[t / MAX_TX][t % MAX_TX].name : "?", b - first,
               h.bytes[b]);
    }
    if (profile) {
        for (i = 0; i < nfuncs; i++)
            if (funcs[i].worst_run)
                printf("profile_worst %s %u cycles (of %u to the load)\n", funcs[i].name, funcs[i].worst_run,
                       profile_best);
        qsort(funcs, nfuncs, sizeof *funcs, cmp_cycles);
        for (i = 0; i < nfuncs && funcs[i].cycles; i++)
            printf("profile %s %.1f cycles per byte\n", funcs[i].name, (double)funcs[i].cycles / h.nbytes);
    }
    /* MISO of the first round's transactions: byte k of a transaction is read while the master
     * clocks MOSI byte k */
    for (i = 0; i < h.nbytes;) {
        int t = h.tx_of[i];
        if (t < 0) {
            i++;
            continue;
        }
        printf("miso %s", txs[t / MAX_TX][t % MAX_TX].name);
        for (j = 0; i < h.nbytes && h.tx_of[i] == t && (j == 0 || h.gap[i] == 0); i++, j++)
            printf(" %02X", h.miso[i]);
        printf("\n");
    }
    return 0;
}
