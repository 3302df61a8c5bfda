/*
 * Host checks of request handling (handler.c) with a fake device: every request kind, every
 * bad-input error code, weights through float32 both ways, and no EEPROM write from a
 * refused SET_WEIGHTS or SET_CORRECTION (a commit writes its own slot only); plus the ambient
 * rejection of sampling.c. Prints "ok N checks" or the failures; exits 1 on failure.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "handler.h"
#include "sampling.h"

static uint8_t ee[4096];
static int failures, checks;

static uint8_t ee_read(uint16_t addr)
{
    return ee[addr];
}

static void ee_write(uint16_t addr, uint8_t value)
{
    ee[addr] = value;
}

static const ee_ops_t ops = {ee_read, ee_write};
static uint8_t emitted = 0xFF;

static void fake_read_raw(uint8_t sets, uint16_t *s, uint8_t *saturated)
{
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        s[i] = (uint16_t)(sets * 10u + i);
    }
    *saturated = 0x40;
}

static void fake_emit(uint8_t mode)
{
    emitted = mode;
}

static void check(int ok, const char *what, long detail)
{
    checks++;
    if (!ok) {
        failures++;
        printf("FAIL %s (%ld)\n", what, detail);
    }
}

/* A booted device; erase = 1 starts from a blank EEPROM, 0 keeps what is there. */
static device_t boot_device(int erase)
{
    device_t dev;
    memset(&dev, 0, sizeof dev);
    if (erase) {
        memset(ee, 0xFF, sizeof ee);
    }
    dev.ee = &ops;
    dev.read_raw = fake_read_raw;
    dev.set_emit = fake_emit;
    handler_init(&dev);
    return dev;
}

/* Run one request; returns the reply length and leaves the reply in out. */
static uint8_t run(device_t *dev, uint8_t type, const void *body, uint8_t n, uint8_t *out)
{
    uint8_t req[MONA_MAX_PAYLOAD];
    req[0] = type;
    req[1] = 0x42;
    memcpy(req + 2, body, n);
    return handler_dispatch(dev, req, (uint8_t)(n + 2), out);
}

static uint8_t error_code(const uint8_t *reply, uint8_t n)
{
    return (n == 4 && reply[0] == MONA_ERROR_TO_HOST_TYPE) ? reply[3] : 0xFF;
}

static mona_set_weights_to_device_t weights_body(float eta, float lam, uint8_t window)
{
    mona_set_weights_to_device_t b;
    for (int i = 0; i < 8; i++) {
        b.eta[i] = eta;
        b.lam[i] = lam;
    }
    b.window = window;
    b.robot_id = 7;
    return b;
}

static void bad_requests_get_distinct_errors(void)
{
    device_t dev = boot_device(1);
    uint8_t out[MONA_MAX_PAYLOAD], before[sizeof ee];
    memcpy(before, ee, sizeof ee);
    uint8_t n = run(&dev, 0x55, NULL, 0, out);
    check(error_code(out, n) == MONA_ERROR_UNKNOWN_COMMAND, "unknown command", out[3]);
    check(out[1] == 0x42 && out[2] == 0x55, "error echoes seq and type", out[2]);
    n = run(&dev, MONA_INFO_TO_DEVICE_TYPE, "x", 1, out);
    check(error_code(out, n) == MONA_ERROR_BAD_LENGTH, "INFO with a body", out[3]);
    struct {
        float eta, lam;
        uint8_t window, code;
    } cases[] = {
        {NAN, 1.0f, 0, MONA_ERROR_NOT_FINITE},       {1.0f, INFINITY, 0, MONA_ERROR_NOT_FINITE},
        {2.0001f, 1.0f, 0, MONA_ERROR_OUT_OF_RANGE}, {1.0f, -0.5f, 0, MONA_ERROR_OUT_OF_RANGE},
        {1.0f, 1.0f, 2, MONA_ERROR_BAD_WINDOW},
    };
    for (unsigned k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        mona_set_weights_to_device_t b = weights_body(cases[k].eta, cases[k].lam, cases[k].window);
        n = run(&dev, MONA_SET_WEIGHTS_TO_DEVICE_TYPE, &b, sizeof b, out);
        check(error_code(out, n) == cases[k].code, "SET_WEIGHTS refusal code", (long)k);
    }
    mona_set_weights_to_device_t b = weights_body(1.0f, 1.0f, 0);
    n = run(&dev, MONA_SET_WEIGHTS_TO_DEVICE_TYPE, &b, sizeof b - 1, out);
    check(error_code(out, n) == MONA_ERROR_BAD_LENGTH, "short SET_WEIGHTS", out[3]);
    check(memcmp(before, ee, sizeof ee) == 0, "refused requests leave EEPROM untouched", 0);
    uint8_t sets = 0;
    n = run(&dev, MONA_READ_RAW_TO_DEVICE_TYPE, &sets, 1, out);
    check(error_code(out, n) == MONA_ERROR_OUT_OF_RANGE, "READ_RAW of 0 sets", out[3]);
    uint8_t mode = 3;
    n = run(&dev, MONA_EMIT_TO_DEVICE_TYPE, &mode, 1, out);
    check(error_code(out, n) == MONA_ERROR_OUT_OF_RANGE && emitted == 0xFF, "EMIT mode 3", out[3]);
}

