#include "handler.h"

#include <string.h>

#include "version.h"

static uint8_t error_reply(uint8_t request_type, uint8_t seq, uint8_t code, uint8_t *reply)
{
    mona_error_to_host_t body = {.request_type = request_type, .code = code};
    reply[0] = MONA_ERROR_TO_HOST_TYPE;
    reply[1] = seq;
    memcpy(&reply[2], &body, sizeof body);
    return 2 + sizeof body;
}

static uint8_t ping_reply(uint8_t seq, uint8_t *reply)
{
    mona_ping_to_host_t body = {
        .fw_major = FW_VERSION_MAJOR,
        .fw_minor = FW_VERSION_MINOR,
        .fw_patch = FW_VERSION_PATCH,
        .proto_major = MONA_PROTO_MAJOR,
        .proto_minor = MONA_PROTO_MINOR,
        .schema_hash = MONA_SCHEMA_HASH,
    };
    reply[0] = MONA_PING_TO_HOST_TYPE;
    reply[1] = seq;
    memcpy(&reply[2], &body, sizeof body); /* little-endian on AVR and on the test host */
    return 2 + sizeof body;
}

uint8_t handler_dispatch(const uint8_t *req, uint8_t len, uint8_t *reply)
{
    uint8_t type = req[0];
    uint8_t seq = req[1];
    uint8_t body_len = (uint8_t)(len - 2);
    switch (type) {
    case MONA_PING_TO_DEVICE_TYPE:
        if (body_len != MONA_PING_TO_DEVICE_LEN) {
            return error_reply(type, seq, MONA_ERROR_BAD_LENGTH, reply);
        }
        return ping_reply(seq, reply);
    default:
        return error_reply(type, seq, MONA_ERROR_UNKNOWN_COMMAND, reply);
    }
}

uint8_t handler_frame_error(uint8_t code, uint8_t *reply)
{
    return error_reply(0, 0, code, reply);
}
