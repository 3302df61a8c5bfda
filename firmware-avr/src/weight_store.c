#include "weight_store.h"

#include <string.h>

#include "crc16.h"
#include "framing_defs.h"

/*
 * Record, little-endian, 42 bytes:
 *   0 magic u16 | 2 layout u8 | 3 window u8 | 4 seq u16 | 6 robot_id u16 |
 *   8 eta u16[8] (Q2.14) | 24 lambda u16[8] (Q2.14) | 40 crc16 u16 over bytes 0..39
 */
#define OFF_LAYOUT 2u
#define OFF_WINDOW 3u
#define OFF_SEQ 4u
#define OFF_ROBOT 6u
#define OFF_ETA 8u
#define OFF_LAMBDA 24u
#define OFF_CRC 40u

static uint16_t get16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (uint16_t)p[1] << 8);
}

static void put16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

/* CRC of a record of n bytes: over all but its last two (where it is kept). */
static uint16_t record_crc(const uint8_t *rec, uint8_t n)
{
    uint16_t crc = FRAME_CRC_INIT;
    for (uint8_t i = 0; i < (uint8_t)(n - 2u); i++) {
        crc = crc16_update(crc, rec[i]);
    }
    return crc;
}

static void read_record(const ee_ops_t *ee, uint16_t slot, uint8_t *rec, uint8_t n)
{
    for (uint8_t i = 0; i < n; i++) {
        rec[i] = ee->read((uint16_t)(slot + i));
    }
}

/* Returns 1 and fills st (status left to the caller) when the record is whole and sane. */
static uint8_t decode_record(const uint8_t *rec, store_state_t *st)
{
    if (get16(rec) != STORE_MAGIC || rec[OFF_LAYOUT] != STORE_LAYOUT ||
        get16(rec + OFF_CRC) != record_crc(rec, STORE_RECORD_BYTES) ||
        rec[OFF_WINDOW] > MONA_WINDOW_ROTATING) {
        return 0;
    }
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        st->weights.eta[i] = get16(rec + OFF_ETA + 2 * i);
        st->weights.lambda[i] = get16(rec + OFF_LAMBDA + 2 * i);
        if (st->weights.eta[i] > BEARING_WEIGHT_MAX || st->weights.lambda[i] > BEARING_WEIGHT_MAX) {
            return 0;
        }
    }
    st->weights.window = rec[OFF_WINDOW];
    st->robot_id = get16(rec + OFF_ROBOT);
    st->seq = get16(rec + OFF_SEQ);
    return 1;
}

void store_load(const ee_ops_t *ee, store_state_t *st)
{
    uint8_t rec[STORE_RECORD_BYTES];
    store_state_t a, b;
    read_record(ee, STORE_SLOT_A, rec, STORE_RECORD_BYTES);
    uint8_t a_ok = decode_record(rec, &a);
    read_record(ee, STORE_SLOT_B, rec, STORE_RECORD_BYTES);
    uint8_t b_ok = decode_record(rec, &b);
    if (a_ok && (!b_ok || (int16_t)(a.seq - b.seq) > 0)) {
        *st = a;
        st->status = MONA_WEIGHT_STATUS_SLOT_A;
    } else if (b_ok) {
        *st = b;
        st->status = MONA_WEIGHT_STATUS_SLOT_B;
    } else {
        bearing_weights_default(&st->weights);
        st->robot_id = 0;
        st->seq = 0;
        st->status = MONA_WEIGHT_STATUS_DEFAULTS;
    }
}

/*
 * Invalidate the slot first and write its first byte last: until that final byte lands the
 * slot cannot pass the magic check, whatever mix of old and new bytes it holds. Then read it
 * back; returns 1 when it holds rec.
 */
static uint8_t slot_write(const ee_ops_t *ee, uint16_t slot, const uint8_t *rec, uint8_t n)
{
    ee->write(slot, 0xFFu);
    for (uint8_t i = 1; i < n; i++) {
        ee->write((uint16_t)(slot + i), rec[i]);
    }
    ee->write(slot, rec[0]);
    for (uint8_t i = 0; i < n; i++) {
        if (ee->read((uint16_t)(slot + i)) != rec[i]) {
            return 0;
        }
    }
    return 1;
}

/* The slot a commit writes: the one not in use. */
static uint8_t next_status(uint8_t status)
{
    return status == MONA_WEIGHT_STATUS_SLOT_A ? MONA_WEIGHT_STATUS_SLOT_B
                                               : MONA_WEIGHT_STATUS_SLOT_A;
}

