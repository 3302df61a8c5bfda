#include "bearing.h"

#ifdef __AVR__
#include <avr/pgmspace.h>
#define TABLE_U16(t, i) pgm_read_word(&(t)[i])
#define TABLE_U8(t, i) pgm_read_byte(&(t)[i])
#else
#define PROGMEM
#define TABLE_U16(t, i) ((t)[i])
#define TABLE_U8(t, i) ((t)[i])
#endif

/* 24-bit arithmetic where avr-gcc has it (three-byte shifts and compares); same values. */
#ifdef __AVR__
typedef __uint24 u24_t;
#else
typedef uint32_t u24_t;
#endif

/* atan(i / 64) for i = 0..64 in quarter bam16 units: round(atan(i / 64) * 4 * 32768 / pi). */
static const uint16_t atan_table[65] PROGMEM = {
    0,     652,   1303,  1954,  2604,  3253,  3900,  4545,  5188,  5829,  6467,  7101,  7733,
    8361,  8985,  9605,  10221, 10832, 11439, 12040, 12637, 13228, 13814, 14394, 14968, 15537,
    16100, 16656, 17206, 17750, 18288, 18819, 19344, 19862, 20374, 20879, 21378, 21870, 22355,
    22834, 23306, 23771, 24230, 24682, 25128, 25568, 26001, 26427, 26848, 27262, 27670, 28072,
    28467, 28857, 29241, 29619, 29991, 30357, 30718, 31073, 31423, 31767, 32106, 32439, 32768,
};

/* a * b for a signed 16-bit and b unsigned 8-bit: two hardware multiplies on the AVR. */
static inline __attribute__((always_inline)) int32_t mul_s16_u8(int16_t a, uint8_t b)
{
#ifdef __AVR__
    int32_t r;
    __asm__("mul   %A1, %2\n\t"
            "movw  %A0, r0\n\t"
            "mulsu %B1, %2\n\t"
            "mov   %C0, r1\n\t"
            "mov   %D0, r1\n\t"
            "lsl   %D0\n\t"
            "sbc   %D0, %D0\n\t" /* the high product's sign, extended */
            "add   %B0, r0\n\t"
            "clr   __zero_reg__\n\t"
            "adc   %C0, __zero_reg__\n\t"
            "adc   %D0, __zero_reg__"
            : "=&r"(r)
            : "a"(a), "a"(b));
    return r;
#else
    return (int32_t)a * b;
#endif
}

/*
 * floor(a * b / 256) for a signed 16-bit and b unsigned 8-bit, when it fits int16: the low
 * product's low byte does not matter to the floor, so two multiplies and no 32-bit shift.
 */
static inline __attribute__((always_inline)) int16_t mulhi_floor(int16_t a, uint8_t b)
{
#ifdef __AVR__
    int16_t r;
    __asm__("mul   %A1, %2\n\t"
            "mov   %A0, r1\n\t"
            "clr   %B0\n\t"
            "mulsu %B1, %2\n\t"
            "add   %A0, r0\n\t"
            "adc   %B0, r1\n\t"
            "clr   __zero_reg__"
            : "=&r"(r)
            : "a"(a), "a"(b));
    return r;
#else
    return (int16_t)(((int32_t)a * b) >> 8);
#endif
}

