/* SPI slave on the ATmega1284P: MISO (PB6) output, interrupt per byte. The answer handler's byte
 * goes straight into SPDR, so it shifts out during the master's next byte; only then does the
 * after handler run (the byte's bookkeeping), so the load comes a fixed few dozen cycles after
 * the byte's arrival whatever the byte costs. The bookkeeping (up to about 100 us) runs with the
 * other interrupts on and this one off: the timer, a LIDAR edge's stamp and the servo UART are
 * not held off by it, and the next SPI byte (a byte period later) cannot come into it. */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "hal_spi.h"

static hal_spi_answer_fn answer;
static hal_spi_after_fn after;

ISR(SPI_STC_vect)
{
    uint8_t mosi = SPDR, loaded = answer(mosi);
    SPDR = loaded;
    SPCR &= (uint8_t)~(1 << SPIE);
    sei();
    after(mosi, loaded);
    cli();
    SPCR |= (1 << SPIE);
}

void hal_spi_slave_init(hal_spi_answer_fn on_answer, hal_spi_after_fn on_after)
{
    answer = on_answer;
    after = on_after;
    DDRB |= (1 << PB6);
    SPCR = (1 << SPE) | (1 << SPIE); /* slave, mode 0 (spidev default), MSB first */
    SPDR = 0;
}
