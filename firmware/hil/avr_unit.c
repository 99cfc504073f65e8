/* avr_unit: the real AVR images under simavr, with the board's wires modelled (avr_unit.h). */
#include "avr_unit.h"
#include "elf_image.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "avr_adc.h"
#include "avr_ioport.h"
#include "avr_spi.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_interrupts.h"
#include "sim_io.h"

/* ATmega1284P, data-space addresses */
#define RAMEND_1284P ELF_IMAGE_RAMEND_1284P
#define A_DDRD 0x2Au
#define A_PORTD 0x2Bu
#define A_SPCR 0x4Cu
#define SPE_BIT 6u
#define A_SPDR 0x4Eu
#define A_UCSR0A 0xC0u
#define A_UCSR0B 0xC1u
#define TXC_BIT 6u          /* TXC0 in UCSR0A, TXCIE0 in UCSR0B */
#define RXEN0_BIT 4u
#define DIR_BIT 2u          /* PD2: the AX-12 buffer's direction, high = receive */
#define SPI_VECTOR 19u
#define N_VECTORS 35u
#define PAINT 0xC5u
#define HIST 4096u          /* cycle histograms: exact medians up to 4095 cycles (the main loop's: to 64 cycles) */
#define HANG_MS 250u        /* a main loop that does not come round for this long has hung */
#define MAX_SPI 4096u
#define UART_Q 512u

static const char *const vector_names[N_VECTORS] = {
    "RESET", "INT0", "INT1", "INT2", "PCINT0", "PCINT1", "PCINT2", "PCINT3", "WDT", "TIMER2_COMPA",
    "TIMER2_COMPB", "TIMER2_OVF", "TIMER1_CAPT", "TIMER1_COMPA", "TIMER1_COMPB", "TIMER1_OVF",
    "TIMER0_COMPA", "TIMER0_COMPB", "TIMER0_OVF", "SPI_STC", "USART0_RX", "USART0_UDRE", "USART0_TX",
    "ANALOG_COMP", "ADC", "EE_READY", "TWI", "SPM_READY", "USART1_RX", "USART1_UDRE", "USART1_TX",
    "TIMER3_CAPT", "TIMER3_COMPA", "TIMER3_COMPB", "TIMER3_OVF"};

typedef struct {
    uint32_t counts[HIST];
    uint64_t n;
    uint32_t worst;
    uint32_t shift;  /* bucket i holds values in [i << shift, (i + 1) << shift) */
} hist_t;

typedef struct {
    uint8_t byte;
    avr_cycle_count_t start, end;
} uart_item_t;

struct func {
    char name[40];
    uint32_t addr, size;
    uint32_t iter, worst_iter;  /* profile: cycles in this main-loop iteration, in the slowest one */
};

struct vec_stat {
    hist_t h;
    avr_cycle_count_t entry;
    int running;
};

/* the longest stretch the main loop ran with interrupts off */
struct irq_off {
    avr_cycle_count_t since;
    uint32_t since_pc, worst, worst_pc;
    int off;
};

struct avr_unit {
    avr_t *avr;
    char unit[8];
    int motor;
    uint32_t f_cpu, mhz;
    char fault[320];
    /* time: ns = base_ns + (cycle - base_cycle) * 1000 / mhz */
    uint64_t base_ns;
    avr_cycle_count_t base_cycle;
    /* symbols */
    uint32_t sym_poll, sym_end, codeend;
    struct func *funcs;
    unsigned nfuncs;
    int booted, resetting;
    avr_cycle_count_t last_poll;
    hist_t loop;
    struct vec_stat vec[N_VECTORS];
    int nesting;
    struct irq_off cli;
    int profile;  /* HIL_PROFILE=1: cycles by function in the slowest main-loop iteration */
    /* SPI master */
    struct {
        avr_irq_t *in;
        int active, awaiting, in_byte;
        uint8_t shift_out;
        uint8_t mosi[MAX_SPI], miso[MAX_SPI];
        uint16_t n, k;
        int phase; /* 0: next event is byte k's first sampling edge, 1: byte k's end */
        uint64_t t0_ns, byte_ns_num, end_ns;
        uint32_t hz, gap_ns;
        avr_cycle_count_t arrival, deadline, nominal;
        uint64_t bytes, late, collisions, unanswered;
        int64_t margin_min;
        hist_t arrival_to_spdr;
        uint32_t budget_cycles;
    } spi;
    /* USART0 */
    struct {
        avr_irq_t *in;
        avr_uart_t *port;  /* simavr's USART0, for its TXC vector */
        uint64_t txc_raised;
        uint64_t replies_late;  /* a servo's answer put after its first byte was due */
        avr_cycle_count_t byte_cycles, line_free;
        uart_item_t tx[UART_Q], rx[UART_Q];
        unsigned tx_head, tx_n, rx_head, rx_n;
        uint8_t out[UART_Q];
        uint64_t out_ns[UART_Q];
        unsigned out_n;
        uint64_t sent, tx_lost, received, rx_lost, overflow;
    } uart;
    avr_irq_t *adc;
    unsigned stack_min_free;
};