/* floor(num * 2^14 / den) for 0 <= num <= den < 2^23, den > 0: 14 restoring steps. */
static inline __attribute__((always_inline)) uint16_t ratio_q14(u24_t num, u24_t den)
{
    if (num >= den) {
        return 0x4000u;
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
#undef RATIO_STEP
    return q;
}

static inline __attribute__((always_inline)) int16_t atan2_bam16(int32_t y, int32_t x)
{
    uint32_t ax = x < 0 ? (uint32_t)-x : (uint32_t)x;
    uint32_t ay = y < 0 ? (uint32_t)-y : (uint32_t)y;
    /* Drop whole bytes until both fit 23 bits: at least 15 significant bits stay. */
    uint32_t big = ax > ay ? ax : ay;
    while (big >= 0x800000ul) {
        big >>= 8;
        ax >>= 8;
        ay >>= 8;
    }
    uint8_t steep = ay > ax;
    u24_t num = (u24_t)(steep ? ax : ay), den = (u24_t)(steep ? ay : ax);
    uint16_t t = ratio_q14(num, den);
    uint8_t idx = (uint8_t)(t >> 8); /* 64 segments, linear in between */
    uint16_t quarter = TABLE_U16(atan_table, idx);
    if (idx < 64) {
        uint16_t step = TABLE_U16(atan_table, idx + 1) - quarter;
        /* step < 2^10: the 16 x 8 hardware product, not libgcc's 16 x 16 -> 32 call */
        quarter += (uint16_t)((uint32_t)(mul_s16_u8((int16_t)step, (uint8_t)t) + 128) >> 8);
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
            : "+&r"(*acc)
            : "a"(a), "a"(b), "r"(zero));
#else
    *acc += (int32_t)a * b;
#endif
}

/* a * b for a signed and b unsigned 16-bit, exact (the kernel's hardware multiply). */
static inline __attribute__((always_inline)) int32_t mul_su(int16_t a, uint16_t b)
{
    int32_t acc = 0;
    mac(&acc, a, b);
    return acc;
}

int32_t bearing_mul_s16_u8(int16_t a, uint8_t b)
{
    return mul_s16_u8(a, b);
}

int16_t bearing_mulhi_floor(int16_t a, uint8_t b)
{
    return mulhi_floor(a, b);
}

int32_t bearing_mul_s16_u16(int16_t a, uint16_t b)
{
    return mul_su(a, b);
}

int32_t bearing_mac_s16_u16(int32_t acc, int16_t a, uint16_t b)
{
    mac(&acc, a, b);
    return acc;
}

/*
 * The weighted sums over the window centred on sensor c. On the AVR one asm block with its
 * registers fixed: each intensity is read once (its byte offset stepped modulo 16 from
 * sensor c - 2 to c + 2) and goes straight into x, y and the signal; the coefficients are read
 * by displacement from the row. The host C gives the same sums (exact integers).
 */
#ifdef __AVR__
/* acc += the coefficient at Z + lo (int16) * v: mac's four products */
#define WS_MAC(acc, lo, hi)                                                                        \
    "ldd   %A[k], Z+" #lo "\n\t"                                                                   \
    "ldd   %B[k], Z+" #hi "\n\t"                                                                   \
    "mul   %A[k], %A[v]\n\t"                                                                       \
    "add   %A[" #acc "], r0\n\t"                                                                   \
    "adc   %B[" #acc "], r1\n\t"                                                                   \
    "adc   %C[" #acc "], %[zero]\n\t"                                                              \
    "adc   %D[" #acc "], %[zero]\n\t"                                                              \
    "mulsu %B[k], %B[v]\n\t"                                                                       \
    "add   %C[" #acc "], r0\n\t"                                                                   \
    "adc   %D[" #acc "], r1\n\t"                                                                   \
    "mul   %A[k], %B[v]\n\t"                                                                       \
    "add   %B[" #acc "], r0\n\t"                                                                   \
    "adc   %C[" #acc "], r1\n\t"                                                                   \
    "adc   %D[" #acc "], %[zero]\n\t"                                                              \
    "mulsu %B[k], %A[v]\n\t"                                                                       \
    "sbc   %D[" #acc "], %[zero]\n\t"                                                              \
    "add   %B[" #acc "], r0\n\t"                                                                   \
    "adc   %C[" #acc "], r1\n\t"                                                                   \
    "adc   %D[" #acc "], %[zero]\n\t"
/* v = the next sensor's intensity (offset + 2 modulo 16), added to the signal */
#define WS_NEXT                                                                                    \
    "subi  %[t], 0xFE\n\t"                                                                         \
    "andi  %[t], 14\n\t"                                                                           \
    "movw  %A[p], %A[s]\n\t"                                                                       \
    "add   %A[p], %[t]\n\t"                                                                        \
    "adc   %B[p], %[zero]\n\t"                                                                     \
    "ld    %A[v], %a[p]+\n\t"                                                                      \
    "ld    %B[v], %a[p]\n\t"                                                                       \
    "add   %A[sig], %A[v]\n\t"                                                                     \
    "adc   %B[sig], %B[v]\n\t"
#endif

static inline __attribute__((always_inline)) void window_sums(const bearing_model_t *m,
                                                              const uint16_t *s, uint8_t c,
                                                              int32_t *px, int32_t *py,
                                                              uint16_t *signal)
{
    const int16_t *k = m->row[c];
#ifdef __AVR__
    int32_t x, y;
    uint16_t sig, v, kv;
    const uint16_t *p;
    uint8_t t = (uint8_t)(c << 1), zero;
    __asm__("clr   %[zero]\n\t"
            "clr   %A[x]\n\t"
            "clr   %B[x]\n\t"
            "movw  %C[x], %A[x]\n\t"
            "movw  %A[y], %A[x]\n\t"
            "movw  %C[y], %A[x]\n\t"
            "movw  %A[sig], %A[x]\n\t"
            "subi  %[t], 6\n\t"                       /* c - 3: WS_NEXT steps to c - 2 first */
            WS_NEXT WS_MAC(x, 8, 9) WS_MAC(y, 16, 17) /* c - 2 */
            WS_NEXT WS_MAC(x, 4, 5) WS_MAC(y, 12, 13) /* c - 1 */
            WS_NEXT WS_MAC(x, 0, 1)                   /* c */
            WS_NEXT WS_MAC(x, 2, 3) WS_MAC(y, 10, 11) /* c + 1 */
            WS_NEXT WS_MAC(x, 6, 7) WS_MAC(y, 14, 15) /* c + 2 */
            "clr   __zero_reg__"
            : [x] "=&r"(x), [y] "=&r"(y), [sig] "=&r"(sig), [v] "=&a"(v), [k] "=&a"(kv),
              [p] "=&e"(p), [t] "+d"(t), [zero] "=&r"(zero)
            : [s] "r"(s), "z"(k)
            : "memory");
    *px = x;
    *py = y;
    *signal = sig;
#else
    uint16_t s0 = s[c], sr1 = s[(c + 1) & 7], sl1 = s[(c - 1) & 7];
    uint16_t sr2 = s[(c + 2) & 7], sl2 = s[(c - 2) & 7];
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
#endif
}

void bearing_window_sums(const bearing_model_t *m, const uint16_t *s, uint8_t c, int32_t *x,
                         int32_t *y)
{
    uint16_t signal;
    window_sums(m, s, c & 7u, x, y, &signal);
}

/* One bearing; `rotating` selects the active-count loop with the centre search, so the front
 * window does not pay for it. */
static inline __attribute__((always_inline)) void compute(const bearing_model_t *m,
                                                          const uint16_t *s, uint8_t saturated,
                                                          bearing_result_t *out, uint8_t rotating)
{
    uint8_t active = 0, c = 0;
    if (rotating) {
        /* the centre is the first of the largest intensities (a tie between two sensors goes
         * to the lower index, IR1 before IR8 at the wrap) */
        uint16_t top = 0;
        for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
            uint16_t v = s[i];
            if (v >= BEARING_THRESHOLD) {
                active++;
            }
            if (v > top) {
                top = v;
                c = i;
            }
        }
    } else {
        for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
            if (s[i] >= BEARING_THRESHOLD) {
                active++;
            }
        }
    }
    int32_t x, y;
    window_sums(m, s, c, &x, &y, &out->signal);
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

