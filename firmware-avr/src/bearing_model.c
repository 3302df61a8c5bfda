/* Weights to coefficients, once per weight load: kept apart from the per-bearing code so it can
 * be built for size (-mcall-prologues) without slowing the kernel. */
#include "bearing.h"

#include <string.h>

#ifdef __AVR__
#include <avr/pgmspace.h>
#define TABLE_U32(t, i) pgm_read_dword(&(t)[i])
#else
#define PROGMEM
#define TABLE_U32(t, i) ((t)[i])
#endif

#define CORDIC_STEPS 22u
/* atan(2^-i) in bam32: round(atan(2^-i) / (2 pi) * 2^32). */
static const uint32_t cordic_atan[CORDIC_STEPS] PROGMEM = {
    536870912, 316933406, 167458907, 85004756, 42667331, 21354465, 10679838, 5340245,
    2670163,   1335087,   667544,    333772,   166886,   83443,    41722,    20861,
    10430,     5215,      2608,      1304,     652,      326,
};
#define CORDIC_GAIN_Q30 652032874l /* prod 1 / sqrt(1 + 2^-2i), Q1.30 */
#define BAM32_QUARTER 0x40000000l

void bearing_weights_default(bearing_weights_t *w)
{
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        w->eta[i] = BEARING_WEIGHT_ONE;
        w->lambda[i] = BEARING_WEIGHT_ONE;
    }
    w->window = MONA_WINDOW_FRONT;
}

void bearing_cordic(uint32_t angle_bam32, int32_t *cos_q30, int32_t *sin_q30)
{
    /* CORDIC converges for |z| < 99 deg: fold the other half turn in by negating. */
    int32_t z = (int32_t)angle_bam32;
    uint8_t negate = 0;
    if (z > BAM32_QUARTER || z < -BAM32_QUARTER) {
        z = (int32_t)(angle_bam32 + 0x80000000ul);
        negate = 1;
    }
    int32_t x = CORDIC_GAIN_Q30;
    int32_t y = 0;
    for (uint8_t i = 0; i < CORDIC_STEPS; i++) {
        int32_t dx = y >> i;
        int32_t dy = x >> i;
        int32_t dz = (int32_t)TABLE_U32(cordic_atan, i);
        if (z >= 0) {
            x -= dx;
            y += dy;
            z -= dz;
        } else {
            x += dx;
            y -= dy;
            z += dz;
        }
    }
    *cos_q30 = negate ? -x : x;
    *sin_q30 = negate ? -y : y;
}

/* Row layout (bearing.h): which sensor (offset from the centre) and which column of v. */
static const int8_t row_offset[BEARING_ROW] = {0, 1, -1, 2, -2, 1, -1, 2, -2};
static const uint8_t row_column[BEARING_ROW] = {0, 1, 1, 3, 3, 2, 2, 4, 4};

void bearing_model_load(bearing_model_t *m, const bearing_weights_t *w)
{
    int32_t v[BEARING_SENSORS]
             [5]; /* per sensor: eta, eta cos|sin (lambda 45), (lambda 90), Q2.29 */
    uint32_t largest = 0;
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        int32_t eta = (int32_t)w->eta[i];
        v[i][0] = eta << 15;
        for (uint8_t k = 1; k <= 2; k++) {
            int32_t c, s;
            bearing_cordic((uint32_t)w->lambda[i] << (14 + k), &c, &s); /* lambda * k * 45 deg */
            v[i][2 * k - 1] = eta * ((c + (1l << 14)) >> 15);
            v[i][2 * k] = eta * ((s + (1l << 14)) >> 15);
        }
        for (uint8_t j = 0; j < 5; j++) {
            uint32_t mag = v[i][j] < 0 ? (uint32_t)-v[i][j] : (uint32_t)v[i][j];
            if (mag > largest) {
                largest = mag;
            }
        }
    }
    uint8_t shift = 0;
    while (((largest + (shift ? 1ul << (shift - 1) : 0)) >> shift) > 32767u) {
        shift++;
    }
    int32_t half = shift ? 1l << (shift - 1) : 0;
    for (uint8_t c = 0; c < BEARING_SENSORS; c++) {
        for (uint8_t j = 0; j < BEARING_ROW; j++) {
            int32_t value = v[(c + row_offset[j]) & 7u][row_column[j]];
            if (j == 6 || j == 8) {
                value = -value; /* sin is odd: the left-hand sensors count negative */
            }
            m->row[c][j] = (int16_t)((value + half) >> shift);
        }
    }
    m->window = w->window;
}

void bearing_compute_batch(const bearing_weights_t *w, const uint16_t *s, uint32_t n,
                           int16_t *angle, uint8_t *status, uint8_t *centre)
{
    bearing_model_t m;
    bearing_result_t r;
    bearing_model_load(&m, w);
    for (uint32_t row = 0; row < n; row++) {
        bearing_compute(&m, s + row * BEARING_SENSORS, 0, &r);
        angle[row] = r.angle;
        status[row] = r.status;
        centre[row] = r.centre;
    }
}

void bearing_correction_default(bearing_correction_t *c)
{
    memset(c, 0, sizeof *c);
    c->emitter_gain = BEARING_WEIGHT_ONE;
}

void bearing_range_batch(const bearing_weights_t *w, const bearing_correction_t *k,
                         const uint16_t *s, const uint8_t *saturated, uint32_t n, int16_t *angle,
                         uint8_t *status, uint16_t *range, uint8_t *range_status)
{
    bearing_model_t m;
    bearing_result_t r;
    bearing_model_load(&m, w);
    for (uint32_t row = 0; row < n; row++) {
        bearing_compute_range(&m, k, s + row * BEARING_SENSORS, saturated[row], &r);
        angle[row] = r.angle;
        status[row] = r.status;
        range[row] = r.range;
        range_status[row] = r.range_status;
    }
}
