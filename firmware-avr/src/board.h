/* Mona communication board: clock, UART and pin map (docs/firmware-avr.md). */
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

#endif
