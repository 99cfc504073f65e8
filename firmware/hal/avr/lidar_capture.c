/* LIDAR PWM line on PD5 (PCINT29, the 2016 wiring): a pin-change interrupt stamps every edge.
 * The vector itself only copies Timer1's counter into the rising or the falling edge's slot, by
 * the line's level (about 16 cycles with interrupts off, no flag touched, so no SREG to save),
 * and jumps to that edge's body, which runs with interrupts on and works out the microseconds
 * from the copy (hal_avr_micros_at). So the SPI interrupt, whose budget is 160 cycles at 8 MHz,
 * waits at most those few cycles for an edge; an interrupt that nests into a body delays the
 * work, never the stamp; and the vector is never masked, so the falling edge of a short pulse
 * (1 cm: 10 us, 80 cycles) is stamped when it comes even while the rising edge's body still
 * runs. Then the falling edge's body hands both edges over (the rise again, which is idempotent,
 * for a pulse that short), in order, and the rising edge's body hands over nothing once the line
 * has fallen. An edge is stamped late only by what holds interrupts off when it comes: the SPI
 * interrupt's load (under 100 cycles, 12 us) or another vector's entry. */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "clock_avr.h"
#include "hal_lidar.h"

#define TICKS_PER_US (F_CPU / 8000000UL)
/* below this a pulse's rising edge is worked out from the falling edge's stamp (16-bit ticks) */
#define SHORT_TICKS 30000u

static hal_lidar_edge_fn handler;
static volatile uint16_t rise_ticks, fall_ticks; /* TCNT1 at each edge's vector entry */

void __vector_lidar_rise(void) __attribute__((interrupt, used));
void __vector_lidar_fall(void) __attribute__((interrupt, used));

ISR(PCINT3_vect, ISR_NAKED)
{
    /* TCNT1L first: reading it latches TCNT1H for the second read */
    __asm__ volatile("push r24\n\t"
                     "lds r24, %[lo]\n\t"
                     "sbis %[pin], %[bit]\n\t"
                     "rjmp 1f\n\t"
                     "sts rise_ticks, r24\n\t"
                     "lds r24, %[hi]\n\t"
                     "sts rise_ticks+1, r24\n\t"
                     "pop r24\n\t"
                     "jmp __vector_lidar_rise\n"
                     "1:\n\t"
                     "sts fall_ticks, r24\n\t"
                     "lds r24, %[hi]\n\t"
                     "sts fall_ticks+1, r24\n\t"
                     "pop r24\n\t"
                     "jmp __vector_lidar_fall\n\t" ::[lo] "n"(_SFR_MEM_ADDR(TCNT1L)),
                     [hi] "n"(_SFR_MEM_ADDR(TCNT1H)), [pin] "I"(_SFR_IO_ADDR(PIND)), [bit] "I"(PD5));
}

void __vector_lidar_rise(void)
{
    uint16_t at = rise_ticks;
    if (!(PIND & (1 << PD5)))
        return; /* it has fallen already: the falling edge's body hands over both */
    if (handler)
        handler(1u, hal_avr_micros_at(at));
}

void __vector_lidar_fall(void)
{
    uint16_t rise = rise_ticks, fall = fall_ticks, width = (uint16_t)(fall - rise);
    uint32_t t;
    if (!handler)
        return;
    t = hal_avr_micros_at(fall);
    if (width < SHORT_TICKS)
        handler(1u, t - width / TICKS_PER_US);
    handler(0u, t);
}

void hal_lidar_init(hal_lidar_edge_fn on_edge)
{
    handler = on_edge;
    DDRD &= (uint8_t)~(1 << PD5);
    PORTD &= (uint8_t)~(1 << PD5); /* the LIDAR drives the line: no pull-up */
    PCMSK3 |= (1 << PCINT29);
    PCIFR = (1 << PCIF3);
    PCICR |= (1 << PCIE3);
}
