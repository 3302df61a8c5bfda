#include "frame.h"

#include "crc16.h"

void frame_rx_init(frame_rx_t *rx, uint8_t *buf, uint8_t cap)
{
    rx->buf = buf;
    rx->cap = cap;
    rx->len = 0;
    rx->received = 0;
    rx->escaped = 0;
    rx->error = FRAME_NONE;
}

uint16_t frame_crc16(const uint8_t *data, uint8_t len)
{
    uint16_t crc = FRAME_CRC_INIT;
    for (uint8_t i = 0; i < len; i++) {
        crc = crc16_update(crc, data[i]);
    }
    return crc;
}

static frame_event_t end_of_frame(frame_rx_t *rx)
{
    frame_event_t event;
    if (rx->received == 0) {
        event = FRAME_NONE; /* idle line, or the leading END of a frame */
    } else if (rx->error != FRAME_NONE) {
        event = (frame_event_t)rx->error;
    } else if (rx->escaped) {
        event = FRAME_ERR_BAD_STUFFING; /* ESC directly before END */
    } else if (rx->len < FRAME_HEADER_BYTES + FRAME_CRC_BYTES) {
        event = FRAME_ERR_TRUNCATED;
    } else if (frame_crc16(rx->buf, rx->len) != 0) {
        event = FRAME_ERR_BAD_CRC; /* CRC over payload || crc_be is zero when intact */
    } else {
        event = FRAME_OK;
    }
    uint8_t len = rx->len;
    frame_rx_init(rx, rx->buf, rx->cap);
    if (event == FRAME_OK) {
        rx->len = len; /* keep the payload readable until the next byte arrives */
    }
    return event;
}

frame_event_t frame_rx_push(frame_rx_t *rx, uint8_t byte)
{
    if (byte == SLIP_END) {
        return end_of_frame(rx);
    }
    if (rx->received == 0) {
        rx->len = 0; /* a new frame overwrites the one last reported */
    }
    if (rx->received < UINT16_MAX) {
        rx->received++;
    }
    if (rx->error != FRAME_NONE) {
        return FRAME_NONE;
    }
    if (rx->escaped) {
        rx->escaped = 0;
        if (byte == SLIP_ESC_END) {
            byte = SLIP_END;
        } else if (byte == SLIP_ESC_ESC) {
            byte = SLIP_ESC;
        } else {
            rx->error = FRAME_ERR_BAD_STUFFING;
            return FRAME_NONE;
        }
    } else if (byte == SLIP_ESC) {
        rx->escaped = 1;
        return FRAME_NONE;
    }
    if (rx->len >= rx->cap) {
        rx->error = FRAME_ERR_OVERSIZED;
        return FRAME_NONE;
    }
    rx->buf[rx->len++] = byte;
    return FRAME_NONE;
}

uint8_t frame_rx_payload_len(const frame_rx_t *rx)
{
    return (uint8_t)(rx->len - FRAME_CRC_BYTES);
}

static void put_stuffed(uint8_t byte, frame_put_fn put, void *ctx)
{
    if (byte == SLIP_END) {
        put(SLIP_ESC, ctx);
        put(SLIP_ESC_END, ctx);
    } else if (byte == SLIP_ESC) {
        put(SLIP_ESC, ctx);
        put(SLIP_ESC_ESC, ctx);
    } else {
        put(byte, ctx);
    }
}

void frame_write(const uint8_t *payload, uint8_t len, frame_put_fn put, void *ctx)
{
    uint16_t crc = frame_crc16(payload, len);
    put(SLIP_END, ctx);
    for (uint8_t i = 0; i < len; i++) {
        put_stuffed(payload[i], put, ctx);
    }
    put_stuffed((uint8_t)(crc >> 8), put, ctx);
    put_stuffed((uint8_t)crc, put, ctx);
    put(SLIP_END, ctx);
}
