#include "handler.h"

#include <string.h>

#include "sampling.h"
#include "version.h"

#define F32_SIGN 0x80000000ul
#define F32_EXP_MASK 0x7F800000ul
#define F32_TWO 0x40000000ul /* 2.0f */

static __attribute__((noinline)) uint8_t error_reply(uint8_t request_type, uint8_t seq,
                                                     uint8_t code, uint8_t *reply)
{
    mona_error_to_host_t body = {.request_type = request_type, .code = code};
    reply[0] = MONA_ERROR_TO_HOST_TYPE;
    reply[1] = seq;
    memcpy(&reply[2], &body, sizeof body);
    return 2 + sizeof body;
}

/* Header plus a body copied as it is: the structs are packed and both ends little-endian. */
static __attribute__((noinline)) uint8_t body_reply(uint8_t type, uint8_t seq, const void *body,
                                                    uint8_t n, uint8_t *reply)
{
    reply[0] = type;
    reply[1] = seq;
    memcpy(&reply[2], body, n);
    return (uint8_t)(2u + n);
}

/* Check a float32 weight by its bits (no float library): MONA_ERROR_NONE or the reason. */
static uint8_t check_weight_bits(uint32_t bits)
{
    if ((bits & F32_EXP_MASK) == F32_EXP_MASK) {
        return MONA_ERROR_NOT_FINITE;
    }
    if ((bits & F32_SIGN) && (bits & ~F32_SIGN)) {
        return MONA_ERROR_OUT_OF_RANGE; /* negative; -0.0 is 0 */
    }
    if ((bits & ~F32_SIGN) > F32_TWO) {
        return MONA_ERROR_OUT_OF_RANGE;
    }
    return MONA_ERROR_NONE;
}

/* round(v * 2^14), half up, for a float32 0 <= v <= 2 given by its bits. */
static uint16_t weight_to_q14(uint32_t bits)
{
    uint8_t exp = (uint8_t)((bits & F32_EXP_MASK) >> 23);
    if (exp == 0) {
        return 0; /* zero or subnormal: far below 2^-15 */
    }
    uint32_t mantissa = (bits & 0x7FFFFFul) | 0x800000ul; /* v = mantissa * 2^(exp - 150) */
    int16_t shift = (int16_t)(136 - exp);                 /* v * 2^14 = mantissa >> shift */
    if (shift > 24) {
        return 0;
    }
    return (uint16_t)((mantissa + (1ul << (shift - 1))) >> shift);
}

/* The float32 bits of q / 2^14 for a Q2.14 weight (exact). */
static uint32_t q14_to_weight(uint16_t q)
{
    if (q == 0) {
        return 0;
    }
    uint8_t top = 15;
    while (!(q & (1u << top))) {
        top--;
    }
    uint32_t exp = (uint32_t)(top - 14 + 127);
    uint32_t mantissa = ((uint32_t)q << (23 - top)) & 0x7FFFFFul;
    return exp << 23 | mantissa;
}

static void load_model(device_t *dev)
{
    bearing_model_load(&dev->model, &dev->store.weights);
}

void handler_init(device_t *dev)
{
    store_load(dev->ee, &dev->store);
    corr_store_load(dev->ee, &dev->corr);
    load_model(dev);
}

static uint8_t info_reply(const device_t *dev, uint8_t seq, uint8_t *reply)
{
    mona_info_to_host_t body = {
        .fw_major = FW_VERSION_MAJOR,
        .fw_minor = FW_VERSION_MINOR,
        .fw_patch = FW_VERSION_PATCH,
        .proto_major = MONA_PROTO_MAJOR,
        .proto_minor = MONA_PROTO_MINOR,
        .schema_hash = MONA_SCHEMA_HASH,
        .weight_status = dev->store.status,
        .weight_seq = dev->store.seq,
        .robot_id = dev->store.robot_id,
        .window = dev->store.weights.window,
        .emit = dev->emit,
        .samples = SAMPLING_SAMPLES,
        .set_us = SAMPLING_SET_US,
        .correction_status = dev->corr.status,
        .correction_seq = dev->corr.seq,
        .correction_flags = dev->corr.corr.flags,
    };
    return body_reply(MONA_INFO_TO_HOST_TYPE, seq, &body, sizeof body, reply);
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
    return body_reply(MONA_PING_TO_HOST_TYPE, seq, &body, sizeof body, reply);
}

uint8_t handler_bearing_reply(const device_t *dev, uint8_t type, uint8_t seq, uint8_t *reply)
{
    mona_get_bearing_to_host_t body = {
        .status = dev->result.status,
        .angle = dev->result.angle,
        .signal = dev->result.signal,
        .active = dev->result.active,
        .saturated = dev->result.saturated,
        .centre = dev->result.centre,
        .range = dev->result.range,
        .range_status = dev->result.range_status,
    };
    memcpy(body.s, dev->s, sizeof body.s);
    return body_reply(type, seq, &body, sizeof body, reply);
}