/* ---- time ---------------------------------------------------------------------------------- */
static avr_cycle_count_t cycle_at(const avr_unit *u, uint64_t t_ns)
{
    uint64_t d = t_ns > u->base_ns ? t_ns - u->base_ns : 0;
    return u->base_cycle + (d * u->mhz + 999u) / 1000u;
}

static uint64_t ns_at(const avr_unit *u, avr_cycle_count_t c)
{
    return u->base_ns + (uint64_t)(c - u->base_cycle) * 1000u / u->mhz;
}

static void at_cycle(avr_unit *u, avr_cycle_count_t when, avr_cycle_timer_t fn)
{
    avr_cycle_count_t now = u->avr->cycle;
    avr_cycle_timer_register(u->avr, when > now ? when - now : 1, fn, u);
}

static void hist_add(hist_t *h, uint32_t v)
{
    uint32_t i = v >> h->shift;
    h->counts[i < HIST ? i : HIST - 1]++;
    h->n++;
    if (v > h->worst)
        h->worst = v;
}

static uint32_t hist_median(const hist_t *h)
{
    uint64_t seen = 0;
    unsigned i;
    for (i = 0; i < HIST; i++) {
        seen += h->counts[i];
        if (seen * 2 > h->n)
            return i << h->shift;
    }
    return 0;
}

static struct func *func_of(const avr_unit *u, uint32_t pc)
{
    unsigned lo = 0, hi = u->nfuncs;  /* funcs sorted by address */
    while (lo < hi) {
        unsigned mid = (lo + hi) / 2u;
        if (pc < u->funcs[mid].addr)
            hi = mid;
        else if (pc >= u->funcs[mid].addr + u->funcs[mid].size)
            lo = mid + 1u;
        else
            return &u->funcs[mid];
    }
    return NULL;
}

static const char *func_at(const avr_unit *u, uint32_t pc)
{
    const struct func *f = func_of(u, pc);
    return f ? f->name : "outside any function";
}

static void set_fault(avr_unit *u, const char *what)
{
    if (u->fault[0])
        return;
    snprintf(u->fault, sizeof u->fault, "%s unit: %s at PC 0x%04x (%s) at %.6f s of simulated time", u->unit, what,
             (unsigned)u->avr->pc, func_at(u, u->avr->pc), (double)ns_at(u, u->avr->cycle) * 1e-9);
}

/* ---- simavr's log: errors of a unit become its fault, the rest is dropped ---------------------- */
#define MAX_UNITS 64
static avr_unit *units[MAX_UNITS];

static void logger(avr_t *avr, const int level, const char *fmt, va_list ap)
{
    char msg[200];
    unsigned i;
    size_t n;
    if (!avr || level > LOG_ERROR)
        return;
    vsnprintf(msg, sizeof msg, fmt, ap);
    n = strlen(msg);
    while (n && (msg[n - 1] == '\n' || msg[n - 1] == ' '))
        msg[--n] = 0;
    for (i = 0; i < MAX_UNITS; i++)
        if (units[i] && units[i]->avr == avr) {
            /* simavr's own words for a bad opcode or a crash; an RX overrun is counted, not fatal */
            if (strstr(msg, "overrun"))
                units[i]->uart.overflow++;
            else {
                char what[240];
                const char *m = msg;
                char clean[200];
                size_t k = 0;
                for (; *m && k + 1 < sizeof clean; m++) {  /* without colour codes and line ends */
                    if (*m == '\x1b') {
                        const char *e = strchr(m, 'm');
                        if (!e)
                            break;
                        m = e;
                    } else if (*m != '\n' && *m != '\r') {
                        clean[k++] = *m;
                    }
                }
                while (k && clean[k - 1] == ' ')
                    k--;
                clean[k] = 0;
                snprintf(what, sizeof what, "simavr reports \"%s\"", clean);
                set_fault(units[i], what);
            }
        }
}

