/* SPI slave peripheral. The HAL calls two handlers from the SPI interrupt with each received byte:
 * answer returns the byte to load for the next transfer (see firmware/common/hw_spi_slave.h),
 * which the HAL loads at once; then after does the rest of the byte's work with what was loaded. */
#ifndef HAL_SPI_H
#define HAL_SPI_H

#include <stdint.h>

typedef uint8_t (*hal_spi_answer_fn)(uint8_t mosi);
typedef void (*hal_spi_after_fn)(uint8_t mosi, uint8_t loaded);

void hal_spi_slave_init(hal_spi_answer_fn answer, hal_spi_after_fn after);

#endif