static uint8_t read_raw(device_t *dev, uint8_t seq, const uint8_t *body, uint8_t *reply)
{
    mona_read_raw_to_device_t req;
    memcpy(&req, body, sizeof req);
    if (req.sets == 0 || req.sets > HANDLER_READ_RAW_MAX_SETS) {
        return error_reply(MONA_READ_RAW_TO_DEVICE_TYPE, seq, MONA_ERROR_OUT_OF_RANGE, reply);
    }
    if (dev->stream_sets) {
        return error_reply(MONA_READ_RAW_TO_DEVICE_TYPE, seq, MONA_ERROR_BUSY, reply);
    }
    uint16_t s[BEARING_SENSORS];
    uint8_t saturated;
    dev->read_raw(req.sets, s, &saturated);
    mona_read_raw_to_host_t out = {.sets = req.sets, .saturated = saturated};
    memcpy(out.s, s, sizeof s);
    return body_reply(MONA_READ_RAW_TO_HOST_TYPE, seq, &out, sizeof out, reply);
}

static uint8_t stream(device_t *dev, uint8_t seq, const uint8_t *body, uint8_t *reply)
{
    mona_stream_to_device_t req;
    memcpy(&req, body, sizeof req);
    dev->stream_sets = req.sets;
    mona_stream_to_host_t out = {.sets = dev->stream_sets};
    return body_reply(MONA_STREAM_TO_HOST_TYPE, seq, &out, sizeof out, reply);
}

static uint8_t get_weights(const device_t *dev, uint8_t seq, uint8_t *reply)
{
    mona_get_weights_to_host_t out = {
        .window = dev->store.weights.window,
        .robot_id = dev->store.robot_id,
        .weight_status = dev->store.status,
        .weight_seq = dev->store.seq,
    };
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        uint32_t eta = q14_to_weight(dev->store.weights.eta[i]);
        uint32_t lam = q14_to_weight(dev->store.weights.lambda[i]);
        memcpy(&out.eta[i], &eta, sizeof eta);
        memcpy(&out.lam[i], &lam, sizeof lam);
    }
    return body_reply(MONA_GET_WEIGHTS_TO_HOST_TYPE, seq, &out, sizeof out, reply);
}

static uint8_t set_weights(device_t *dev, uint8_t seq, const uint8_t *body, uint8_t *reply)
{
    const uint8_t type = MONA_SET_WEIGHTS_TO_DEVICE_TYPE;
    mona_set_weights_to_device_t req;
    memcpy(&req, body, sizeof req);
    if (dev->stream_sets) {
        return error_reply(type, seq, MONA_ERROR_BUSY, reply);
    }
    uint32_t bits[2 * BEARING_SENSORS];
    memcpy(bits, req.eta, sizeof req.eta);
    memcpy(bits + BEARING_SENSORS, req.lam, sizeof req.lam);
    uint8_t worst = MONA_ERROR_NONE; /* NOT_FINITE outranks OUT_OF_RANGE */
    for (uint8_t i = 0; i < 2 * BEARING_SENSORS; i++) {
        uint8_t code = check_weight_bits(bits[i]);
        if (code == MONA_ERROR_NOT_FINITE || (code && !worst)) {
            worst = code;
        }
    }
    if (worst) {
        return error_reply(type, seq, worst, reply);
    }
    if (req.window > MONA_WINDOW_ROTATING) {
        return error_reply(type, seq, MONA_ERROR_BAD_WINDOW, reply);
    }
    bearing_weights_t w;
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        w.eta[i] = weight_to_q14(bits[i]);
        w.lambda[i] = weight_to_q14(bits[BEARING_SENSORS + i]);
    }
    w.window = req.window;
    uint8_t code = store_commit(dev->ee, &dev->store, &w, req.robot_id);
    if (code) {
        return error_reply(type, seq, code, reply);
    }
    load_model(dev);
    mona_set_weights_to_host_t out = {.weight_status = dev->store.status,
                                      .weight_seq = dev->store.seq};
    return body_reply(MONA_SET_WEIGHTS_TO_HOST_TYPE, seq, &out, sizeof out, reply);
}

static uint8_t set_correction(device_t *dev, uint8_t seq, const uint8_t *body, uint8_t *reply)
{
    const uint8_t type = MONA_SET_CORRECTION_TO_DEVICE_TYPE;
    mona_set_correction_to_device_t req;
    memcpy(&req, body, sizeof req);
    if (dev->stream_sets) {
        return error_reply(type, seq, MONA_ERROR_BUSY, reply);
    }
    uint8_t bad = !corr_flags_valid(req.flags) || req.emitter_gain == 0;
    for (uint8_t i = 0; i < CORR_L_NODES; i++) {
        bad |= req.range_h[i] < 0; /* log2 of a range of at least 0.1 mm */
    }
    if (bad) {
        return error_reply(type, seq, MONA_ERROR_OUT_OF_RANGE, reply);
    }
    bearing_correction_t c;
    c.flags = req.flags;
    c.emitter_gain = req.emitter_gain;
    memcpy(c.h, req.range_h, sizeof c.h);
    memcpy(c.g, req.gain_g, sizeof c.g);
    memcpy(c.c, req.bearing_c, sizeof c.c);
    uint8_t code = corr_store_commit(dev->ee, &dev->corr, &c);
    if (code) {
        return error_reply(type, seq, code, reply);
    }
    mona_set_correction_to_host_t out = {.correction_status = dev->corr.status,
                                         .correction_seq = dev->corr.seq};
    return body_reply(MONA_SET_CORRECTION_TO_HOST_TYPE, seq, &out, sizeof out, reply);
}

