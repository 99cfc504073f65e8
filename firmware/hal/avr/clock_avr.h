/* Inside the AVR HAL: micros at an earlier reading of Timer1's counter, for a handler that
 * stamps an event with the bare counter first and works out the time after (lidar_capture.c). */
#ifndef CLOCK_AVR_H
#define CLOCK_AVR_H

#include <stdint.h>

uint32_t hal_avr_micros_at(uint16_t tcnt1_then);

#endif
