/* Time for the application: a millisecond and a microsecond counter, both free-running uint32.
 * They wrap (millis after 49.7 days, micros after 71.6 minutes); compare only by unsigned
 * difference, (uint32_t)(now - then) >= period, which is right across the wrap. */
#ifndef HAL_CLOCK_H
#define HAL_CLOCK_H

#include <stdint.h>

void hal_clock_init(void);
/* hal_millis: from the main loop only, never from an interrupt (interrupts take the main loop's
 * last reading, as the SPI handlers do); hal_micros: from anywhere */
uint32_t hal_millis(void);
uint32_t hal_micros(void);

#endif