static uint8_t get_correction(const device_t *dev, uint8_t seq, uint8_t *reply)
{
    const bearing_correction_t *c = &dev->corr.corr;
    mona_get_correction_to_host_t out = {
        .flags = c->flags,
        .emitter_gain = c->emitter_gain,
        .correction_status = dev->corr.status,
    };
    memcpy(out.range_h, c->h, sizeof out.range_h);
    memcpy(out.gain_g, c->g, sizeof out.gain_g);
    memcpy(out.bearing_c, c->c, sizeof out.bearing_c);
    return body_reply(MONA_GET_CORRECTION_TO_HOST_TYPE, seq, &out, sizeof out, reply);
}

static uint8_t emit(device_t *dev, uint8_t seq, const uint8_t *body, uint8_t *reply)
{
    mona_emit_to_device_t req;
    memcpy(&req, body, sizeof req);
    if (req.mode > MONA_EMIT_MODULATED) {
        return error_reply(MONA_EMIT_TO_DEVICE_TYPE, seq, MONA_ERROR_OUT_OF_RANGE, reply);
    }
    dev->emit = req.mode;
    dev->set_emit(req.mode);
    mona_emit_to_host_t out = {.mode = req.mode};
    return body_reply(MONA_EMIT_TO_HOST_TYPE, seq, &out, sizeof out, reply);
}

/* Expected body length of each request; 0xFF for an unknown type. */
static uint8_t request_len(uint8_t type)
{
    switch (type) {
    case MONA_PING_TO_DEVICE_TYPE:
        return MONA_PING_TO_DEVICE_LEN;
    case MONA_INFO_TO_DEVICE_TYPE:
        return MONA_INFO_TO_DEVICE_LEN;
    case MONA_READ_RAW_TO_DEVICE_TYPE:
        return MONA_READ_RAW_TO_DEVICE_LEN;
    case MONA_GET_BEARING_TO_DEVICE_TYPE:
        return MONA_GET_BEARING_TO_DEVICE_LEN;
    case MONA_STREAM_TO_DEVICE_TYPE:
        return MONA_STREAM_TO_DEVICE_LEN;
    case MONA_GET_WEIGHTS_TO_DEVICE_TYPE:
        return MONA_GET_WEIGHTS_TO_DEVICE_LEN;
    case MONA_SET_WEIGHTS_TO_DEVICE_TYPE:
        return MONA_SET_WEIGHTS_TO_DEVICE_LEN;
    case MONA_EMIT_TO_DEVICE_TYPE:
        return MONA_EMIT_TO_DEVICE_LEN;
    case MONA_SET_CORRECTION_TO_DEVICE_TYPE:
        return MONA_SET_CORRECTION_TO_DEVICE_LEN;
    case MONA_GET_CORRECTION_TO_DEVICE_TYPE:
        return MONA_GET_CORRECTION_TO_DEVICE_LEN;
    default:
        return 0xFFu;
    }
}

uint8_t handler_dispatch(device_t *dev, const uint8_t *req, uint8_t len, uint8_t *reply)
{
    uint8_t type = req[0];
    uint8_t seq = req[1];
    const uint8_t *body = req + 2;
    uint8_t expected = request_len(type);
    if (expected == 0xFFu) {
        return error_reply(type, seq, MONA_ERROR_UNKNOWN_COMMAND, reply);
    }
    if ((uint8_t)(len - 2u) != expected) {
        return error_reply(type, seq, MONA_ERROR_BAD_LENGTH, reply);
    }
    switch (type) {
    case MONA_PING_TO_DEVICE_TYPE:
        return ping_reply(seq, reply);
    case MONA_INFO_TO_DEVICE_TYPE:
        return info_reply(dev, seq, reply);
    case MONA_READ_RAW_TO_DEVICE_TYPE:
        return read_raw(dev, seq, body, reply);
    case MONA_GET_BEARING_TO_DEVICE_TYPE:
        return handler_bearing_reply(dev, MONA_GET_BEARING_TO_HOST_TYPE, seq, reply);
    case MONA_STREAM_TO_DEVICE_TYPE:
        return stream(dev, seq, body, reply);
    case MONA_GET_WEIGHTS_TO_DEVICE_TYPE:
        return get_weights(dev, seq, reply);
    case MONA_SET_WEIGHTS_TO_DEVICE_TYPE:
        return set_weights(dev, seq, body, reply);
    case MONA_SET_CORRECTION_TO_DEVICE_TYPE:
        return set_correction(dev, seq, body, reply);
    case MONA_GET_CORRECTION_TO_DEVICE_TYPE:
        return get_correction(dev, seq, reply);
    default:
        return emit(dev, seq, body, reply);
    }
}

uint8_t handler_frame_error(uint8_t code, uint8_t *reply)
{
    return error_reply(0, 0, code, reply);
}
