/* Interrupt-driven ADC over ADC0..ADC7: fills measurement sets (sampling.h) back to back. */
#ifndef ADC_H
#define ADC_H

#include <stdint.h>

#include "sampling.h"

/* Start converting: 125 kHz ADC clock, one channel after the other, restarted by the ISR. */
void adc_start(void);

/* Copy the newest complete set into raw; returns 0 when no new set completed since the last. */
uint8_t adc_take_set(sampling_set_t raw);

#endif
