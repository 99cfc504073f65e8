/* Critical sections around data shared with interrupts (snapshots, mailboxes). Keep them short. */
#ifndef HAL_CRITICAL_H
#define HAL_CRITICAL_H

#include <stdint.h>

typedef uint8_t hal_irq_state_t;
hal_irq_state_t hal_irq_save(void);        /* disables interrupts, returns the previous state */
void hal_irq_restore(hal_irq_state_t s);   /* restores what hal_irq_save returned */
void hal_irq_enable(void);
/* an out-of-line call the compiler cannot move memory accesses across: what the main loop wrote
 * before it is in memory before what it writes after (a snapshot before the index that hands it
 * to an interrupt) */
void hal_irq_fence(void);

#endif
