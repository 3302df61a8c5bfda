/*
 * Request dispatch: one request payload in, one reply payload out. Hardware-free: the device
 * state and the few hardware actions (wait for measurement sets, switch the emitters) come in
 * through device_t, which main.c fills for the board and the host tests fill with fakes.
 */
#ifndef HANDLER_H
#define HANDLER_H

#include <stdint.h>

#include "bearing.h"
#include "mona_protocol.h"
#include "weight_store.h"

/* Largest reply payload (type + seq + body) the handler produces. */
#define HANDLER_REPLY_MAX MONA_MAX_PAYLOAD
#define HANDLER_READ_RAW_MAX_SETS 16u

typedef struct {
    const ee_ops_t *ee;
    store_state_t store;
    corr_state_t corr;
    bearing_model_t model;
    /* the latest measurement set and its bearing */
    uint16_t s[BEARING_SENSORS];
    bearing_result_t result;
    uint8_t emit;         /* mona_emit_t */
    uint16_t stream_sets; /* sets between streamed BEARING frames; 0 = not streaming */
    /* Average the next `sets` measurement sets into s (counts, rounded); sets 1..16. */
    void (*read_raw)(uint8_t sets, uint16_t *s, uint8_t *saturated);
    void (*set_emit)(uint8_t mode);
} device_t;

/* Boot: weights and correction from EEPROM (or defaults) into the model. */
void handler_init(device_t *dev);

/* Handle one decoded request payload of len bytes; writes the reply, returns its length. */
uint8_t handler_dispatch(device_t *dev, const uint8_t *req, uint8_t len, uint8_t *reply);

/* Reply to a frame the decoder rejected (code: a FRAME_ERR_* value). */
uint8_t handler_frame_error(uint8_t code, uint8_t *reply);

/* A BEARING (streamed) or GET_BEARING reply body for the latest result. */
uint8_t handler_bearing_reply(const device_t *dev, uint8_t type, uint8_t seq, uint8_t *reply);

#endif
