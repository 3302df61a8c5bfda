/* UART0 driver: interrupt-driven receive into a ring buffer, polled transmit. */
#ifndef UART_H
#define UART_H

#include <stdint.h>

/* Configure UART0 at BAUD (board.h), 8N1, receive interrupt on. */
void uart_init(void);

/* Take one received byte; returns 0 when none is waiting. */
uint8_t uart_getc(uint8_t *byte);

/* Send one byte, waiting for the data register to empty. */
void uart_putc(uint8_t byte);

#endif
