/* Mona communication board: clock, UART and pin map (docs/firmware-avr.md, "Board"). */
#ifndef BOARD_H
#define BOARD_H

#ifndef F_CPU
#define F_CPU 16000000UL
#endif

#ifndef BAUD
#define BAUD 115200UL
#endif

/* UART0 (USB bridge / pty in the simulator). U2X halves the divider error at 115200. */
#define BOARD_UBRR ((F_CPU + 4UL * BAUD) / (8UL * BAUD) - 1UL)

/* IR photodiodes IR1..IR8 on ADC0..ADC7 (PF0..PF7), AVcc (5 V) reference. */
#define BOARD_IR_ADMUX_REF (1u << 6) /* REFS0: AVcc */

/* IR emitters of IR1..IR8 on PC0..PC7 (one port: modulation toggles them together). */
#define BOARD_EMIT_PORT PORTC
#define BOARD_EMIT_DDR DDRC

/* Status LED on PB7 (the Arduino Mega's pin 13): toggles once per measurement set. */
#define BOARD_LED_PORT PORTB
#define BOARD_LED_DDR DDRB
#define BOARD_LED_BIT 7

#endif