/* ---- the ELF: what it is for, and the symbols the harness needs --------------------------------- */
static int read_symbols(avr_unit *u, const char *path, char *err, size_t err_len)
{
    elf_image img;
    unsigned i;
    if (elf_image_read_unit(path, u->unit, &img, err, err_len) != 0)
        return -1;
    if (!img.end || img.end > RAMEND_1284P) {
        snprintf(err, err_len, "%s: no _end symbol (the end of .bss) in its symbols", path);
        elf_image_free(&img);
        return -1;
    }
    u->funcs = calloc(img.nfuncs ? img.nfuncs : 1u, sizeof *u->funcs);
    if (!u->funcs) {
        snprintf(err, err_len, "out of memory");
        elf_image_free(&img);
        return -1;
    }
    for (i = 0; i < img.nfuncs; i++) {  /* sorted by address, as func_of wants them */
        snprintf(u->funcs[i].name, sizeof u->funcs[i].name, "%s", img.funcs[i].name);
        u->funcs[i].addr = img.funcs[i].addr;
        u->funcs[i].size = img.funcs[i].size;
    }
    u->nfuncs = img.nfuncs;
    u->sym_poll = img.poll;
    u->sym_end = img.end;
    elf_image_free(&img);
    return 0;
}

/* ---- interrupts, the main loop, the stack ---------------------------------------------------- */
static void on_running(avr_unit *u, unsigned v, uint32_t value)
{
    struct vec_stat *s = &u->vec[v];
    if (value) {
        s->entry = u->avr->cycle;
        s->running = 1;
        u->nesting++;
    } else if (s->running) {
        s->running = 0;
        u->nesting--;
        hist_add(&s->h, (uint32_t)(u->avr->cycle - s->entry));
    }
}

/* simavr calls a notify with one param; each vector gets a small record pointing back */
struct vec_hook {
    avr_unit *u;
    unsigned v;
};

static void on_running_hook(avr_irq_t *irq, uint32_t value, void *param)
{
    struct vec_hook *h = param;
    (void)irq;
    on_running(h->u, h->v, value);
}

static void paint_stack(avr_unit *u)
{
    unsigned a;
    for (a = u->sym_end; a <= RAMEND_1284P; a++)
        u->avr->data[a] = PAINT;
}

static unsigned stack_free(const avr_unit *u)
{
    unsigned a = u->sym_end;
    while (a <= RAMEND_1284P && u->avr->data[a] == PAINT)
        a++;
    return a - u->sym_end;
}

/* ---- SPI master ------------------------------------------------------------------------------- */
static uint64_t byte_start_ns(const avr_unit *u, unsigned k)
{
    return u->spi.t0_ns + (uint64_t)k * 8u * 1000000000u / u->spi.hz + (uint64_t)k * u->spi.gap_ns;
}

static uint64_t byte_end_ns(const avr_unit *u, unsigned k)
{
    return u->spi.t0_ns + (uint64_t)(k + 1u) * 8u * 1000000000u / u->spi.hz + (uint64_t)k * u->spi.gap_ns;
}

static uint64_t first_sample_ns(const avr_unit *u, unsigned k)
{
    return byte_start_ns(u, k) + 500000000u / u->spi.hz;
}

static avr_cycle_count_t spi_event(avr_t *avr, avr_cycle_count_t when, void *param);

static void spi_schedule(avr_unit *u)
{
    uint64_t t = u->spi.phase == 0 ? first_sample_ns(u, u->spi.k) : byte_end_ns(u, u->spi.k);
    at_cycle(u, cycle_at(u, t), spi_event);
}

