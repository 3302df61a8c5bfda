#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"
#include "ring.h"

#define RX_RING_SIZE 128u /* a full SET_WEIGHTS frame fits while the main loop is busy */

static uint8_t rx_data[RX_RING_SIZE];
static ring_t rx_ring;

void uart_init(void)
{
    ring_init(&rx_ring, rx_data, RX_RING_SIZE);
    UBRR0 = (uint16_t)BOARD_UBRR;
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

ISR(USART0_RX_vect)
{
    ring_put(&rx_ring, UDR0); /* a full ring drops the byte; the frame CRC catches it */
}

uint8_t uart_getc(uint8_t *byte)
{
    return ring_get(&rx_ring, byte);
}

void uart_putc(uint8_t byte)
{
    loop_until_bit_is_set(UCSR0A, UDRE0);
    UDR0 = byte;
}