uint8_t store_commit(const ee_ops_t *ee, store_state_t *st, const bearing_weights_t *w,
                     uint16_t robot_id)
{
    uint8_t rec[STORE_RECORD_BYTES];
    uint16_t seq = (uint16_t)(st->seq + 1u);
    uint8_t status = next_status(st->status);
    uint16_t slot = status == MONA_WEIGHT_STATUS_SLOT_A ? STORE_SLOT_A : STORE_SLOT_B;

    put16(rec, STORE_MAGIC);
    rec[OFF_LAYOUT] = STORE_LAYOUT;
    rec[OFF_WINDOW] = w->window;
    put16(rec + OFF_SEQ, seq);
    put16(rec + OFF_ROBOT, robot_id);
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        put16(rec + OFF_ETA + 2 * i, w->eta[i]);
        put16(rec + OFF_LAMBDA + 2 * i, w->lambda[i]);
    }
    put16(rec + OFF_CRC, record_crc(rec, STORE_RECORD_BYTES));
    if (!slot_write(ee, slot, rec, STORE_RECORD_BYTES)) {
        return MONA_ERROR_EEPROM_FAILED;
    }
    st->weights = *w;
    st->robot_id = robot_id;
    st->seq = seq;
    st->status = status;
    return MONA_ERROR_NONE;
}

/*
 * Correction record, little-endian, 82 bytes:
 *   0 magic u16 | 2 layout u8 | 3 flags u8 | 4 seq u16 | 6 emitter_gain u16 (Q2.14) |
 *   8 h i16[9] | 26 g i8[9] | 35 c i8[45] | 80 crc16 u16 over bytes 0..79
 */
#define COFF_LAYOUT 2u
#define COFF_FLAGS 3u
#define COFF_SEQ 4u
#define COFF_GAIN 6u
#define COFF_H 8u
#define COFF_G 26u
#define COFF_C 35u
#define COFF_CRC 80u

static uint8_t decode_corr(const uint8_t *rec, corr_state_t *st)
{
    if (get16(rec) != CORR_MAGIC || rec[COFF_LAYOUT] != CORR_LAYOUT ||
        get16(rec + COFF_CRC) != record_crc(rec, CORR_RECORD_BYTES) ||
        !corr_flags_valid(rec[COFF_FLAGS])) {
        return 0;
    }
    st->corr.flags = rec[COFF_FLAGS];
    st->corr.emitter_gain = get16(rec + COFF_GAIN);
    for (uint8_t i = 0; i < CORR_L_NODES; i++) {
        st->corr.h[i] = (int16_t)get16(rec + COFF_H + 2 * i);
        if (st->corr.h[i] < 0) {
            return 0;
        }
    }
    memcpy(st->corr.g, rec + COFF_G, sizeof st->corr.g);
    memcpy(st->corr.c, rec + COFF_C, sizeof st->corr.c);
    st->seq = get16(rec + COFF_SEQ);
    return 1;
}

uint8_t corr_flags_valid(uint8_t flags)
{
    return flags <= (CORR_FLAG_RANGE | CORR_FLAG_BEARING) &&
           (flags & CORR_FLAG_RANGE || !(flags & CORR_FLAG_BEARING));
}

void corr_store_load(const ee_ops_t *ee, corr_state_t *st)
{
    uint8_t rec[CORR_RECORD_BYTES];
    corr_state_t a, b;
    read_record(ee, CORR_SLOT_A, rec, CORR_RECORD_BYTES);
    uint8_t a_ok = decode_corr(rec, &a);
    read_record(ee, CORR_SLOT_B, rec, CORR_RECORD_BYTES);
    uint8_t b_ok = decode_corr(rec, &b);
    if (a_ok && (!b_ok || (int16_t)(a.seq - b.seq) > 0)) {
        *st = a;
        st->status = MONA_WEIGHT_STATUS_SLOT_A;
    } else if (b_ok) {
        *st = b;
        st->status = MONA_WEIGHT_STATUS_SLOT_B;
    } else {
        bearing_correction_default(&st->corr);
        st->seq = 0;
        st->status = MONA_WEIGHT_STATUS_DEFAULTS;
    }
}

uint8_t corr_store_commit(const ee_ops_t *ee, corr_state_t *st, const bearing_correction_t *c)
{
    uint8_t rec[CORR_RECORD_BYTES];
    uint16_t seq = (uint16_t)(st->seq + 1u);
    uint8_t status = next_status(st->status);
    uint16_t slot = status == MONA_WEIGHT_STATUS_SLOT_A ? CORR_SLOT_A : CORR_SLOT_B;

    put16(rec, CORR_MAGIC);
    rec[COFF_LAYOUT] = CORR_LAYOUT;
    rec[COFF_FLAGS] = c->flags;
    put16(rec + COFF_SEQ, seq);
    put16(rec + COFF_GAIN, c->emitter_gain);
    for (uint8_t i = 0; i < CORR_L_NODES; i++) {
        put16(rec + COFF_H + 2 * i, (uint16_t)c->h[i]);
    }
    memcpy(rec + COFF_G, c->g, sizeof c->g);
    memcpy(rec + COFF_C, c->c, sizeof c->c);
    put16(rec + COFF_CRC, record_crc(rec, CORR_RECORD_BYTES));
    if (!slot_write(ee, slot, rec, CORR_RECORD_BYTES)) {
        return MONA_ERROR_EEPROM_FAILED;
    }
    st->corr = *c;
    st->seq = seq;
    st->status = status;
    return MONA_ERROR_NONE;
}