static avr_cycle_count_t spi_event(avr_t *avr, avr_cycle_count_t when, void *param)
{
    avr_unit *u = param;
    unsigned k = u->spi.k;
    (void)when;
    if (!u->spi.active)
        return 0;
    if (u->spi.phase == 0) {
        /* the first sampling edge: the shift register's MSB is on MISO, and from here on until the
         * byte ends an SPDR write collides */
        u->spi.miso[k] = u->spi.shift_out;
        u->spi.in_byte = 1;
        u->spi.phase = 1;
    } else {
        uint8_t b = u->spi.mosi[k];
        u->spi.in_byte = 0;
        if (u->spi.awaiting)
            u->spi.late++;  /* the previous byte's answer never came in time for this byte */
        /* the received byte stays in the shift register: unless SPDR is written before the next
         * byte starts, it goes back out */
        u->spi.bytes++;
        if (avr->data[A_SPCR] & (1u << SPE_BIT)) {
            u->spi.shift_out = b;
            u->spi.arrival = avr->cycle;
            u->spi.awaiting = 1;
            u->spi.nominal = avr->cycle + u->spi.budget_cycles;
            u->spi.deadline = k + 1u < u->spi.n ? cycle_at(u, first_sample_ns(u, k + 1u)) : (avr_cycle_count_t)-1;
            avr_raise_irq(u->spi.in, b);
        } else {
            /* the SPI is not on yet (the unit is booting): nothing answers, MISO floats */
            u->spi.unanswered++;
            u->spi.shift_out = 0xFFu;
            u->spi.awaiting = 0;
        }
        u->spi.k++;
        u->spi.phase = 0;
        if (u->spi.k == u->spi.n) {
            u->spi.active = 0;
            return 0;
        }
    }
    spi_schedule(u);
    return 0;
}

static void on_spdr_write(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    avr_unit *u = param;
    avr_cycle_count_t now = avr->cycle;
    (void)addr;
    if (u->spi.awaiting) {
        int64_t margin = (int64_t)u->spi.nominal - (int64_t)now;
        u->spi.awaiting = 0;
        hist_add(&u->spi.arrival_to_spdr, (uint32_t)(now - u->spi.arrival));
        if (margin < u->spi.margin_min)
            u->spi.margin_min = margin;
        if (now <= u->spi.deadline)
            u->spi.shift_out = v;
        else
            u->spi.late++;  /* after the next byte's first sampling edge: a write collision */
    } else if (u->spi.in_byte) {
        u->spi.collisions++;
    } else {
        u->spi.shift_out = v;
    }
}

int hil_spi_begin(avr_unit *u, uint64_t t0_ns, uint32_t hz, uint32_t gap_ns, const uint8_t *mosi, uint16_t n)
{
    if (u->spi.active || n == 0 || n > MAX_SPI || hz == 0)
        return -1;
    memcpy(u->spi.mosi, mosi, n);
    memset(u->spi.miso, 0, n);
    u->spi.n = n;
    u->spi.k = 0;
    u->spi.phase = 0;
    u->spi.hz = hz;
    u->spi.gap_ns = gap_ns;
    u->spi.t0_ns = t0_ns;
    u->spi.active = 1;
    u->spi.end_ns = byte_end_ns(u, n - 1u);
    /* half an SCK period plus the gap: the time a slave has to load its answer */
    u->spi.budget_cycles = (uint32_t)(((uint64_t)500000000u / hz + gap_ns) * u->mhz / 1000u);
    if (u->spi.awaiting)  /* the answer to the last byte of the previous transfer is still to come */
        u->spi.deadline = cycle_at(u, first_sample_ns(u, 0));
    spi_schedule(u);
    return 0;
}

int hil_spi_result(avr_unit *u, uint8_t *miso, uint16_t n)
{
    if (u->spi.active || n != u->spi.n)
        return -1;
    memcpy(miso, u->spi.miso, n);
    return n;
}

uint64_t hil_spi_end_ns(const avr_unit *u)
{
    return u->spi.end_ns;
}

/* ---- USART0 and the direction pin ------------------------------------------------------------ */
static int facing_bus(const avr_unit *u)
{
    /* PD2 an output driven low: the buffer passes TXD0 to the bus */
    return (u->avr->data[A_DDRD] & (1u << DIR_BIT)) && !(u->avr->data[A_PORTD] & (1u << DIR_BIT));
}

static int listening(const avr_unit *u)
{
    return (u->avr->data[A_DDRD] & (1u << DIR_BIT)) && (u->avr->data[A_PORTD] & (1u << DIR_BIT)) &&
           (u->avr->data[A_UCSR0B] & (1u << RXEN0_BIT));
}

