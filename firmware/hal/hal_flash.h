/* Constant tables in program memory. On the AVR a table marked HAL_FLASH stays in flash (no RAM)
 * and is read with LPM; on the host it is an ordinary const array. */
#ifndef HAL_FLASH_H
#define HAL_FLASH_H

#include <stdint.h>

#if defined(__AVR__)
#include <avr/pgmspace.h>
#define HAL_FLASH PROGMEM
static inline uint16_t hal_flash_u16(const uint16_t *p) { return pgm_read_word(p); }
#else
#define HAL_FLASH
static inline uint16_t hal_flash_u16(const uint16_t *p) { return *p; }
#endif

#endif
