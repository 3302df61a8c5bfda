/*
 * Cycle benchmark firmware (runs in simavr under sim/bench_runner): times the fixed-point
 * kernel against two float versions of the same model on the same vectors. Each timed call
 * is bracketed by writes to PORTA (the code of what runs, then 0); the runner converts the
 * port changes to cycle counts. Not part of the product firmware.
 */
#include <avr/io.h>
#include <avr/sleep.h>
#include <math.h>
#include <stdint.h>

#include "bearing.h"

#define VECTORS 200u
#define MARK_IDLE 0u
#define MARK_FIXED 1u
#define MARK_FLOAT 2u
#define MARK_NAIVE 3u
#define MARK_EMPTY 4u     /* two back-to-back marks: the runner subtracts this overhead */
#define MARK_CORRECTED 6u /* front window, then range and bearing correction */

static const float psi_deg[BEARING_SENSORS] = {0, 45, 90, 135, 180, -135, -90, -45};
static const uint8_t front[5] = {0, 1, 2, 6, 7};

static float eta_f[BEARING_SENSORS], lambda_f[BEARING_SENSORS];
static float kc[5], ks[5]; /* eta cos(lambda psi), eta sin(lambda psi) */
volatile float sink_f;
volatile int16_t sink_i;

/* Same model in float with the trigonometry precomputed: only atan2f per bearing. */
static float bearing_float(const uint16_t *s)
{
    float x = 0, y = 0;
    for (uint8_t j = 0; j < 5; j++) {
        float v = (float)s[front[j]];
        x += kc[j] * v;
        y += ks[j] * v;
    }
    return atan2f(y, x);
}

/* The textbook version: sinf and cosf of lambda psi for every bearing. */
static float bearing_naive(const uint16_t *s)
{
    float x = 0, y = 0;
    for (uint8_t j = 0; j < 5; j++) {
        uint8_t i = front[j];
        float a = lambda_f[i] * psi_deg[i] * (float)(M_PI / 180.0);
        float v = eta_f[i] * (float)s[i];
        x += v * cosf(a);
        y += v * sinf(a);
    }
    return atan2f(y, x);
}

static uint32_t lcg_state = 12345u;
static uint16_t lcg_next(void)
{
    lcg_state = lcg_state * 1103515245ul + 12345u;
    return (uint16_t)(lcg_state >> 16);
}

/* A correction of the shape the host fits (falling range table, full correction on). */
static void fill_correction(bearing_correction_t *k)
{
    bearing_correction_default(k);
    for (uint8_t i = 0; i < CORR_L_NODES; i++) {
        k->h[i] = (int16_t)(26000 - 1000 * i + (int16_t)(lcg_next() & 0x1FFu));
    }
    for (uint8_t i = 0; i < CORR_T_NODES; i++) {
        k->g[i] = (int8_t)((int16_t)(lcg_next() & 0x3Fu) - 32);
        for (uint8_t j = 0; j < CORR_Y_NODES; j++) {
            k->c[i][j] = (int8_t)((int16_t)(lcg_next() & 0x3Fu) - 32);
        }
    }
    k->flags = CORR_FLAG_RANGE | CORR_FLAG_BEARING;
}

int main(void)
{
    bearing_correction_t k;
    bearing_weights_t w;
    bearing_model_t m;
    bearing_result_t r;
    DDRA = 0xFF;
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        w.eta[i] = (uint16_t)(8192u + (lcg_next() & 0x3FFFu)); /* 0.5 .. 1.5 */
        w.lambda[i] = (uint16_t)(12288u + (lcg_next() & 0x1FFFu));
        eta_f[i] = (float)w.eta[i] / BEARING_WEIGHT_ONE;
        lambda_f[i] = (float)w.lambda[i] / BEARING_WEIGHT_ONE;
    }
    w.window = MONA_WINDOW_FRONT;
    fill_correction(&k);
    bearing_model_load(&m, &w);
    for (uint8_t j = 0; j < 5; j++) {
        uint8_t i = front[j];
        float a = lambda_f[i] * psi_deg[i] * (float)(M_PI / 180.0);
        kc[j] = eta_f[i] * cosf(a);
        ks[j] = eta_f[i] * sinf(a);
    }
    for (uint8_t window = 0; window < 2; window++) {
        w.window = window;
        bearing_model_load(&m, &w);
        for (uint16_t n = 0; n < VECTORS; n++) {
            uint16_t s[BEARING_SENSORS];
            for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
                s[i] = lcg_next() & 0x3FFu;
            }
            PORTA = MARK_EMPTY;
            PORTA = MARK_IDLE;
            PORTA = window ? MARK_FIXED + 4u : MARK_FIXED;
            bearing_compute(&m, s, 0, &r);
            PORTA = MARK_IDLE;
            sink_i = r.angle;
            if (window) {
                continue;
            }
            PORTA = MARK_CORRECTED;
            bearing_compute_range(&m, &k, s, 0, &r);
            PORTA = MARK_IDLE;
            sink_i = r.angle;
            PORTA = MARK_FLOAT;
            sink_f = bearing_float(s);
            PORTA = MARK_IDLE;
            PORTA = MARK_NAIVE;
            sink_f = bearing_naive(s);
            PORTA = MARK_IDLE;
        }
    }
    sleep_cpu(); /* interrupts are off: simavr stops here */
    return 0;
}