static avr_cycle_count_t tx_done(avr_t *avr, avr_cycle_count_t when, void *param)
{
    avr_unit *u = param;
    (void)when;
    while (u->uart.tx_n && u->uart.tx[u->uart.tx_head].end <= avr->cycle) {
        uart_item_t *it = &u->uart.tx[u->uart.tx_head];
        if (u->uart.out_n < UART_Q) {
            u->uart.out[u->uart.out_n] = it->byte;
            u->uart.out_ns[u->uart.out_n] = ns_at(u, it->start);
            u->uart.out_n++;
            u->uart.sent++;
        } else {
            u->uart.tx_lost++;
        }
        u->uart.tx_head = (u->uart.tx_head + 1u) % UART_Q;
        u->uart.tx_n--;
    }
    /* simavr 1.6's transmitter counts 11 bits a byte (a parity bit always) and ticks on a grid from
     * its first byte, so a byte written late into an idle transmitter can get TXC at once, before
     * it has left, and while TXCIE is still off; enabling TXCIE then does not pend it, and the
     * firmware, which flips the bus direction from the TXC interrupt only, would wait for ever.
     * When the last byte has really left (10 bits at the baud rate) and TXC is enabled and still
     * awaited (the direction still faces the bus), the harness raises TXC, as the chip would. */
    if (!u->uart.tx_n && u->uart.port && (avr->data[A_UCSR0B] & (1u << TXC_BIT)) && facing_bus(u)) {
        u->uart.txc_raised++;
        avr_raise_interrupt(avr, &u->uart.port->txc);
    }
    return u->uart.tx_n ? u->uart.tx[u->uart.tx_head].end : 0;
}

static void on_uart_out(avr_irq_t *irq, uint32_t value, void *param)
{
    avr_unit *u = param;
    avr_cycle_count_t now = u->avr->cycle, start, end;
    uart_item_t *it;
    (void)irq;
    /* simavr's transmitter holds one byte at a time (UDRE comes when it has left) and raises TXC
     * on its own per-byte tick, up to a byte time after the write: the byte is on the wire from
     * its write for a byte time, and the direction pin is judged at the write. (On the chip the
     * pin must also hold until the stop bit; the firmware flips it from TXC only.) */
    start = now > u->uart.line_free ? now : u->uart.line_free;
    end = start + u->uart.byte_cycles;
    if (u->uart.tx_n == UART_Q) {
        u->uart.tx_lost++;
        return;
    }
    if (!facing_bus(u)) {  /* the first bit already goes nowhere */
        u->uart.tx_lost++;
        u->uart.line_free = end;
        return;
    }
    it = &u->uart.tx[(u->uart.tx_head + u->uart.tx_n) % UART_Q];
    it->byte = (uint8_t)value;
    it->start = start;
    it->end = end;
    u->uart.line_free = end;
    if (u->uart.tx_n++ == 0)
        at_cycle(u, it->end, tx_done);
}

static avr_cycle_count_t rx_start(avr_t *avr, avr_cycle_count_t when, void *param)
{
    avr_unit *u = param;
    (void)when;
    while (u->uart.rx_n && u->uart.rx[u->uart.rx_head].start <= avr->cycle) {
        uart_item_t *it = &u->uart.rx[u->uart.rx_head];
        if (listening(u)) {
            u->uart.received++;
            avr_raise_irq(u->uart.in, it->byte);
        } else {
            u->uart.rx_lost++;
        }
        u->uart.rx_head = (u->uart.rx_head + 1u) % UART_Q;
        u->uart.rx_n--;
    }
    return u->uart.rx_n ? u->uart.rx[u->uart.rx_head].start : 0;
}

int hil_uart_take(avr_unit *u, uint8_t *bytes, uint64_t *start_ns, int max)
{
    int n = (int)u->uart.out_n < max ? (int)u->uart.out_n : max, i;
    for (i = 0; i < n; i++) {
        bytes[i] = u->uart.out[i];
        start_ns[i] = u->uart.out_ns[i];
    }
    memmove(u->uart.out, u->uart.out + n, u->uart.out_n - (unsigned)n);
    memmove(u->uart.out_ns, u->uart.out_ns + n, (u->uart.out_n - (unsigned)n) * sizeof *u->uart.out_ns);
    u->uart.out_n -= (unsigned)n;
    return n;
}

void hil_uart_put(avr_unit *u, uint64_t t_ns, const uint8_t *bytes, int n)
{
    avr_cycle_count_t c = cycle_at(u, t_ns);
    int i;
    if (c <= u->avr->cycle) {
        c = u->avr->cycle + 1u;
        u->uart.replies_late++;
    }
    for (i = 0; i < n; i++) {
        uart_item_t *it;
        if (u->uart.rx_n == UART_Q) {
            u->uart.rx_lost++;
            continue;
        }
        it = &u->uart.rx[(u->uart.rx_head + u->uart.rx_n) % UART_Q];
        it->byte = bytes[i];
        it->start = c + (avr_cycle_count_t)i * u->uart.byte_cycles;
        it->end = it->start + u->uart.byte_cycles;
        u->uart.rx_n++;
    }
    if (u->uart.rx_n)
        at_cycle(u, u->uart.rx[u->uart.rx_head].start, rx_start);
}