/* log2(1 + i / 256) in Q8, i = 0..255, and 2^(i / 128) in Q14, i = 0..127: one table read
 * each, no interpolation (0.4 % of a range at most; H is fitted through the same log2). */
static const uint8_t log2_table[256] PROGMEM = {
    0,   1,   3,   4,   6,   7,   9,   10,  11,  13,  14,  16,  17,  18,  20,  21,  22,  24,  25,
    26,  28,  29,  30,  32,  33,  34,  36,  37,  38,  40,  41,  42,  44,  45,  46,  47,  49,  50,
    51,  52,  54,  55,  56,  57,  59,  60,  61,  62,  63,  65,  66,  67,  68,  69,  71,  72,  73,
    74,  75,  77,  78,  79,  80,  81,  82,  84,  85,  86,  87,  88,  89,  90,  92,  93,  94,  95,
    96,  97,  98,  99,  100, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111, 112, 113, 114, 116,
    117, 118, 119, 120, 121, 122, 123, 124, 125, 126, 127, 128, 129, 130, 131, 132, 133, 134, 135,
    136, 137, 138, 139, 140, 141, 142, 143, 144, 145, 146, 147, 148, 149, 150, 151, 152, 153, 154,
    155, 155, 156, 157, 158, 159, 160, 161, 162, 163, 164, 165, 166, 167, 168, 169, 169, 170, 171,
    172, 173, 174, 175, 176, 177, 178, 178, 179, 180, 181, 182, 183, 184, 185, 185, 186, 187, 188,
    189, 190, 191, 192, 192, 193, 194, 195, 196, 197, 198, 198, 199, 200, 201, 202, 203, 203, 204,
    205, 206, 207, 208, 208, 209, 210, 211, 212, 212, 213, 214, 215, 216, 216, 217, 218, 219, 220,
    220, 221, 222, 223, 224, 224, 225, 226, 227, 228, 228, 229, 230, 231, 231, 232, 233, 234, 234,
    235, 236, 237, 238, 238, 239, 240, 241, 241, 242, 243, 244, 244, 245, 246, 247, 247, 248, 249,
    249, 250, 251, 252, 252, 253, 254, 255, 255,
};
static const uint16_t exp2_table[128] PROGMEM = {
    16384, 16473, 16562, 16652, 16743, 16834, 16925, 17017, 17109, 17202, 17296, 17390, 17484,
    17579, 17674, 17770, 17867, 17964, 18061, 18160, 18258, 18357, 18457, 18557, 18658, 18759,
    18861, 18963, 19066, 19170, 19274, 19379, 19484, 19590, 19696, 19803, 19911, 20019, 20127,
    20237, 20347, 20457, 20568, 20680, 20792, 20905, 21019, 21133, 21247, 21363, 21479, 21595,
    21713, 21831, 21949, 22068, 22188, 22309, 22430, 22552, 22674, 22797, 22921, 23045, 23170,
    23296, 23423, 23550, 23678, 23806, 23936, 24066, 24196, 24328, 24460, 24593, 24726, 24860,
    24995, 25131, 25268, 25405, 25543, 25681, 25821, 25961, 26102, 26244, 26386, 26530, 26674,
    26818, 26964, 27110, 27258, 27406, 27554, 27704, 27855, 28006, 28158, 28311, 28464, 28619,
    28774, 28931, 29088, 29246, 29405, 29564, 29725, 29886, 30048, 30212, 30376, 30541, 30706,
    30873, 31041, 31209, 31379, 31549, 31720, 31893, 32066, 32240, 32415, 32591,
};

