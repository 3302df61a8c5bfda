#include "emit.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"
#include "mona_protocol.h"

static volatile uint8_t modulated;

void emit_init(void)
{
    BOARD_EMIT_DDR = 0xFF;
    BOARD_EMIT_PORT = 0;
    /* Timer0 CTC at 16 MHz / 64 / 250 = 1 kHz: one emitter toggle per half period. */
    TCCR0A = _BV(WGM01);
    OCR0A = 249;
    TCCR0B = _BV(CS01) | _BV(CS00);
    TIMSK0 = _BV(OCIE0A);
}

void emit_set(uint8_t mode)
{
    modulated = mode == MONA_EMIT_MODULATED;
    BOARD_EMIT_PORT = mode == MONA_EMIT_OFF ? 0 : 0xFF;
}

ISR(TIMER0_COMPA_vect)
{
    if (modulated) {
        BOARD_EMIT_PORT = (uint8_t)~BOARD_EMIT_PORT;
    }
}
