/* hal_clock on the ATmega1284P: Timer1 free-running at F_CPU/8 (1 us per tick at 8 MHz, 0.5 us at
 * 16 MHz), its overflows counted in software. Timer1's counter is free for input capture too.
 * micros and millis accumulate differences, so they stay right across every wrap as long as
 * they are read more often than every 35 minutes (the 32-bit tick count's wrap at 16 MHz);
 * a main loop that never blocks reads them thousands of times a second. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "hal_clock.h"

#if F_CPU != 8000000UL && F_CPU != 16000000UL
#error "hal/avr/clock.c supports F_CPU of 8 MHz or 16 MHz"
#endif
#define TICKS_PER_US (F_CPU / 8000000UL)

static volatile uint16_t overflows;
static uint32_t last_ticks, micros_base;  /* hal_micros accumulator */
static uint32_t last_us, ms, rest_us;     /* hal_millis accumulator */

ISR(TIMER1_OVF_vect)
{
    overflows++;
}

void hal_clock_init(void)
{
    overflows = 0;
    last_ticks = micros_base = 0;
    last_us = ms = rest_us = 0;
    TCCR1A = 0;
    TCCR1B = (1 << CS11); /* clk/8 */
    TCNT1 = 0;
    TIFR1 = (1 << TOV1);
    TIMSK1 |= (1 << TOIE1);
}

static uint32_t ticks(void)
{
    uint16_t hi, lo;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        hi = overflows;
        lo = TCNT1;
        /* an overflow pending but not yet served belongs to this reading if lo already wrapped */
        if ((TIFR1 & (1 << TOV1)) && lo < 0x8000u)
            hi++;
    }
    return ((uint32_t)hi << 16) | lo;
}

uint32_t hal_micros(void)
{
    /* 32 bits of ticks cover 2^32 / TICKS_PER_US us; keep full 32-bit micros by scaling the pieces */
    uint32_t t, m;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        t = ticks();
        micros_base += (uint32_t)(t - last_ticks) / TICKS_PER_US;
        /* keep the remainder ticks so no time is lost to the division */
        last_ticks = t - (uint32_t)(t - last_ticks) % TICKS_PER_US;
        m = micros_base;
    }
    return m;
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