/* log2(v) in Q8, v >= 1: normalise by a byte, a nibble, two bits and one bit (a loop of
 * single shifts took up to 15), then the table. On the AVR one asm block: the byte steps
 * as swaps and masks, the exponent and the index in registers GCC would shuffle. */
static inline __attribute__((always_inline)) uint16_t log2_q8(uint16_t v)
{
#ifdef __AVR__
    uint8_t n, t;
    __asm__("ldi   %[n], 15\n\t"
            "tst   %B[v]\n\t"
            "brne  1f\n\t"
            "mov   %B[v], %A[v]\n\t"
            "clr   %A[v]\n\t"
            "ldi   %[n], 7\n"
            "1:\n\t"
            "cpi   %B[v], 0x10\n\t"
            "brsh  2f\n\t"
            "swap  %B[v]\n\t" /* the high nibble is 0 */
            "swap  %A[v]\n\t"
            "mov   %[t], %A[v]\n\t"
            "andi  %[t], 0x0F\n\t"
            "or    %B[v], %[t]\n\t"
            "andi  %A[v], 0xF0\n\t"
            "subi  %[n], 4\n"
            "2:\n\t"
            "cpi   %B[v], 0x40\n\t"
            "brsh  3f\n\t"
            "lsl   %A[v]\n\t"
            "rol   %B[v]\n\t"
            "lsl   %A[v]\n\t"
            "rol   %B[v]\n\t"
            "subi  %[n], 2\n"
            "3:\n\t"
            "tst   %B[v]\n\t"
            "brmi  4f\n\t"
            "lsl   %A[v]\n\t"
            "rol   %B[v]\n\t"
            "dec   %[n]\n"
            "4:\n\t"
            "lsl   %A[v]\n\t" /* the 8 bits below the top one index the table */
            "rol   %B[v]"
            : [v] "+d"(v), [n] "=&d"(n), [t] "=&d"(t));
    return (uint16_t)((uint16_t)n << 8) | TABLE_U8(log2_table, (uint8_t)(v >> 8));
#else
    uint8_t n = 15;
    if (!(v & 0xFF00u)) {
        v <<= 8;
        n = 7;
    }
    uint8_t hi = (uint8_t)(v >> 8), lo = (uint8_t)v;
    if (!(hi & 0xF0u)) {
        hi = (uint8_t)((uint8_t)(hi << 4) | (uint8_t)(lo >> 4));
        lo = (uint8_t)(lo << 4);
        n -= 4;
    }
    v = (uint16_t)((uint16_t)hi << 8) | lo;
    if (!(hi & 0xC0u)) {
        v = (uint16_t)(v << 2);
        n -= 2;
    }
    if (!(v & 0x8000u)) {
        v = (uint16_t)(v << 1);
        n--;
    }
    /* the 8 bits below the top one index the table */
    uint8_t i = (uint8_t)((uint16_t)(v << 1) >> 8);
    return (uint16_t)((uint16_t)n << 8) + TABLE_U8(log2_table, i);
#endif
}

