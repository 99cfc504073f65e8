#include "hal_critical.h"
#include "hal_host.h"

static uint8_t enabled;

hal_irq_state_t hal_irq_save(void)
{
    hal_irq_state_t s = enabled;
    enabled = 0;
    return s;
}

void hal_irq_restore(hal_irq_state_t s)
{
    enabled = s;
}

void hal_irq_enable(void)
{
    enabled = 1;
}

uint8_t hal_host_irq_enabled(void)
{
    return enabled;
}

void hal_irq_fence(void)
{
}