/* ---- pins -------------------------------------------------------------------------------------- */
void hil_adc_mv(avr_unit *u, uint8_t channel, uint32_t millivolts)
{
    if (channel < 8u)
        avr_raise_irq(u->adc + ADC_IRQ_ADC0 + channel, millivolts);
}

void hil_pin(avr_unit *u, char port, uint8_t bit, uint8_t level)
{
    avr_irq_t *irq = avr_io_getirq(u->avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit & 7u);
    if (irq)
        avr_raise_irq(irq, level ? 1u : 0u);
}

/* ---- life cycle ---------------------------------------------------------------------------------- */
static void wire_up(avr_unit *u);

avr_unit *hil_open(const char *elf_path, const char *unit, uint32_t uart_baud, char *err, size_t err_len)
{
    elf_firmware_t fw;
    avr_unit *u;
    unsigned i;
    static int logger_set;
    if (strcmp(unit, "sensor") && strcmp(unit, "motor")) {
        snprintf(err, err_len, "unknown unit %s (sensor or motor)", unit);
        return NULL;
    }
    u = calloc(1, sizeof *u);
    if (!u) {
        snprintf(err, err_len, "out of memory");
        return NULL;
    }
    snprintf(u->unit, sizeof u->unit, "%s", unit);
    u->motor = !strcmp(unit, "motor");
    if (read_symbols(u, elf_path, err, err_len) != 0) {
        free(u->funcs);
        free(u);
        return NULL;
    }
    if (!logger_set) {
        avr_global_logger_set(logger);
        logger_set = 1;
    }
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf_path, &fw) != 0) {
        snprintf(err, err_len, "%s: simavr cannot load it", elf_path);
        goto fail;
    }
    if (!fw.mmcu[0] || !fw.frequency) {
        snprintf(err, err_len, "%s: names no MCU and clock in a .mmcu section (firmware/hal/avr/mmcu.c)", elf_path);
        goto fail;
    }
    if (strcmp(fw.mmcu, "atmega1284p")) {
        snprintf(err, err_len, "%s: built for %s, not the atmega1284p", elf_path, fw.mmcu);
        goto fail;
    }
    if (fw.frequency % 1000000u || fw.frequency > 20000000u) {
        snprintf(err, err_len, "%s: F_CPU %u Hz: the harness takes whole MHz up to 20 MHz", elf_path, fw.frequency);
        goto fail;
    }
    u->f_cpu = fw.frequency;
    u->mhz = fw.frequency / 1000000u;
    u->avr = avr_make_mcu_by_name("atmega1284p");
    if (!u->avr) {
        snprintf(err, err_len, "this simavr has no atmega1284p core");
        goto fail;
    }
    avr_init(u->avr);
    u->avr->log = LOG_ERROR;
    avr_load_firmware(u->avr, &fw);
    u->avr->frequency = fw.frequency;
    u->avr->vcc = u->avr->avcc = u->avr->aref = 5000;
    u->codeend = u->avr->codeend;
    for (i = 0; i < MAX_UNITS && units[i]; i++)
        ;
    if (i == MAX_UNITS) {
        snprintf(err, err_len, "too many AVR units in one process (%u)", MAX_UNITS);
        goto fail;
    }
    units[i] = u;
    u->uart.byte_cycles = (avr_cycle_count_t)u->f_cpu * 10u / (uart_baud ? uart_baud : 1000000u);
    u->spi.margin_min = INT64_MAX;
    u->loop.shift = 6;
    u->profile = getenv("HIL_PROFILE") && !strcmp(getenv("HIL_PROFILE"), "1");
    u->stack_min_free = RAMEND_1284P + 1u;
    wire_up(u);
    paint_stack(u);
    u->base_ns = 0;
    u->base_cycle = u->avr->cycle;
    u->last_poll = u->avr->cycle;
    return u;
fail:
    free(u->funcs);
    free(u);
    return NULL;
}

