#include <avr/interrupt.h>
#include <avr/io.h>

#include "hal_critical.h"

hal_irq_state_t hal_irq_save(void)
{
    hal_irq_state_t s = SREG;
    cli();
    return s;
}

void hal_irq_restore(hal_irq_state_t s)
{
    SREG = s;
}

void hal_irq_enable(void)
{
    sei();
}

void hal_irq_fence(void)
{
}