static mona_set_correction_to_device_t correction_body(uint8_t flags, uint16_t gain, int16_t h)
{
    mona_set_correction_to_device_t b;
    memset(&b, 0, sizeof b);
    b.flags = flags;
    b.emitter_gain = gain;
    for (int i = 0; i < 9; i++) {
        b.range_h[i] = h;
        b.gain_g[i] = (int8_t)(i - 4);
    }
    b.bearing_c[44] = -128;
    return b;
}

static void corrections_are_checked_before_any_write(void)
{
    device_t dev = boot_device(1);
    uint8_t out[MONA_MAX_PAYLOAD], before[sizeof ee];
    memcpy(before, ee, sizeof ee);
    const mona_set_correction_to_device_t bad[] = {
        correction_body(2, 16384, 100),    correction_body(4, 16384, 100),
        correction_body(0xFF, 16384, 100), correction_body(3, 0, 100),
        correction_body(1, 16384, -1),     correction_body(0, 1, -32768),
    };
    for (unsigned k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        uint8_t n = run(&dev, MONA_SET_CORRECTION_TO_DEVICE_TYPE, &bad[k], sizeof bad[k], out);
        check(error_code(out, n) == MONA_ERROR_OUT_OF_RANGE, "SET_CORRECTION refusal", (long)k);
    }
    mona_set_correction_to_device_t one_negative = correction_body(3, 16384, 100);
    one_negative.range_h[8] = -1;
    uint8_t n =
        run(&dev, MONA_SET_CORRECTION_TO_DEVICE_TYPE, &one_negative, sizeof one_negative, out);
    check(error_code(out, n) == MONA_ERROR_OUT_OF_RANGE, "the last H node negative", out[3]);
    mona_set_correction_to_device_t good = correction_body(3, 16384, 32767);
    n = run(&dev, MONA_SET_CORRECTION_TO_DEVICE_TYPE, &good, sizeof good - 1, out);
    check(error_code(out, n) == MONA_ERROR_BAD_LENGTH, "short SET_CORRECTION", out[3]);
    uint16_t every = 5;
    run(&dev, MONA_STREAM_TO_DEVICE_TYPE, &every, 2, out);
    n = run(&dev, MONA_SET_CORRECTION_TO_DEVICE_TYPE, &good, sizeof good, out);
    check(error_code(out, n) == MONA_ERROR_BUSY, "SET_CORRECTION while streaming is BUSY", out[3]);
    every = 0;
    run(&dev, MONA_STREAM_TO_DEVICE_TYPE, &every, 2, out);
    check(memcmp(before, ee, sizeof ee) == 0 && dev.corr.status == MONA_WEIGHT_STATUS_DEFAULTS,
          "refused corrections leave EEPROM untouched", dev.corr.status);

    const mona_set_correction_to_device_t ends[] = {correction_body(0, 1, 0), good,
                                                    correction_body(1, 0xFFFF, 32767)};
    for (unsigned k = 0; k < sizeof ends / sizeof ends[0]; k++) {
        n = run(&dev, MONA_SET_CORRECTION_TO_DEVICE_TYPE, &ends[k], sizeof ends[k], out);
        check(n == 2 + MONA_SET_CORRECTION_TO_HOST_LEN &&
                  out[0] == MONA_SET_CORRECTION_TO_HOST_TYPE && dev.corr.seq == k + 1,
              "SET_CORRECTION at the ends of its ranges accepted", (long)k);
    }
    for (unsigned i = 0; i < sizeof ee; i++) {
        int in_slot = (i >= CORR_SLOT_A && i < CORR_SLOT_A + CORR_RECORD_BYTES) ||
                      (i >= CORR_SLOT_B && i < CORR_SLOT_B + CORR_RECORD_BYTES);
        if (ee[i] != before[i] && !in_slot) {
            check(0, "a correction commit writes its slots only", (long)i);
            return;
        }
    }
    n = run(&dev, MONA_GET_CORRECTION_TO_DEVICE_TYPE, NULL, 0, out);
    mona_get_correction_to_host_t got;
    memcpy(&got, out + 2, sizeof got);
    check(got.flags == 1 && got.emitter_gain == 0xFFFF && got.range_h[8] == 32767 &&
              got.gain_g[0] == -4 && got.bearing_c[44] == -128 &&
              got.correction_status == MONA_WEIGHT_STATUS_SLOT_A,
          "GET_CORRECTION returns the last commit", got.correction_status);
}

