/* LIDAR PWM line on PD5 (PCINT29, the 2016 wiring): a pin-change interrupt stamps every edge with
 * hal_micros(). It runs with interrupts on from its first instruction (ISR_NOBLOCK) and masks
 * itself as its body begins (an edge in the few dozen cycles before would nest: the LIDAR's
 * pulses are far longer), so the SPI interrupt, whose budget is 160 cycles at 8 MHz, never waits
 * for it.
 * An edge is stamped late by what runs before its stamp: the SPI interrupt's load (under 100
 * cycles) when the edge comes during it, Timer1's overflow, and in the rare case that an SPI byte
 * arrives within the few dozen cycles of this handler's entry, that SPI byte's whole handler;
 * see the README's sensor section. */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "hal_clock.h"
#include "hal_lidar.h"

static hal_lidar_edge_fn handler;
static uint8_t last_level;

ISR(PCINT3_vect, ISR_NOBLOCK)
{
    uint32_t t;
    uint8_t level;
    PCICR &= (uint8_t)~(1 << PCIE3); /* no second edge into this one: it waits (PCIF3) for the unmask */
    t = hal_micros();
    level = (PIND & (1 << PD5)) ? 1u : 0u;
    /* other port D pins share this vector; report only real changes of PD5 */
    if (level != last_level) {
        last_level = level;
        if (handler)
            handler(level, t);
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