uint16_t bearing_log2_q8(uint16_t v)
{
    return log2_q8(v);
}

/* Clamped node index and 0..256 fraction for an axis position p (one node = 256). */
typedef struct {
    uint8_t i;
    uint16_t f;
} node_t;

static inline __attribute__((always_inline)) node_t node_at(int16_t p, uint8_t last)
{
    node_t n;
    if (p <= 0) {
        n.i = 0;
        n.f = 0;
    } else if (p >= (int16_t)((uint16_t)last << 8)) {
        n.i = (uint8_t)(last - 1);
        n.f = 256;
    } else {
        n.i = (uint8_t)((uint16_t)p >> 8);
        n.f = (uint8_t)p;
    }
    return n;
}

/* v0 (256 - f) + v1 f for 0 <= f < 256 and int8 v, as v1 f - v0 f + v0 * 256: the sum fits
 * int16, the terms may not, so they add modulo 2^16 (two 8 x 8 signed-unsigned products). */
static inline __attribute__((always_inline)) int16_t lerp8_byte(int8_t v0, int8_t v1, uint8_t f)
{
#ifdef __AVR__
    int16_t r;
    __asm__("mulsu %2, %3\n\t"
            "movw  %A0, r0\n\t"
            "mulsu %1, %3\n\t"
            "sub   %A0, r0\n\t"
            "sbc   %B0, r1\n\t"
            "add   %B0, %1\n\t"
            "clr   __zero_reg__"
            : "=&r"(r)
            : "a"(v0), "a"(v1), "a"(f));
    return r;
#else
    uint16_t step = (uint16_t)((uint16_t)(v1 - v0) * f); /* modulo 2^16 */
    return (int16_t)(uint16_t)((uint16_t)(v0 * 256) + step);
#endif
}

/* The same for 0 <= f <= 256. */
static inline __attribute__((always_inline)) int16_t lerp8(int8_t v0, int8_t v1, uint16_t f)
{
    if (f == 256) {
        return (int16_t)(v1 * 256);
    }
    return lerp8_byte(v0, v1, (uint8_t)f);
}

/* floor((a (256 - f) + b f) / 256) for int16 a, b and 0 < f < 256 (it fits int16): four
 * 8 x 8 products into 24 bits, of which the upper two are the result. */
