#include "bearing.h"

#ifdef __AVR__
#include <avr/pgmspace.h>
#define TABLE_U16(t, i) pgm_read_word(&(t)[i])
#define TABLE_U32(t, i) pgm_read_dword(&(t)[i])
#else
#define PROGMEM
#define TABLE_U16(t, i) ((t)[i])
#define TABLE_U32(t, i) ((t)[i])
#endif

/* atan(i / 128) for i = 0..128 in quarter bam16 units: round(atan(i / 128) * 4 * 32768 / pi). */
static const uint16_t atan_table[129] PROGMEM = {
    0,     326,   652,   978,   1303,  1629,  1954,  2279,  2604,  2929,  3253,  3577,  3900,
    4223,  4545,  4867,  5188,  5509,  5829,  6148,  6467,  6784,  7101,  7418,  7733,  8047,
    8361,  8673,  8985,  9296,  9605,  9914,  10221, 10527, 10832, 11136, 11439, 11740, 12040,
    12339, 12637, 12933, 13228, 13522, 13814, 14105, 14394, 14682, 14968, 15253, 15537, 15819,
    16100, 16379, 16656, 16932, 17206, 17479, 17750, 18020, 18288, 18554, 18819, 19083, 19344,
    19604, 19862, 20119, 20374, 20627, 20879, 21129, 21378, 21624, 21870, 22113, 22355, 22595,
    22834, 23070, 23306, 23539, 23771, 24001, 24230, 24457, 24682, 24906, 25128, 25349, 25568,
    25785, 26001, 26215, 26427, 26638, 26848, 27056, 27262, 27467, 27670, 27871, 28072, 28270,
    28467, 28663, 28857, 29050, 29241, 29430, 29619, 29805, 29991, 30175, 30357, 30538, 30718,
    30896, 31073, 31248, 31423, 31595, 31767, 31937, 32106, 32273, 32439, 32604, 32768,
};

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
        uint8_t r1 = (c + 1) & 7, l1 = (c - 1) & 7, r2 = (c + 2) & 7, l2 = (c - 2) & 7;
        const int32_t row[BEARING_ROW] = {v[c][0],  v[r1][1],  v[l1][1], v[r2][3], v[l2][3],
                                          v[r1][2], -v[l1][2], v[r2][4], -v[l2][4]};
        for (uint8_t j = 0; j < BEARING_ROW; j++) {
            m->row[c][j] = (int16_t)((row[j] + half) >> shift);
        }
    }
    m->window = w->window;
}

/* floor(num * 2^15 / den) for 0 <= num <= den < 2^15, den > 0: 15 restoring steps. */
static inline __attribute__((always_inline)) uint16_t ratio_q15(uint16_t num, uint16_t den)
{
    if (num >= den) {
        return 0x8000u;
    }
    uint16_t q = 0;
    /* Unrolled: the loop counter would cost a fifth of the division. */
#define RATIO_STEP()                                                                               \
    do {                                                                                           \
        num <<= 1;                                                                                 \
        q <<= 1;                                                                                   \
        if (num >= den) {                                                                          \
            num -= den;                                                                            \
            q |= 1;                                                                                \
        }                                                                                          \
    } while (0)
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
    RATIO_STEP();
#undef RATIO_STEP
    return q;
}

static inline __attribute__((always_inline)) int16_t atan2_bam16(int32_t y, int32_t x)
{
    uint32_t ax = x < 0 ? (uint32_t)-x : (uint32_t)x;
    uint32_t ay = y < 0 ? (uint32_t)-y : (uint32_t)y;
    /* Keep 15 significant bits of the larger component: the ratio then needs 16-bit steps. */
    uint32_t big = ax > ay ? ax : ay;
    while (big >= 0x800000ul) {
        big >>= 8;
        ax >>= 8;
        ay >>= 8;
    }
    uint16_t top = (uint16_t)(big >> 8); /* big < 2^23 now */
    while (top >= 0x80u) {               /* big >= 2^15: one more bit */
        top >>= 1;
        ax >>= 1;
        ay >>= 1;
    }
    uint8_t steep = ay > ax;
    uint16_t num = (uint16_t)(steep ? ax : ay), den = (uint16_t)(steep ? ay : ax);
    uint16_t t = ratio_q15(num, den);
    uint8_t idx = (uint8_t)(t >> 8);
    uint16_t quarter = TABLE_U16(atan_table, idx);
    if (idx < 128) {
        uint16_t step = TABLE_U16(atan_table, idx + 1) - quarter;
        quarter += (uint16_t)(((uint32_t)step * (uint16_t)(t & 0xFFu) + 128u) >> 8);
    }
    uint16_t a = (uint16_t)((quarter + 2u) >> 2); /* bam16, 0..8192 (45 deg) */
    if (steep) {
        a = 16384u - a;
    }
    if (x < 0) {
        a = 32768u - a;
    }
    if (y < 0) {
        a = (uint16_t)-a;
    }
    return (int16_t)a;
}

