/* LIDAR PWM line on PD5 (PCINT29, the 2016 wiring): a pin-change interrupt stamps every edge.
 * The vector itself only copies Timer1's counter (about 14 cycles with interrupts off, no flag
 * touched, so no SREG to save) and jumps to the body, which runs with interrupts on, masks itself
 * and works out the edge's microseconds from that copy (hal_avr_micros_at). So the SPI interrupt,
 * whose budget is 160 cycles at 8 MHz, waits at most those few cycles for an edge, and an SPI
 * interrupt that nests into the body delays the work, not the stamp. An edge is stamped late
 * only by what holds interrupts off when it comes: the SPI interrupt's load (under 100 cycles)
 * and the few cycles of the other vectors' entries; see the README's sensor section. */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "clock_avr.h"
#include "hal_lidar.h"

static hal_lidar_edge_fn handler;
static uint8_t last_level;
static volatile uint16_t edge_ticks; /* TCNT1 at the vector's entry */

void __vector_lidar_body(void) __attribute__((interrupt, used));

ISR(PCINT3_vect, ISR_NAKED)
{
    /* TCNT1L first: reading it latches TCNT1H for the second read */
    __asm__ volatile("push r24\n\t"
                     "lds r24, %[lo]\n\t"
                     "sts edge_ticks, r24\n\t"
                     "lds r24, %[hi]\n\t"
                     "sts edge_ticks+1, r24\n\t"
                     "pop r24\n\t"
                     "jmp __vector_lidar_body\n\t" ::[lo] "n"(_SFR_MEM_ADDR(TCNT1L)),
                     [hi] "n"(_SFR_MEM_ADDR(TCNT1H)));
}

/* the vector's body: interrupts on from its first instruction (the interrupt attribute), its own
 * vector masked while it works (a second edge waits in PCIF3: the LIDAR's pulses are far longer) */
void __vector_lidar_body(void)
{
    uint16_t at = edge_ticks;
    uint8_t level;
    PCICR &= (uint8_t)~(1 << PCIE3);
    level = (PIND & (1 << PD5)) ? 1u : 0u;
    /* other port D pins share this vector; report only real changes of PD5 */
    if (level != last_level) {
        last_level = level;
        if (handler)
            handler(level, hal_avr_micros_at(at));
    }
    /* unmasked with interrupts on (the SPI interrupt must not wait for this epilogue): an edge
     * that came meanwhile enters now, over the few pops left of this one */
    PCICR |= (1 << PCIE3);
}

void hal_lidar_init(hal_lidar_edge_fn on_edge)
{
    handler = on_edge;
    DDRD &= (uint8_t)~(1 << PD5);
    PORTD &= (uint8_t)~(1 << PD5); /* the LIDAR drives the line: no pull-up */
    last_level = (PIND & (1 << PD5)) ? 1u : 0u;
    PCMSK3 |= (1 << PCINT29);
    PCIFR = (1 << PCIF3);
    PCICR |= (1 << PCIE3);
}
