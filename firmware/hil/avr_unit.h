/* avr_unit: one AVR unit's real image (build/firmware/<unit>.elf) under simavr, driven by the
 * simulator (sim/avr.py loads build/hil/libhexwire_avr.so with ctypes).
 *
 * Time is the simulator's, in nanoseconds; the unit runs its image instruction by instruction at
 * the F_CPU its .mmcu section names. Around the core the library models the board's wires:
 *  - the SPI master at the wire's clock: byte k's MOSI is delivered at its last SCK edge, MISO
 *    byte k is what the slave's shift register holds at byte k's first sampling edge (half a bit
 *    after the byte starts); an SPDR write after that edge and before the byte ends is a write
 *    collision and is lost, as on the chip; a byte whose answer was written late counts as late;
 *  - USART0 at the AX-12 baud rate with the direction pin PD2 (high: the buffer faces the
 *    receiver): a byte sent while PD2 does not face the bus is lost, a servo byte arriving while the
 *    unit is not listening (PD2 low or the receiver off) is lost;
 *  - ADC channels in millivolts, port pins as levels (the LIDAR line on PD5).
 * Budgets are measured as it runs: per interrupt vector the cycles from entry to RETI, the SPDR
 * margins, the main loop's iteration time, the stack's high-water mark (RAM painted at reset). */
#ifndef AVR_UNIT_H
#define AVR_UNIT_H

#include <stddef.h>
#include <stdint.h>

typedef struct avr_unit avr_unit;

/* hil_run results */
#define HIL_REACHED 0  /* the unit's time reached the target */
#define HIL_UART 1     /* stopped early: bytes went out on the AX-12 bus and the line has been quiet
                        * for a byte time since (hil_uart_take); bytes out when the target is
                        * reached wait for the taking too */
#define HIL_FAULT -1   /* the image crashed, hung or reset (hil_fault) */

/* Load an image for unit "sensor" or "motor". On failure returns NULL with the reason in err. */
avr_unit *hil_open(const char *elf_path, const char *unit, uint32_t uart_baud, char *err, size_t err_len);
void hil_close(avr_unit *u);
uint32_t hil_f_cpu(const avr_unit *u);
/* a reset of the chip at simulated time t_ns (the world goes on) */
void hil_reset(avr_unit *u, uint64_t t_ns);
int hil_run(avr_unit *u, uint64_t t_ns);
uint64_t hil_time_ns(const avr_unit *u);
/* the fault as text (empty when none) */
const char *hil_fault(const avr_unit *u);

/* SPI: a transfer starting at t0_ns (the unit must have run to t0_ns), bytes back to back with
 * gap_ns between them; after the unit has run past the last byte's end, hil_spi_result copies
 * the MISO bytes (returns n, or -1 while the transfer is still running). */
int hil_spi_begin(avr_unit *u, uint64_t t0_ns, uint32_t hz, uint32_t gap_ns, const uint8_t *mosi, uint16_t n);
int hil_spi_result(avr_unit *u, uint8_t *miso, uint16_t n);
uint64_t hil_spi_end_ns(const avr_unit *u);

/* USART0: the bytes that went out on the bus since the last call, each with its start time on the
 * wire; and servo bytes to arrive, the first starting at t_ns, back to back */
int hil_uart_take(avr_unit *u, uint8_t *bytes, uint64_t *start_ns, int max);
void hil_uart_put(avr_unit *u, uint64_t t_ns, const uint8_t *bytes, int n);

void hil_adc_mv(avr_unit *u, uint8_t channel, uint32_t millivolts);
void hil_pin(avr_unit *u, char port, uint8_t bit, uint8_t level);

/* the figures so far as one JSON object */
int hil_stats_json(avr_unit *u, char *buf, size_t len);

#endif
