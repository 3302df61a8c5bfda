/*
 * Weighted bearing of a neighbour from 8 IR intensities (paper Eq. 3) in fixed point.
 * Hardware-free: the firmware, the host tests and the host's ctypes kernel build this file.
 * Formats and error budget: docs/firmware-avr.md, "Bearing kernel".
 */
#ifndef BEARING_H
#define BEARING_H

#include <stdint.h>

#include "mona_protocol.h"

#define BEARING_SENSORS 8u
#define BEARING_WEIGHT_ONE 16384u /* eta and lambda are Q2.14: 1.0 */
#define BEARING_WEIGHT_MAX 32768u /* 2.0, the upper bound of the paper's weights */
/* Callers keep intensities to 12 bits (the ADC gives 10), so the int32 sums cannot overflow. */
#define BEARING_S_MAX 4095u
#define BEARING_THRESHOLD 8u        /* counts: a sensor below this sees no neighbour */
#define BEARING_BAM_PER_SENSOR 8192 /* 45 deg in bam16 (65536 per turn) */

/* Weights as stored in EEPROM: per physical sensor IR1..IR8. */
typedef struct {
    uint16_t eta[BEARING_SENSORS];    /* Q2.14, 0..2 */
    uint16_t lambda[BEARING_SENSORS]; /* Q2.14, 0..2 */
    uint8_t window;                   /* mona_window_t */
} bearing_weights_t;

/*
 * Coefficients precomputed from the weights, one row per window centre c. The sensor at
 * offset k (-2..2) from c sits at lambda * k * 45 deg, so row c holds, for the sensors
 * c, c+1, c-1, c+2, c-2: eta cos(lambda k 45) (5 values), then for c+1, c-1, c+2, c-2:
 * eta sin(lambda k 45) (4 values; the centre's is 0). All are scaled by one power of two
 * (atan2 does not change) so that the largest magnitude lies in [2^14, 2^15).
 */
#define BEARING_ROW 9u
typedef struct {
    int16_t row[BEARING_SENSORS][BEARING_ROW]; /* Q1.15 after the common scaling */
    uint8_t window;
} bearing_model_t;

typedef struct {
    int16_t angle;        /* bam16: 65536 = 360 deg, 0 = IR1, clockwise (towards IR2) positive */
    uint16_t signal;      /* sum of the five window intensities, counts */
    uint8_t status;       /* mona_bearing_status_t */
    uint8_t active;       /* sensors (of 8) at or above BEARING_THRESHOLD */
    uint8_t saturated;    /* bit i: sensor i saturated (passed through from sampling) */
    uint8_t centre;       /* 0-based sensor at the window centre (0 for the front window) */
    uint16_t range;       /* 0.1 mm, 0 with range_status NONE */
    uint8_t range_status; /* mona_range_status_t */
} bearing_result_t;

/*
 * Range model and bearing correction (docs/bearing-calibration.md, "Range and corrected
 * bearing"), front window only:
 *   l = log2(window sum) Q8; y = H(l) + G(theta) = log2(range / 0.1 mm) Q11; range = 2^y;
 *   angle = theta + C(theta, y).
 * H: 9 nodes at l = 4..12; G: 9 nodes at theta = -30..30 deg (7.5 deg apart); C: 9 x 5 nodes
 * at those theta and range 5..20 cm (2^0.5 apart); linear interpolation, clamped at the ends.
 */
#define CORR_L_NODES 9u
#define CORR_T_NODES 9u
#define CORR_Y_NODES 5u
/* G = -128 marks a theta node where calibration cannot resolve range: the segments on
 * either side of it report range NONE (range 0), the bearing correction still applies. */
#define CORR_G_UNRESOLVED (-128)
#define CORR_FLAG_RANGE 1u
#define CORR_FLAG_BEARING 2u
typedef struct {
    int16_t h[CORR_L_NODES];              /* log2(range / 0.1 mm), Q11 */
    int8_t g[CORR_T_NODES];               /* log2 units, Q5; CORR_G_UNRESOLVED: no range */
    int8_t c[CORR_T_NODES][CORR_Y_NODES]; /* bearing correction, 64 bam16 steps */
    uint8_t flags;                        /* CORR_FLAG_* */
    uint16_t emitter_gain;                /* this robot's own emitter, Q2.14: kept for the host */
} bearing_correction_t;

/* Default weights: eta = lambda = 1, front window. */
void bearing_weights_default(bearing_weights_t *w);

/* Precompute the coefficients (CORDIC in integers: the same bits on every compiler). */
void bearing_model_load(bearing_model_t *m, const bearing_weights_t *w);

/* One bearing from intensities s[8] (IR1..IR8, counts). */
void bearing_compute(const bearing_model_t *m, const uint16_t *s, uint8_t saturated,
                     bearing_result_t *out);

/* Correction off (flags 0, tables 0): Eq. 1-3 unchanged, range NONE. */
void bearing_correction_default(bearing_correction_t *c);

/* Range and corrected bearing for a result of bearing_compute on s[8] (sets out->range,
 * out->range_status and, with the correction on, out->angle). */
void bearing_range(const bearing_correction_t *k, const uint16_t *s, bearing_result_t *out);

/* bearing_compute then bearing_range in one call (what the firmware runs per set). */
void bearing_compute_range(const bearing_model_t *m, const bearing_correction_t *k,
                           const uint16_t *s, uint8_t saturated, bearing_result_t *out);

/* bearing_compute + bearing_range for n rows (the host kernel's reference). */
void bearing_range_batch(const bearing_weights_t *w, const bearing_correction_t *k,
                         const uint16_t *s, const uint8_t *saturated, uint32_t n, int16_t *angle,
                         uint8_t *status, uint16_t *range, uint8_t *range_status);

/* log2(v) in Q8 for v >= 1; exposed for the host tests. */
uint16_t bearing_log2_q8(uint16_t v);

/* A batch of n bearings from s[n][8] (the host kernel's single call per batch). */
void bearing_compute_batch(const bearing_weights_t *w, const uint16_t *s, uint32_t n,
                           int16_t *angle, uint8_t *status, uint8_t *centre);

/* cos and sin of an angle in bam32 (2^32 per turn), Q1.30; exposed for the host tests. */
void bearing_cordic(uint32_t angle_bam32, int32_t *cos_q30, int32_t *sin_q30);

/* atan2(y, x) in bam16 for the kernel's integer sums; exposed for the host tests. */
int16_t bearing_atan2(int32_t y, int32_t x);

/* The kernel's multiplies (inline asm on the AVR, plain C on the host), exposed for the
 * AVR-against-host vector check (test/kernel_vectors.c). */
int32_t bearing_mul_s16_u8(int16_t a, uint8_t b);
int32_t bearing_mul_s16_u16(int16_t a, uint16_t b);
int32_t bearing_mac_s16_u16(int32_t acc, int16_t a, uint16_t b);
int16_t bearing_mulhi_floor(int16_t a, uint8_t b); /* floor(a b / 256) */
/* x and y of the window centred on sensor c (0..7): the AVR's asm sums, for the same check. */
void bearing_window_sums(const bearing_model_t *m, const uint16_t *s, uint8_t c, int32_t *x,
                         int32_t *y);

#endif
