/* Own IR emitters: off, on, or a 500 Hz square wave so this board can be someone's neighbour. */
#ifndef EMIT_H
#define EMIT_H

#include <stdint.h>

/* Configure the emitter port and Timer0 (1 kHz compare interrupt); emitters off. */
void emit_init(void);

/* mode: a mona_emit_t value. */
void emit_set(uint8_t mode);

#endif
