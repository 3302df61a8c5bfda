/* Mona board firmware: sampling, bearing and the serial protocol loop (docs/firmware-avr.md). */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#include "adc.h"
#include "board.h"
#include "emit.h"
#include "frame.h"
#include "handler.h"
#include "uart.h"

/* The watchdog stays armed across a watchdog reset; disarm it before main runs. */
void wdt_off_at_boot(void) __attribute__((naked, used, section(".init3")));
void wdt_off_at_boot(void)
{
    MCUSR = 0;
    wdt_disable();
}

static uint8_t ee_read(uint16_t addr)
{
    return eeprom_read_byte((const uint8_t *)addr);
}

static void ee_write(uint16_t addr, uint8_t value)
{
    wdt_reset(); /* 3.4 ms per byte on the real part: a commit takes ~150 ms */
    eeprom_update_byte((uint8_t *)addr, value);
}

static const ee_ops_t ee_ops = {ee_read, ee_write};
static device_t dev;
static uint16_t sets_since_frame;
static uint8_t stream_seq;

static void put_uart(uint8_t byte, void *ctx)
{
    (void)ctx;
    uart_putc(byte);
}

static void send(const uint8_t *payload, uint8_t n)
{
    frame_write(payload, n, put_uart, 0);
}

/* A new measurement set: demodulate, bearing, LED, and the streamed frame when due. */
static void on_set(const sampling_set_t raw)
{
    uint8_t saturated;
    sampling_demodulate(raw, dev.s, &saturated);
    bearing_compute_range(&dev.model, &dev.corr.corr, dev.s, saturated, &dev.result);
    BOARD_LED_PORT ^= _BV(BOARD_LED_BIT);
    if (dev.stream_sets && ++sets_since_frame >= dev.stream_sets) {
        static uint8_t frame[HANDLER_REPLY_MAX];
        sets_since_frame = 0;
        send(frame, handler_bearing_reply(&dev, MONA_BEARING_TO_HOST_TYPE, stream_seq++, frame));
    }
}

/* READ_RAW: average the next `sets` sets (the bearing keeps updating meanwhile). */
static void read_raw(uint8_t sets, uint16_t *s, uint8_t *saturated)
{
    static sampling_set_t raw;
    uint16_t sum[BEARING_SENSORS] = {0};
    uint8_t sat = 0;
    for (uint8_t n = 0; n < sets;) {
        wdt_reset();
        if (!adc_take_set(raw)) {
            continue;
        }
        on_set(raw);
        for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
            sum[i] += dev.s[i];
        }
        sat |= dev.result.saturated;
        n++;
    }
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        s[i] = (uint16_t)((sum[i] + sets / 2u) / sets);
    }
    *saturated = sat;
}

int main(void)
{
    static uint8_t rx_buf[MONA_MAX_PAYLOAD + FRAME_CRC_BYTES];
    static uint8_t reply[HANDLER_REPLY_MAX];
    static sampling_set_t raw;
    frame_rx_t rx;

    BOARD_LED_DDR |= _BV(BOARD_LED_BIT);
    dev.ee = &ee_ops;
    dev.read_raw = read_raw;
    dev.set_emit = emit_set;
    handler_init(&dev);
    frame_rx_init(&rx, rx_buf, sizeof rx_buf);
    uart_init();
    emit_init();
    adc_start();
    wdt_enable(WDTO_250MS);
    sei();

    for (;;) {
        wdt_reset();
        if (adc_take_set(raw)) {
            on_set(raw);
        }
        /* Every waiting byte, up to one reply per pass: one byte per pass let a stream at
         * every set read requests at one byte per set (300 B/s) and overrun the ring. */
        uint8_t byte;
        while (uart_getc(&byte)) {
            frame_event_t event = frame_rx_push(&rx, byte);
            uint8_t n = 0;
            if (event == FRAME_OK) {
                n = handler_dispatch(&dev, rx_buf, frame_rx_payload_len(&rx), reply);
            } else if (event != FRAME_NONE) {
                n = handler_frame_error((uint8_t)event, reply);
            }
            if (n) {
                send(reply, n);
                break;
            }
        }
    }
}
