/* The CRC-16 of the v2 frame form (messages.json "v2": CRC-16/M17 parameters, poly 0x5935, init
 * 0xFFFF, MSB first, no final xor): one table lookup per byte, 16-bit arithmetic only, the table
 * in flash. Same as hexwire/frame/crc.py. */
#ifndef HW_CRC_H
#define HW_CRC_H

#include <stdint.h>
#include "hw_schema.h"

#define HW_CRC_INIT ((uint16_t)HW_V2_CRC_INIT)

/* the register after one more byte */
uint16_t hw_crc16_update(uint16_t crc, uint8_t b);
/* the CRC of n bytes from HW_CRC_INIT */
uint16_t hw_crc16(const uint8_t *p, uint8_t n);

#endif
