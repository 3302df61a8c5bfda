/* Mona board firmware: serial protocol loop (docs/firmware-avr.md). */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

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

static void put_uart(uint8_t byte, void *ctx)
{
    (void)ctx;
    uart_putc(byte);
}

int main(void)
{
    static uint8_t rx_buf[MONA_MAX_PAYLOAD + FRAME_CRC_BYTES];
    static uint8_t reply[HANDLER_REPLY_MAX];
    frame_rx_t rx;

    frame_rx_init(&rx, rx_buf, sizeof rx_buf);
    uart_init();
    wdt_enable(WDTO_250MS);
    sei();

    for (;;) {
        wdt_reset();
        uint8_t byte;
        if (!uart_getc(&byte)) {
            continue;
        }
        frame_event_t event = frame_rx_push(&rx, byte);
        uint8_t n = 0;
        if (event == FRAME_OK) {
            n = handler_dispatch(rx_buf, frame_rx_payload_len(&rx), reply);
        } else if (event != FRAME_NONE) {
            n = handler_frame_error((uint8_t)event, reply);
        }
        if (n) {
            frame_write(reply, n, put_uart, 0);
        }
    }
}
