/*
 * The bearing kernel on pseudo-random vectors, one line per result: built for the AVR (run in
 * simavr by bench/uart_runner, lines out of UART0) and for the host (lines on stdout), so a
 * diff of the two outputs checks the AVR-only code paths (the inline-asm multiplies) against
 * plain C, bit for bit (tests/test_kernel.py). The lines also carry the inputs, so the host's
 * numpy twin can be checked on the same vectors.
 *
 *   W window eta[8] lambda[8]      a weight set (hex)
 *   K flags h[9] g[9] c[45]        a correction set
 *   V s[8] saturated | angle status centre signal range range_status c x y
 *                                  a vector, and (c x y) the sums of its window centred on a
 *                                  random sensor c
 *   M a b c acc | a*b(16x8) a*c(16x16) acc+a*c floor(a*b/256)
 *                                  the multiply helpers alone
 */
#include <stdint.h>

#include "bearing.h"

#ifdef __AVR__
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
static void put(char c)
{
    while (!(UCSR0A & _BV(UDRE0))) {
    }
    UDR0 = (uint8_t)c;
}
#else
#include <stdio.h>
static void put(char c)
{
    putchar(c);
}
#endif

#define SETS 40u
#define VECTORS_PER_SET 60u
#define MUL_CHECKS 2000u

static void hex(uint32_t v, uint8_t digits)
{
    put(' ');
    while (digits--) {
        put("0123456789abcdef"[(v >> (4u * digits)) & 15u]);
    }
}

static uint32_t lcg = 0x5EED1234u;
static uint16_t rnd(void)
{
    lcg = lcg * 1103515245ul + 12345u;
    return (uint16_t)(lcg >> 16);
}

/* Weights anywhere in 0..2 (0 and 2 included) or about 1; either window. */
static void draw_weights(bearing_weights_t *w, uint8_t set)
{
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        uint16_t r = rnd();
        w->eta[i] = set & 2u ? (uint16_t)(r % 32769u) : (uint16_t)(8192u + (r & 0x3FFFu));
        w->lambda[i] =
            set & 2u ? (uint16_t)(rnd() % 32769u) : (uint16_t)(12288u + (rnd() & 0x1FFFu));
    }
    w->window = set & 1u;
    put('W');
    hex(w->window, 1);
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        hex(w->eta[i], 4);
    }
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        hex(w->lambda[i], 4);
    }
    put('\n');
}

/* Tables of the host fit's shape, or anywhere in the int types' range (H 0..32767). */
static void draw_correction(bearing_correction_t *k, uint8_t set)
{
    uint8_t wild = (set & 4u) != 0;
    bearing_correction_default(k);
    for (uint8_t i = 0; i < CORR_L_NODES; i++) {
        k->h[i] = wild ? (int16_t)(rnd() & 0x7FFFu)
                       : (int16_t)(26000 - 1000 * i + (int16_t)(rnd() & 0x3FFu) - 512);
    }
    for (uint8_t i = 0; i < CORR_T_NODES; i++) {
        k->g[i] = wild ? (int8_t)rnd() : (int8_t)((int16_t)(rnd() & 0x3Fu) - 32);
        for (uint8_t j = 0; j < CORR_Y_NODES; j++) {
            k->c[i][j] = wild ? (int8_t)rnd() : (int8_t)((int16_t)(rnd() & 0x3Fu) - 32);
        }
    }
    if (set % 5u == 3u) { /* extremes */
        k->h[rnd() % CORR_L_NODES] = 32767;
        k->h[rnd() % CORR_L_NODES] = 0;
        k->g[rnd() % CORR_T_NODES] = -128;
        uint8_t ti = (uint8_t)(rnd() % CORR_T_NODES); /* one draw per statement: same order */
        k->c[ti][rnd() % CORR_Y_NODES] = 127;
    }
    k->flags = (uint8_t)(1u + rnd() % 3u); /* range, or range + bearing; 2 is stored as 3 */
    if (k->flags == 2u) {
        k->flags = 3u;
    }
    put('K');
    hex(k->flags, 2);
    for (uint8_t i = 0; i < CORR_L_NODES; i++) {
        hex((uint16_t)k->h[i], 4);
    }
    for (uint8_t i = 0; i < CORR_T_NODES; i++) {
        hex((uint8_t)k->g[i], 2);
    }
    for (uint8_t i = 0; i < CORR_T_NODES; i++) {
        for (uint8_t j = 0; j < CORR_Y_NODES; j++) {
            hex((uint8_t)k->c[i][j], 2);
        }
    }
    put('\n');
}

