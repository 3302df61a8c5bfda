/* SLIP framing with a big-endian CRC-16 trailer (docs/protocols.md). Hardware-free. */
#ifndef FRAME_H
#define FRAME_H

#include <stdint.h>

#include "framing_defs.h"

/* Incremental decoder state; buf holds type, seq, body and the two CRC bytes. */
typedef struct {
    uint8_t *buf;
    uint8_t cap;       /* max_payload + FRAME_CRC_BYTES */
    uint8_t len;       /* bytes stored in buf */
    uint16_t received; /* bytes received for this frame, saturating */
    uint8_t escaped;   /* last byte was SLIP_ESC */
    uint8_t error;     /* frame_event_t error latched until the next END */
} frame_rx_t;

/* Bind a decoder to a buffer of cap bytes (max_payload + FRAME_CRC_BYTES). */
void frame_rx_init(frame_rx_t *rx, uint8_t *buf, uint8_t cap);

/* Feed one received byte; returns FRAME_NONE, FRAME_OK or a FRAME_ERR_* code. */
frame_event_t frame_rx_push(frame_rx_t *rx, uint8_t byte);

/* Payload length (type + seq + body) of the frame just reported FRAME_OK. */
uint8_t frame_rx_payload_len(const frame_rx_t *rx);

/* CRC-16/CCITT-FALSE of len bytes. */
uint16_t frame_crc16(const uint8_t *data, uint8_t len);

/* Byte sink for the encoder. */
typedef void (*frame_put_fn)(uint8_t byte, void *ctx);

/* Send END, stuffed(payload || crc16_be), END through put. */
void frame_write(const uint8_t *payload, uint8_t len, frame_put_fn put, void *ctx);

#endif