int16_t bearing_atan2(int32_t y, int32_t x)
{
    return atan2_bam16(y, x);
}

/* The sensor whose direction is nearest the unweighted all-8 vector (r = 181/256 ~ cos 45). */
static __attribute__((noinline)) uint8_t coarse_centre(const uint16_t *s)
{
    int32_t a = (int32_t)s[0] - s[4];
    int32_t b = (int32_t)s[2] - s[6];
    int32_t p = (int32_t)s[1] - s[5];
    int32_t q = (int32_t)s[7] - s[3];
    int32_t x = a * 256 + (p + q) * 181;
    int32_t y = b * 256 + (p - q) * 181;
    int32_t diag_r = ((x + y) * 181) >> 8; /* towards IR2 */
    int32_t diag_l = ((y - x) * 181) >> 8; /* towards IR4 */
    int32_t dot[BEARING_SENSORS] = {x, diag_r, y, diag_l, -x, -diag_r, -y, -diag_l};
    uint8_t best = 0;
    for (uint8_t i = 1; i < BEARING_SENSORS; i++) {
        if (dot[i] > dot[best]) {
            best = i;
        }
    }
    return best;
}

/* acc += a * b for a signed and b unsigned 16-bit: four hardware multiplies on the AVR
 * (libgcc's __usmulhisi3 costs about twice as much); exact, so the host C gives the same bits. */
static inline __attribute__((always_inline)) void mac(int32_t *acc, int16_t a, uint16_t b)
{
#ifdef __AVR__
    uint8_t zero = 0;
    __asm__("mul   %A1, %A2\n\t"
            "add   %A0, r0\n\t"
            "adc   %B0, r1\n\t"
            "adc   %C0, %3\n\t"
            "adc   %D0, %3\n\t"
            "mulsu %B1, %B2\n\t"
            "add   %C0, r0\n\t"
            "adc   %D0, r1\n\t"
            "mul   %A1, %B2\n\t"
            "add   %B0, r0\n\t"
            "adc   %C0, r1\n\t"
            "adc   %D0, %3\n\t"
            "mulsu %B1, %A2\n\t"
            "sbc   %D0, %3\n\t" /* C is the product's sign: extend it into the top byte */
            "add   %B0, r0\n\t"
            "adc   %C0, r1\n\t"
            "adc   %D0, %3\n\t"
            "clr   __zero_reg__"
            : "+r"(*acc)
            : "a"(a), "a"(b), "r"(zero));
#else
    *acc += (int32_t)a * b;
#endif
}

/* The weighted sums over the window centred on sensor c (inlined: c = 0 folds for front). */
static inline __attribute__((always_inline)) void window_sums(const bearing_model_t *m,
                                                              const uint16_t *s, uint8_t c,
                                                              int32_t *px, int32_t *py,
                                                              uint16_t *signal)
{
    uint16_t s0 = s[c], sr1 = s[(c + 1) & 7], sl1 = s[(c - 1) & 7];
    uint16_t sr2 = s[(c + 2) & 7], sl2 = s[(c - 2) & 7];
    const int16_t *k = m->row[c];
    int32_t x = 0, y = 0;
    mac(&x, k[0], s0);
    mac(&x, k[1], sr1);
    mac(&x, k[2], sl1);
    mac(&x, k[3], sr2);
    mac(&x, k[4], sl2);
    mac(&y, k[5], sr1);
    mac(&y, k[6], sl1);
    mac(&y, k[7], sr2);
    mac(&y, k[8], sl2);
    *px = x;
    *py = y;
    *signal = (uint16_t)(s0 + sr1 + sl1 + sr2 + sl2);
}

void bearing_compute(const bearing_model_t *m, const uint16_t *s, uint8_t saturated,
                     bearing_result_t *out)
{
    uint8_t active = 0;
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        if (s[i] >= BEARING_THRESHOLD) {
            active++;
        }
    }
    int32_t x, y;
    uint8_t c = 0;
    if (m->window == MONA_WINDOW_ROTATING) {
        c = coarse_centre(s);
        window_sums(m, s, c, &x, &y, &out->signal);
    } else {
        window_sums(m, s, 0, &x, &y, &out->signal);
    }
    out->active = active;
    out->saturated = saturated;
    out->centre = c;
    if (active == 0 || (x == 0 && y == 0)) {
        out->status = MONA_BEARING_STATUS_NO_NEIGHBOUR;
        out->angle = 0;
        return;
    }
    out->status = MONA_BEARING_STATUS_OK;
    out->angle = (int16_t)(uint16_t)(atan2_bam16(y, x) + (uint16_t)c * BEARING_BAM_PER_SENSOR);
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
