#include "sampling.h"

void sampling_demodulate(const sampling_set_t raw, uint16_t *s, uint8_t *saturated)
{
    uint8_t sat = 0;
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        uint16_t lo = 0xFFFFu, hi = 0;
        for (uint8_t k = 0; k < SAMPLING_SAMPLES; k++) {
            uint16_t v = raw[k][i];
            lo = v < lo ? v : lo;
            hi = v > hi ? v : hi;
        }
        if (hi >= SAMPLING_ADC_FULL) {
            sat |= (uint8_t)(1u << i);
        }
        uint16_t mid = (uint16_t)((lo + hi) >> 1);
        uint16_t sum_on = 0, sum_off = 0;
        uint8_t n_on = 0;
        for (uint8_t k = 0; k < SAMPLING_SAMPLES; k++) {
            uint16_t v = raw[k][i];
            if (v > mid) {
                sum_on += v;
                n_on++;
            } else {
                sum_off += v;
            }
        }
        uint8_t n_off = (uint8_t)(SAMPLING_SAMPLES - n_on);
        if (n_on == 0) {
            s[i] = 0; /* flat: no modulated light on this channel */
            continue;
        }
        /* mean_on - mean_off = (sum_on n_off - sum_off n_on) / (n_on n_off), rounded */
        uint16_t den = (uint16_t)(n_on * n_off);
        uint16_t num = (uint16_t)(sum_on * n_off - sum_off * n_on);
        s[i] = (uint16_t)((num + den / 2u) / den);
    }
    *saturated = sat;
}
