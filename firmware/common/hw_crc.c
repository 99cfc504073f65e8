#include "hw_crc.h"
#include "hal_flash.h"

static const uint16_t table[256] HAL_FLASH = HW_V2_CRC_TABLE;

uint16_t hw_crc16_update(uint16_t crc, uint8_t b)
{
    return (uint16_t)((uint16_t)(crc << 8) ^ hal_flash_u16(&table[(uint8_t)((uint8_t)(crc >> 8) ^ b)]));
}

uint16_t hw_crc16(const uint8_t *p, uint8_t n)
{
    uint16_t crc = HW_CRC_INIT;
    uint8_t i;
    for (i = 0; i < n; i++)
        crc = hw_crc16_update(crc, p[i]);
    return crc;
}