static void wire_up(avr_unit *u)
{
    unsigned v;
    uint32_t flags = 0;
    avr_ioctl(u->avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);  /* no stdio console */
    avr_ioctl(u->avr, AVR_IOCTL_UART_SET_FLAGS('1'), &flags);
    u->spi.in = avr_io_getirq(u->avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_INPUT);
    avr_register_io_write(u->avr, A_SPDR, on_spdr_write, u);
    u->uart.in = avr_io_getirq(u->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    {
        avr_io_t *port;
        for (port = u->avr->io_port; port; port = port->next)
            if (!strcmp(port->kind, "uart") && ((avr_uart_t *)port)->name == '0')
                u->uart.port = (avr_uart_t *)port;
    }
    avr_irq_register_notify(avr_io_getirq(u->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_uart_out, u);
    u->adc = avr_io_getirq(u->avr, AVR_IOCTL_ADC_GETIRQ, 0);
    for (v = 1; v < N_VECTORS; v++) {
        struct vec_hook *h = malloc(sizeof *h);
        if (!h)
            continue;
        h->u = u;
        h->v = v;
        avr_irq_register_notify(avr_get_interrupt_irq(u->avr, (uint8_t)v) + AVR_INT_IRQ_RUNNING, on_running_hook, h);
    }
}

void hil_close(avr_unit *u)
{
    unsigned i;
    if (!u)
        return;
    for (i = 0; i < MAX_UNITS; i++)
        if (units[i] == u)
            units[i] = NULL;
    /* simavr 1.6 has no way to free a core with its IRQs: the core stays allocated, unreferenced */
    free(u->funcs);
    free(u);
}

uint32_t hil_f_cpu(const avr_unit *u)
{
    return u->f_cpu;
}

void hil_reset(avr_unit *u, uint64_t t_ns)
{
    unsigned v;
    unsigned f = stack_free(u);
    if (f < u->stack_min_free)
        u->stack_min_free = f;
    avr_reset(u->avr);
    u->base_ns = t_ns;
    u->base_cycle = u->avr->cycle;
    u->booted = 0;
    u->nesting = 0;
    u->cli.off = 0;
    u->last_poll = u->avr->cycle;
    u->spi.active = u->spi.awaiting = u->spi.in_byte = 0;
    u->uart.tx_n = u->uart.rx_n = u->uart.out_n = 0;
    u->uart.line_free = 0;
    for (v = 0; v < N_VECTORS; v++)
        u->vec[v].running = 0;
    paint_stack(u);
}

const char *hil_fault(const avr_unit *u)
{
    return u->fault;
}

uint64_t hil_time_ns(const avr_unit *u)
{
    return ns_at(u, u->avr->cycle);
}

int hil_run(avr_unit *u, uint64_t t_ns)
{
    avr_t *avr = u->avr;
    avr_cycle_count_t target = cycle_at(u, t_ns);
    avr_cycle_count_t hang = (avr_cycle_count_t)u->f_cpu / 1000u * HANG_MS;
    const uint32_t poll = u->sym_poll;
    if (u->fault[0])
        return HIL_FAULT;
    while (avr->cycle < target) {
        uint32_t pc0 = avr->pc;
        avr_cycle_count_t c0 = avr->cycle;
        int st = avr_run(avr);
        uint32_t pc = avr->pc;
        if (u->profile) {
            struct func *fn = func_of(u, pc0);
            if (fn)
                fn->iter += (uint32_t)(avr->cycle - c0);
        }
        if (pc == poll) {
            avr_cycle_count_t c = avr->cycle;
            if (u->booted) {
                uint32_t d = (uint32_t)(c - u->last_poll);
                if (u->profile) {
                    unsigned i, slowest = d > u->loop.worst;
                    for (i = 0; i < u->nfuncs; i++) {
                        if (slowest)
                            u->funcs[i].worst_iter = u->funcs[i].iter;
                        u->funcs[i].iter = 0;
                    }
                }
                hist_add(&u->loop, d);
            }
            u->booted = 1;
            u->last_poll = c;
        } else if (pc == 0) {
            set_fault(u, "reset itself (the watchdog, or a jump to the reset vector)");
        } else if (pc >= u->codeend) {
            set_fault(u, "jumped past the end of its code");
        } else if (avr->cycle - u->last_poll > hang) {
            set_fault(u, u->booted ? "hung: its main loop has not come round for 250 ms"
                                   : "hung: it has not reached its main loop within 250 ms of reset");
        }
        if (!avr->sreg[S_I] && !u->nesting) {
            if (!u->cli.off) {
                u->cli.off = 1;
                u->cli.since = avr->cycle;
                u->cli.since_pc = pc;
            }
        } else if (u->cli.off) {
            uint32_t d = (uint32_t)(avr->cycle - u->cli.since);
            u->cli.off = 0;
            if (d > u->cli.worst && u->booted) {
                u->cli.worst = d;
                u->cli.worst_pc = u->cli.since_pc;
            }
        }
        if (st == cpu_Crashed || st == cpu_Done)
            set_fault(u, st == cpu_Done ? "stopped (sleeping with interrupts off)" : "crashed");
        if (u->fault[0])
            return HIL_FAULT;
        /* a packet's bytes go out together, once the line has been quiet for a byte time (a
         * servo answers after its return delay, 20 us here): one return to the world a packet,
         * not one a byte; a reply that would start before it was put is counted late */
        if (u->uart.out_n && (u->uart.out_n >= UART_Q / 2u ||
                              (!u->uart.tx_n && avr->cycle >= u->uart.line_free + u->uart.byte_cycles)))
            return HIL_UART;
    }
    return HIL_REACHED;
}

/* ---- figures ------------------------------------------------------------------------------------ */
int hil_stats_json(avr_unit *u, char *buf, size_t len)
{
    size_t o = 0;
    unsigned v, f = stack_free(u);
    int first = 1;
#define PUT(...) do { int w_ = snprintf(buf + o, o < len ? len - o : 0, __VA_ARGS__); if (w_ > 0) o += (size_t)w_; } while (0)
    if (f < u->stack_min_free)
        u->stack_min_free = f;
    PUT("{\"unit\": \"%s\", \"f_cpu_hz\": %u, \"cycles\": %llu, \"vectors\": {", u->unit, u->f_cpu,
        (unsigned long long)(u->avr->cycle));
    for (v = 1; v < N_VECTORS; v++) {
        const hist_t *h = &u->vec[v].h;
        if (!h->n)
            continue;
        PUT("%s\"%s\": {\"vector\": %u, \"entries\": %llu, \"worst_cycles\": %u, \"median_cycles\": %u}",
            first ? "" : ", ", vector_names[v], v, (unsigned long long)h->n, h->worst, hist_median(h));
        first = 0;
    }
    PUT("}, \"spi\": {\"bytes\": %llu, \"unanswered\": %llu, \"late\": %llu, \"collisions\": %llu, \"arrival_to_spdr_worst_cycles\": %u, "
        "\"arrival_to_spdr_median_cycles\": %u, \"margin_min_cycles\": ",
        (unsigned long long)u->spi.bytes, (unsigned long long)u->spi.unanswered, (unsigned long long)u->spi.late, (unsigned long long)u->spi.collisions,
        u->spi.arrival_to_spdr.worst, hist_median(&u->spi.arrival_to_spdr));
    if (u->spi.margin_min == INT64_MAX)
        PUT("null");
    else
        PUT("%lld", (long long)u->spi.margin_min);
    PUT("}, \"main_loop\": {\"iterations\": %llu, \"worst_cycles\": %u, \"median_cycles\": %u",
        (unsigned long long)u->loop.n, u->loop.worst, hist_median(&u->loop));
    if (u->profile) {  /* the functions of the slowest iteration, 500 cycles and more */
        unsigned i;
        int any = 0;
        PUT(", \"worst_by_function\": {");
        for (i = 0; i < u->nfuncs; i++)
            if (u->funcs[i].worst_iter >= 500u) {
                PUT("%s\"%s\": %u", any ? ", " : "", u->funcs[i].name, u->funcs[i].worst_iter);
                any = 1;
            }
        PUT("}");
    }
    PUT("}");
    PUT(", \"interrupts_off\": {\"worst_cycles\": %u, \"at\": \"%s\"}", u->cli.worst,
        u->cli.worst ? func_at(u, u->cli.worst_pc) : "");
    PUT(", \"stack\": {\"ram_end\": %u, \"bss_end\": %u, \"min_free_bytes\": %u, \"high_water_bytes\": %u}",
        RAMEND_1284P, u->sym_end, u->stack_min_free, RAMEND_1284P + 1u - u->sym_end - u->stack_min_free);
    PUT(", \"uart\": {\"sent\": %llu, \"tx_lost\": %llu, \"received\": %llu, \"rx_lost\": %llu, \"rx_overrun\": %llu, "
        "\"txc_raised_by_harness\": %llu, \"replies_late\": %llu}}",
        (unsigned long long)u->uart.sent, (unsigned long long)u->uart.tx_lost, (unsigned long long)u->uart.received,
        (unsigned long long)u->uart.rx_lost, (unsigned long long)u->uart.overflow,
        (unsigned long long)u->uart.txc_raised, (unsigned long long)u->uart.replies_late);
#undef PUT
    return o < len ? (int)o : -1;
}
