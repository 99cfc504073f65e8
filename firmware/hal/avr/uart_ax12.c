/* hal_uart on the ATmega1284P: USART0 at the AX-12 baud rate (1 Mbaud, exact at F_CPU 16 MHz),
 * 8N1, interrupt-driven both ways. PD2 sets the direction of the 74LS241/244 tri-state buffer
 * between TXD0/RXD0 and the one-wire bus: high while receiving, as the 2016 board was wired
 * (reference 4.5; the 2016 tekdok text says the opposite, the code that ran says this).
 * The receiver is off while transmitting and the direction flips back only from the TXC
 * interrupt, i.e. after the stop bit of the last byte, never on UDRE. */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "hal_uart.h"
#include "hw_schema.h"

#define DIR_PORT PORTD
#define DIR_DDR DDRD
#define DIR_BIT PD2

#if (F_CPU % (16UL * HW_AX12_BAUD)) == 0
#define UBRR_VALUE (F_CPU / (16UL * HW_AX12_BAUD) - 1UL)
#define USE_2X 0
#elif (F_CPU % (8UL * HW_AX12_BAUD)) == 0
#define UBRR_VALUE (F_CPU / (8UL * HW_AX12_BAUD) - 1UL)
#define USE_2X 1
#else
#error "F_CPU gives no exact AX-12 baud rate: use a 16 MHz external clock"
#endif

static uint8_t tx_buf[HAL_UART_TX_CAP];
static volatile uint8_t tx_len, tx_pos, tx_busy;
static uint8_t rx_buf[HAL_UART_RX_CAP];
static volatile uint8_t rx_head, rx_tail;
static volatile uint16_t rx_lost;

static void direction_receive(void)
{
    DIR_PORT |= (1 << DIR_BIT);
}

static void direction_transmit(void)
{
    DIR_PORT &= (uint8_t)~(1 << DIR_BIT);
}

void hal_uart_init(void)
{
    DIR_DDR |= (1 << DIR_BIT);
    direction_receive();
    UBRR0 = (uint16_t)UBRR_VALUE;
    UCSR0A = USE_2X ? (1 << U2X0) : 0;
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
    UCSR0B = (1 << RXEN0) | (1 << RXCIE0) | (1 << TXEN0);
    tx_len = tx_pos = tx_busy = 0;
    rx_head = rx_tail = 0;
    rx_lost = 0;
}

uint8_t hal_uart_send(const uint8_t *buf, uint8_t n)
{
    uint8_t i;
    if (tx_busy || n == 0 || n > HAL_UART_TX_CAP)
        return 0;
    UCSR0B &= (uint8_t)~((1 << RXEN0) | (1 << RXCIE0)); /* also flushes the receive FIFO */
    rx_tail = rx_head;
    for (i = 0; i < n; i++)
        tx_buf[i] = buf[i];
    tx_len = n;
    tx_pos = 0;
    tx_busy = 1;
    direction_transmit();
    UCSR0B |= (1 << UDRIE0);
    return 1;
}

/* Each of these handlers, its work done, turns interrupts on for its epilogue, so the SPI
 * interrupt waits for no register restores (an interrupt that comes then nests over the pops). */
ISR(USART0_UDRE_vect)
{
    uint8_t pos = tx_pos;
    UDR0 = tx_buf[pos++];
    tx_pos = pos;
    if (pos >= tx_len) {
        /* last byte is in UDR: TXC can only set again once it has left, so clear a stale one now */
        UCSR0A = (uint8_t)((UCSR0A & (1 << U2X0)) | (1 << TXC0));
        UCSR0B = (uint8_t)((UCSR0B & (uint8_t)~(1 << UDRIE0)) | (1 << TXCIE0));
    }
    sei();
}

ISR(USART0_TX_vect)
{
    direction_receive();
    UCSR0B = (uint8_t)((UCSR0B & (uint8_t)~(1 << TXCIE0)) | (1 << RXEN0) | (1 << RXCIE0));
    tx_busy = 0;
    sei();
}

ISR(USART0_RX_vect)
{
    uint8_t status = UCSR0A, b = UDR0, next;
    if (status & ((1 << DOR0) | (1 << FE0))) {
        if (rx_lost != 0xFFFFu)
            rx_lost++;
        if (status & (1 << FE0)) {
            sei();
            return;
        }
    }
    next = (uint8_t)((rx_head + 1u) & (HAL_UART_RX_CAP - 1u));
    if (next == rx_tail) {
        if (rx_lost != 0xFFFFu)
            rx_lost++;
    } else {
        rx_buf[rx_head] = b;
        rx_head = next;
    }
    sei();
}

uint8_t hal_uart_tx_done(void)
{
    return (uint8_t)!tx_busy;
}

uint8_t hal_uart_read(uint8_t *b)
{
    uint8_t t = rx_tail;
    if (t == rx_head)
        return 0;
    *b = rx_buf[t];
    rx_tail = (uint8_t)((t + 1u) & (HAL_UART_RX_CAP - 1u));
    return 1;
}

uint16_t hal_uart_rx_overruns(void)
{
    uint16_t n;
    uint8_t s = SREG;
    cli();
    n = rx_lost;
    SREG = s;
    return n;
}
