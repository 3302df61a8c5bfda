/* Request dispatch: one request payload in, one reply payload out. Hardware-free. */
#ifndef HANDLER_H
#define HANDLER_H

#include <stdint.h>

#include "mona_protocol.h"

/* Largest reply payload (type + seq + body) the handler produces. */
#define HANDLER_REPLY_MAX MONA_MAX_PAYLOAD

/* Handle one decoded request payload of len bytes; writes the reply, returns its length. */
uint8_t handler_dispatch(const uint8_t *req, uint8_t len, uint8_t *reply);

/* Reply to a frame the decoder rejected (code: a FRAME_ERR_* value). */
uint8_t handler_frame_error(uint8_t code, uint8_t *reply);

#endif