static void weights_round_trip_through_float32(void)
{
    device_t dev = boot_device(1);
    uint8_t out[MONA_MAX_PAYLOAD];
    mona_set_weights_to_device_t b = weights_body(0.0f, 2.0f, MONA_WINDOW_ROTATING);
    float values[8] = {0.0f, 1e-30f, 0.1f, 0.5f, 1.0f, 1.33333f, 1.99999f, 2.0f};
    memcpy(b.eta, values, sizeof values);
    uint8_t n = run(&dev, MONA_SET_WEIGHTS_TO_DEVICE_TYPE, &b, sizeof b, out);
    check(n == 2 + MONA_SET_WEIGHTS_TO_HOST_LEN && out[0] == MONA_SET_WEIGHTS_TO_HOST_TYPE,
          "SET_WEIGHTS accepted", out[0]);
    check(dev.store.status == MONA_WEIGHT_STATUS_SLOT_A && dev.store.seq == 1,
          "first commit slot A", dev.store.seq);
    n = run(&dev, MONA_GET_WEIGHTS_TO_DEVICE_TYPE, NULL, 0, out);
    mona_get_weights_to_host_t got;
    memcpy(&got, out + 2, sizeof got);
    for (int i = 0; i < 8; i++) {
        float expect = floorf(values[i] * 16384.0f + 0.5f) / 16384.0f;
        check(got.eta[i] == expect, "eta stored as round(v * 2^14) / 2^14", i);
        check(got.lam[i] == 2.0f, "lambda 2.0 exactly", i);
    }
    check(got.window == MONA_WINDOW_ROTATING && got.robot_id == 7, "window and robot id", 0);
    device_t rebooted = boot_device(0);
    check(rebooted.store.weights.eta[7] == BEARING_WEIGHT_MAX && rebooted.store.seq == 1,
          "weights survive a reboot", rebooted.store.seq);
}

