/*
 * Ambient rejection for a modulated neighbour: the neighbour's emitter is a 500 Hz square
 * wave, not locked to our ADC. Each channel is sampled SAMPLING_SAMPLES times per set, 0.86 ms
 * apart, so every set holds samples from both emitter phases; the intensity is the mean of
 * the samples above mid-range minus the mean of those at or below it. A constant ambient
 * offset cancels. Hardware-free (docs/firmware-avr.md, "Sampling").
 */
#ifndef SAMPLING_H
#define SAMPLING_H

#include <stdint.h>

#include "bearing.h"

#define SAMPLING_SAMPLES 4u     /* per channel and set */
#define SAMPLING_ADC_FULL 1023u /* a sample at full scale marks the channel saturated */
#define SAMPLING_ADC_PRESCALER 128u
#define SAMPLING_ADC_CLOCKS 13u /* per conversion */
/* Nominal set duration: 8 channels x SAMPLING_SAMPLES conversions (us, at F_CPU 16 MHz). */
#define SAMPLING_SET_US                                                                            \
    (BEARING_SENSORS * SAMPLING_SAMPLES * SAMPLING_ADC_CLOCKS * SAMPLING_ADC_PRESCALER / 16u)

/* raw[k][i]: sample k of channel i, in conversion order. */
typedef uint16_t sampling_set_t[SAMPLING_SAMPLES][BEARING_SENSORS];

/* Intensities s[8] (counts) and the saturated mask of one set. */
void sampling_demodulate(const sampling_set_t raw, uint16_t *s, uint8_t *saturated);

#endif