static inline __attribute__((always_inline)) int16_t blend_hi(int16_t a, int16_t b, uint8_t f)
{
#ifdef __AVR__
    int16_t r;
    uint8_t lo, w = (uint8_t)(0u - f), zero = 0;
    __asm__("mul   %A3, %5\n\t"
            "mov   %1, r0\n\t"
            "mov   %A0, r1\n\t"
            "mulsu %B3, %5\n\t"
            "clr   %B0\n\t"
            "add   %A0, r0\n\t"
            "adc   %B0, r1\n\t" /* the byte above: mod 2^24, the sum fits */
            "mul   %A4, %6\n\t"
            "add   %1, r0\n\t"
            "adc   %A0, r1\n\t"
            "adc   %B0, %2\n\t"
            "mulsu %B4, %6\n\t"
            "add   %A0, r0\n\t"
            "adc   %B0, r1\n\t"
            "clr   __zero_reg__"
            : "=&r"(r), "=&r"(lo)
            : "r"(zero), "a"(a), "a"(b), "a"(w), "a"(f));
    (void)lo;
    return r;
#else
    return (int16_t)(((int32_t)a * (256 - f) + (int32_t)b * f) >> 8);
#endif
}

/* (e + 2^(13 - n)) >> (14 - n) for 6 <= n <= 13 and e < 2^15, as (e 2^(n - 6) + 128) >> 8:
 * one 16 x 8 product in place of a loop of up to 8 shifts. */
static inline __attribute__((always_inline)) uint16_t exp2_round(uint16_t e, uint8_t n)
{
#ifdef __AVR__
    uint16_t r;
    uint8_t k = (uint8_t)(n - 6u), p, lo;
    __asm__("ldi   %[p], 1\n\t" /* p = 2^k, k = 0..7, from its bits */
            "sbrc  %[k], 1\n\t"
            "ldi   %[p], 4\n\t"
            "sbrc  %[k], 0\n\t"
            "lsl   %[p]\n\t"
            "sbrc  %[k], 2\n\t"
            "swap  %[p]\n\t"
            "mul   %A[e], %[p]\n\t"
            "mov   %[lo], r0\n\t"
            "mov   %A[r], r1\n\t"
            "mul   %B[e], %[p]\n\t"
            "clr   %B[r]\n\t"
            "add   %A[r], r0\n\t"
            "adc   %B[r], r1\n\t"
            "clr   __zero_reg__\n\t"
            "lsl   %[lo]\n\t" /* + 128: the low byte's top bit carries */
            "adc   %A[r], __zero_reg__\n\t"
            "adc   %B[r], __zero_reg__"
            : [r] "=&r"(r), [p] "=&d"(p), [lo] "=&r"(lo)
            : [e] "r"(e), [k] "r"(k));
    return r;
#else
    return (uint16_t)((e >> (13 - n)) + 1u) >> 1;
#endif
}

/* The front window's sum is out->signal: IR1 + IR2 + IR8 + IR3 + IR7. Not inlined into
 * bearing_compute_range: its own registers cost fewer saves than the shared allocation. */