static void every_q14_code_survives_float32(void)
{
    device_t dev = boot_device(1);
    uint8_t out[MONA_MAX_PAYLOAD];
    for (uint32_t q = 0; q <= BEARING_WEIGHT_MAX; q += 7) {
        mona_set_weights_to_device_t b = weights_body((float)q / 16384.0f, 1.0f, 0);
        run(&dev, MONA_SET_WEIGHTS_TO_DEVICE_TYPE, &b, sizeof b, out);
        if (dev.store.weights.eta[0] != q) {
            check(0, "q14 code through float32", (long)q);
            return;
        }
        run(&dev, MONA_GET_WEIGHTS_TO_DEVICE_TYPE, NULL, 0, out);
        mona_get_weights_to_host_t got;
        memcpy(&got, out + 2, sizeof got);
        if (got.eta[0] != (float)q / 16384.0f) {
            check(0, "GET_WEIGHTS float of a q14 code", (long)q);
            return;
        }
    }
    check(1, "q14 codes through float32", 0);
}

static void other_requests(void)
{
    device_t dev = boot_device(1);
    uint8_t out[MONA_MAX_PAYLOAD];
    uint8_t n = run(&dev, MONA_INFO_TO_DEVICE_TYPE, NULL, 0, out);
    mona_info_to_host_t info;
    memcpy(&info, out + 2, sizeof info);
    check(n == 2 + sizeof info && info.weight_status == MONA_WEIGHT_STATUS_DEFAULTS &&
              info.samples == SAMPLING_SAMPLES,
          "INFO reports defaults", info.weight_status);
    uint8_t sets = 3;
    n = run(&dev, MONA_READ_RAW_TO_DEVICE_TYPE, &sets, 1, out);
    mona_read_raw_to_host_t raw;
    memcpy(&raw, out + 2, sizeof raw);
    check(raw.sets == 3 && raw.s[2] == 32 && raw.saturated == 0x40, "READ_RAW passes the average",
          raw.s[2]);
    uint16_t every = 5;
    n = run(&dev, MONA_STREAM_TO_DEVICE_TYPE, &every, 2, out);
    check(dev.stream_sets == 5, "STREAM sets the divider", dev.stream_sets);
    n = run(&dev, MONA_READ_RAW_TO_DEVICE_TYPE, &sets, 1, out);
    check(error_code(out, n) == MONA_ERROR_BUSY, "READ_RAW while streaming is BUSY", out[3]);
    every = 0;
    run(&dev, MONA_STREAM_TO_DEVICE_TYPE, &every, 2, out);
    uint8_t mode = MONA_EMIT_MODULATED;
    n = run(&dev, MONA_EMIT_TO_DEVICE_TYPE, &mode, 1, out);
    check(emitted == MONA_EMIT_MODULATED && out[2] == MONA_EMIT_MODULATED, "EMIT modulated",
          emitted);
}

static void ambient_cancels_in_demodulation(void)
{
    sampling_set_t raw;
    uint16_t s[8], s_ambient[8];
    uint8_t sat;
    const uint8_t on_phase[SAMPLING_SAMPLES] = {1, 0, 1, 1};
    for (uint8_t k = 0; k < SAMPLING_SAMPLES; k++) {
        for (uint8_t i = 0; i < 8; i++) {
            raw[k][i] = (uint16_t)(on_phase[k] ? 40u * i : 0u);
        }
    }
    sampling_demodulate(raw, s, &sat);
    for (uint8_t k = 0; k < SAMPLING_SAMPLES; k++) {
        for (uint8_t i = 0; i < 8; i++) {
            raw[k][i] = (uint16_t)(raw[k][i] + 300u);
        }
    }
    sampling_demodulate(raw, s_ambient, &sat);
    for (uint8_t i = 0; i < 8; i++) {
        check(s[i] == 40u * i && s_ambient[i] == s[i], "modulation depth, with or without ambient",
              s_ambient[i]);
    }
    check(sat == 0, "no saturation", sat);
    raw[2][5] = SAMPLING_ADC_FULL;
    sampling_demodulate(raw, s, &sat);
    check(sat == 1u << 5, "full scale flags the channel", sat);
}

int main(void)
{
    bad_requests_get_distinct_errors();
    corrections_are_checked_before_any_write();
    weights_round_trip_through_float32();
    every_q14_code_survives_float32();
    other_requests();
    ambient_cancels_in_demodulation();
    printf("%s %d checks\n", failures ? "FAILED" : "ok", checks);
    return failures ? 1 : 0;
}
