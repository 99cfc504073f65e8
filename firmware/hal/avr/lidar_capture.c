/* LIDAR PWM line on PD5 (PCINT29, the 2016 wiring): a pin-change interrupt stamps every edge with
 * hal_micros(), with interrupts off, then hands it to the handler with them on and this one
 * masked, so the SPI interrupt waits for the stamp only. An edge that arrives while another
 * interrupt holds interrupts off (the SPI interrupt's load, Timer1 overflow) is stamped late by
 * that time; see the README's sensor section. */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "hal_clock.h"
#include "hal_lidar.h"

static hal_lidar_edge_fn handler;
static uint8_t last_level;

ISR(PCINT3_vect)
{
    uint32_t t = hal_micros();
    uint8_t level = (PIND & (1 << PD5)) ? 1u : 0u;
    PCICR &= (uint8_t)~(1 << PCIE3); /* an edge meanwhile waits (PCIF3) for the unmask */
    sei();
    /* other port D pins share this vector; report only real changes of PD5 */
    if (level != last_level) {
        last_level = level;
        if (handler)
            handler(level, t);
    }
    cli();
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
