/* A sensor-unit image that fails on purpose after its main loop has come round a while, for the
 * harness's fault tests (tests/test_avr_faults.py). FAULT selects how:
 *   1 a bad opcode, 2 a jump past the end of the code, 3 a hang with interrupts off,
 *   4 a watchdog reset, 0 none (it runs, answering SPI bytes with their complement),
 *   5 slow: as none, but its SPI interrupt loads SPDR 30 us after the byte (the budget at 25 kHz
 *   is 20 us).
 * MCU_NAME overrides the part its .mmcu section names; NO_MMCU leaves the section out. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <util/delay.h>

#include "avr_mcu_section.h"

#ifndef MCU_NAME
#define MCU_NAME "atmega1284p"
#endif
#ifndef NO_MMCU
AVR_MCU(F_CPU, MCU_NAME);
#endif

ISR(SPI_STC_vect)
{
    uint8_t in = SPDR;
#if FAULT == 5
    _delay_us(30);
#endif
    SPDR = (uint8_t)~in;
}

static volatile uint16_t rounds;

void sensor_poll(void) __attribute__((noinline));
void sensor_poll(void)
{
    if (++rounds < 2000u)
        return;
#if FAULT == 1
    __asm__ volatile(".word 0x0001");
#elif FAULT == 2
    ((void (*)(void))0x7000u)();  /* a word address far past this small image's code */
#elif FAULT == 3
    cli();
    for (;;)
        ;
#elif FAULT == 4
    wdt_enable(WDTO_15MS);
    for (;;)
        ;
#endif
}

int main(void)
{
    SPCR = (1 << SPE) | (1 << SPIE);
    DDRB |= (1 << PB6);
    sei();
    for (;;)
        sensor_poll();
}
