#include "adc.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <string.h>
#include <util/atomic.h>

#include "board.h"

static sampling_set_t sets[2]; /* the ISR fills sets[filling]; the other is the last complete */
static volatile uint8_t filling;
static volatile uint8_t fresh; /* a complete set is waiting */
static uint8_t channel, sample;

void adc_start(void)
{
    ADMUX = BOARD_IR_ADMUX_REF; /* channel 0 */
    ADCSRB = 0;                 /* MUX5 = 0: ADC0..ADC7 */
    DIDR0 = 0xFF;               /* the photodiode pins are analogue only */
    /* Enable, interrupt, prescaler 128 (ADPS2:0 = 7), start the first conversion. */
    ADCSRA = _BV(ADEN) | _BV(ADIE) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0) | _BV(ADSC);
}

ISR(ADC_vect)
{
    sets[filling][sample][channel] = ADC;
    if (++channel == BEARING_SENSORS) {
        channel = 0;
        if (++sample == SAMPLING_SAMPLES) {
            sample = 0;
            filling ^= 1u;
            fresh = 1;
        }
    }
    ADMUX = (uint8_t)(BOARD_IR_ADMUX_REF | channel);
    ADCSRA |= _BV(ADSC); /* single conversions: the next channel starts only once muxed */
}

uint8_t adc_take_set(sampling_set_t raw)
{
    uint8_t got = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        if (fresh) {
            memcpy(raw, sets[filling ^ 1u], sizeof(sampling_set_t));
            fresh = 0;
            got = 1;
        }
    }
    return got;
}