static __attribute__((noinline)) void range(const bearing_correction_t *k, bearing_result_t *out)
{
#ifdef __AVR__
    __asm__("" : "+b"(out)); /* out in Y or Z: its fields by displacement, not X's adiw/sbiw */
#endif
    uint16_t total = out->signal;
    uint8_t flags = k->flags;
    if (!(flags & CORR_FLAG_RANGE) || out->status != MONA_BEARING_STATUS_OK || out->centre != 0 ||
        total == 0) {
        out->range = 0;
        out->range_status = MONA_RANGE_STATUS_NONE;
        return;
    }
    uint16_t ell = log2_q8(total);
    /* the status a resolved range gets, while ell is at hand */
    uint8_t ok_status;
    if ((out->saturated & 0xC7u) || ell > (12u << 8)) {
        ok_status = MONA_RANGE_STATUS_NEARER;
    } else if (ell < (4u << 8)) {
        ok_status = MONA_RANGE_STATUS_FARTHER;
    } else {
        ok_status = MONA_RANGE_STATUS_OK;
    }
    int16_t angle = out->angle;
    /* theta nodes 7.5 deg = 65536 / 48 bam16 apart: node units are bam16 x 48 / 256, i.e.
     * floor(3 bam16 / 16); -30 deg is 4 nodes below 0 */
    /* floor(3 a / 16) = floor(48 a / 256): one 16 x 8 product, its middle bytes */
    int16_t a3_16 = mulhi_floor(angle, 48);
    node_t t = node_at((int16_t)(a3_16 + (4 << 8)), CORR_T_NODES - 1);
    node_t l = node_at((int16_t)(ell - (4u << 8)), CORR_L_NODES - 1);
    int16_t h0 = k->h[l.i], h1 = k->h[l.i + 1]; /* 0..32767: the difference fits int16 */
    int16_t h = l.f == 256 ? h1 : (int16_t)(h0 + mulhi_floor((int16_t)(h1 - h0), (uint8_t)l.f));
    /* an unresolved node (CORR_G_UNRESOLVED): no range on its segments, and G = 0 there in y,
     * which still places the bearing correction (the host fits C with this y) */
    const int8_t *gp = &k->g[t.i];
#ifdef __AVR__
    __asm__("" : "+b"(gp)); /* Y or Z: g[i + 1] by displacement */
#endif
    int8_t g0 = gp[0], g1 = gp[1];
    uint8_t resolved = 1;
    if (g0 == CORR_G_UNRESOLVED) {
        g0 = 0;
        resolved = 0;
    }
    if (g1 == CORR_G_UNRESOLVED) {
        g1 = 0;
        resolved = 0;
    }
    int16_t g = lerp8(g0, g1, t.f) >> 2;
    int16_t y = (int16_t)(uint16_t)((uint16_t)h + (uint16_t)g); /* may wrap above 32767 */
    if (y < 0) {
        y = (h > 0 && g > 0) ? 32767 : 0; /* wrapped past 32767, or truly negative */
    }
    uint16_t r = 0;
    uint8_t status = MONA_RANGE_STATUS_NONE;
    if (resolved) {
        /* 2^y: the Q14 mantissa from the table, then the integer part as a shift */
        uint8_t yh = (uint8_t)((uint16_t)y >> 8), yl = (uint8_t)y;
        uint8_t n = (uint8_t)(yh >> 3);
        /* (y & 2047) >> 4 from the bytes: no 16-bit shift loop */
        uint8_t i = (uint8_t)((uint8_t)((uint8_t)(yh << 4) | (uint8_t)(yl >> 4)) & 0x7Fu);
        uint16_t e = TABLE_U16(exp2_table, i);
        if (n >= 14) {
            r = n == 14 ? e : (e & 0x8000u ? 0xFFFFu : (uint16_t)(e << 1)); /* n <= 15 */
        } else if (n >= 6) {
            r = exp2_round(e, n);
        } else {
            r = (uint16_t)((e >> (13 - n)) + 1u) >> 1; /* (e + 2^(13-n)) >> (14-n) */
        }
        status = ok_status;
    }
    out->range = r;
    out->range_status = status;
    if (flags & CORR_FLAG_BEARING) {
        /* 5 cm (log2(500) in Q11) is node 0; one node is 0.5 = 1024 */
        node_t v = node_at((int16_t)((y - 18362) >> 2), CORR_Y_NODES - 1);
        const int8_t *c0 = &k->c[0][0] + (uint8_t)(t.i * CORR_Y_NODES) + v.i,
                     *c1 = c0 + CORR_Y_NODES;
        int16_t a = lerp8(c0[0], c1[0], t.f);
        int16_t b = lerp8(c0[1], c1[1], t.f);
        /* s = floor(sum / 256) for sum = a (256 - f) + b f; (sum + 512) >> 10 = (s + 2) >> 2 */
        int16_t s;
        if (v.f == 0) {
            s = a;
        } else if (v.f == 256) {
            s = b;
        } else {
            s = blend_hi(a, b, (uint8_t)v.f);
        }
        int16_t delta = (int16_t)(s + 2) >> 2;
        out->angle = (int16_t)(uint16_t)((uint16_t)angle + (uint16_t)delta);
    }
}

void bearing_compute(const bearing_model_t *m, const uint16_t *s, uint8_t saturated,
                     bearing_result_t *out)
{
    compute(m, s, saturated, out, m->window == MONA_WINDOW_ROTATING);
}

void bearing_range(const bearing_correction_t *k, const uint16_t *s, bearing_result_t *out)
{
    (void)s;
    range(k, out);
}

/* One function for both: the call and its register saves are paid once (about 100 cycles). */
void bearing_compute_range(const bearing_model_t *m, const bearing_correction_t *k,
                           const uint16_t *s, uint8_t saturated, bearing_result_t *out)
{
    compute(m, s, saturated, out, m->window == MONA_WINDOW_ROTATING);
    range(k, out);
}