/* Uniform 12 or 10 bits, weak (about the threshold), one sensor, or a neighbour-like peak. */
static void draw_counts(uint16_t *s, uint8_t n)
{
    uint8_t kind = n & 3u, peak = (uint8_t)(rnd() & 7u);
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        uint16_t r = rnd();
        switch (kind) {
        case 0:
            s[i] = r & 0xFFFu;
            break;
        case 1:
            s[i] = r & 0x3FFu;
            break;
        case 2:
            s[i] = r & 15u;
            break;
        default: {
            uint8_t d = (uint8_t)((i - peak) & 7u);
            d = d > 4u ? (uint8_t)(8u - d) : d;
            s[i] = d > 2u ? (uint16_t)(r & 7u) : (uint16_t)((r & 0x3FFu) >> d);
        }
        }
    }
    if ((rnd() & 15u) == 0) {
        uint8_t i = (uint8_t)(rnd() & 7u);
        s[i] = rnd() & 1u ? BEARING_S_MAX : 0;
    }
}

static void check_multiplies(void)
{
    for (uint16_t n = 0; n < MUL_CHECKS; n++) {
        int16_t a = (int16_t)rnd();
        uint8_t b = (uint8_t)rnd();
        uint16_t c = rnd();
        uint32_t high = rnd();
        int32_t acc = (int32_t)((high << 16) | rnd()) >> 1;
        if (n < 4u) { /* the ends of the ranges */
            a = n & 1u ? -32768 : 32767;
            b = 255;
            c = n & 2u ? 65535u : 0;
        }
        put('M');
        hex((uint16_t)a, 4);
        hex(b, 2);
        hex(c, 4);
        hex((uint32_t)acc, 8);
        put(' ');
        put('|');
        hex((uint32_t)bearing_mul_s16_u8(a, b), 8);
        hex((uint32_t)bearing_mul_s16_u16(a, c), 8);
        hex((uint32_t)bearing_mac_s16_u16(acc, a, c), 8);
        hex((uint16_t)bearing_mulhi_floor(a, b), 4);
        put('\n');
    }
}

int main(void)
{
#ifdef __AVR__
    UBRR0 = 0; /* 2 Mbaud with U2X: simavr does not care, and the run stays short */
    UCSR0A = _BV(U2X0);
    UCSR0B = _BV(TXEN0);
#endif
    check_multiplies();
    bearing_weights_t w;
    bearing_model_t m;
    bearing_correction_t k;
    for (uint8_t set = 0; set < SETS; set++) {
        draw_weights(&w, set);
        bearing_model_load(&m, &w);
        draw_correction(&k, set);
        for (uint8_t n = 0; n < VECTORS_PER_SET; n++) {
            uint16_t s[BEARING_SENSORS];
            draw_counts(s, n);
            uint8_t saturated = (rnd() & 7u) == 0 ? (uint8_t)rnd() : 0;
            bearing_result_t r;
            if (n & 4u) { /* the two calls, or the firmware's one (every kind of counts) */
                bearing_compute(&m, s, saturated, &r);
                bearing_range(&k, s, &r);
            } else {
                bearing_compute_range(&m, &k, s, saturated, &r);
            }
            put('V');
            for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
                hex(s[i], 3);
            }
            hex(saturated, 2);
            put(' ');
            put('|');
            hex((uint16_t)r.angle, 4);
            hex(r.status, 1);
            hex(r.centre, 1);
            hex(r.signal, 4);
            hex(r.range, 4);
            hex(r.range_status, 1);
            uint8_t c = (uint8_t)(rnd() & 7u);
            int32_t x, y;
            bearing_window_sums(&m, s, c, &x, &y);
            hex(c, 1);
            hex((uint32_t)x, 8);
            hex((uint32_t)y, 8);
            put('\n');
        }
    }
    put('E');
    put('\n');
#ifdef __AVR__
    cli();
    sleep_cpu(); /* interrupts off: simavr stops here */
#endif
    return 0;
}
