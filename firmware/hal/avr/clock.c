/* hal_clock on the ATmega1284P: Timer1 free-running at F_CPU/8 (1 us per tick at 8 MHz, 0.5 us at
 * 16 MHz), its overflows counted in software. Timer1's counter is free for input capture too.
 * micros is the overflow count and the counter read together (it wraps at 2^32 us, 71.6 min,
 * as the uint32 does); millis accumulates differences of micros in the main loop, so it stays
 * right across every wrap as long as it is read more often than every 71 minutes; a main loop
 * that never blocks reads it thousands of times a second. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "hal_clock.h"

#if F_CPU != 8000000UL && F_CPU != 16000000UL
#error "hal/avr/clock.c supports F_CPU of 8 MHz or 16 MHz"
#endif
#define TICKS_PER_US (F_CPU / 8000000UL)

/* Timer1 overflows: 16 bits, and at 16 MHz a 17th (overflows_hi, bit 0), which is what a full
 * 32-bit microsecond count needs; micros is then a plain function of the count and TCNT1, so the
 * only critical section is the read of the two (a few dozen cycles) */
static volatile uint16_t overflows;
#if TICKS_PER_US == 2
static volatile uint8_t overflows_hi;
#endif
static uint32_t last_us, ms, rest_us;     /* hal_millis accumulator */

ISR(TIMER1_OVF_vect)
{
#if TICKS_PER_US == 2
    if (++overflows == 0u)
        overflows_hi++;
#else
    overflows++;
#endif
    sei(); /* counted: the epilogue's pops need not hold the SPI interrupt off */
}

void hal_clock_init(void)
{
    overflows = 0;
#if TICKS_PER_US == 2
    overflows_hi = 0;
#endif
    last_us = ms = rest_us = 0;
    TCCR1A = 0;
    TCCR1B = (1 << CS11); /* clk/8 */
    TCNT1 = 0;
    TIFR1 = (1 << TOV1);
    TIMSK1 |= (1 << TOIE1);
}

uint32_t hal_micros(void)
{
    uint16_t hi, lo;
#if TICKS_PER_US == 2
    uint8_t top;
#endif
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        hi = overflows;
#if TICKS_PER_US == 2
        top = overflows_hi;
#endif
        lo = TCNT1;
        /* an overflow pending but not yet served belongs to this reading if lo already wrapped */
        if ((TIFR1 & (1 << TOV1)) && lo < 0x8000u) {
#if TICKS_PER_US == 2
            if (++hi == 0u)
                top++;
#else
            hi++;
#endif
        }
    }
#if TICKS_PER_US == 2
    /* ticks of 0.5 us: the 49-bit tick count halved, its low 32 bits */
    return ((uint32_t)top << 31) | ((uint32_t)hi << 15) | (uint16_t)(lo >> 1);
#else
    return ((uint32_t)hi << 16) | lo;  /* ticks of 1 us */
#endif
}

/* Main loop only (hal_clock.h): its accumulator is the main loop's alone, so the division by 1000
 * (hundreds of cycles) runs with interrupts on and delays no interrupt; hal_micros() is atomic. */
uint32_t hal_millis(void)
{
    uint32_t now = hal_micros();
    rest_us += now - last_us;
    last_us = now;
    ms += rest_us / 1000u;
    rest_us %= 1000u;
    return ms;
}
