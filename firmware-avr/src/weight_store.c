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

static uint16_t record_crc(const uint8_t *rec)
{
    uint16_t crc = FRAME_CRC_INIT;
    for (uint8_t i = 0; i < OFF_CRC; i++) {
        crc = crc16_update(crc, rec[i]);
    }
    return crc;
}

static void read_record(const ee_ops_t *ee, uint16_t slot, uint8_t *rec)
{
    for (uint8_t i = 0; i < STORE_RECORD_BYTES; i++) {
        rec[i] = ee->read((uint16_t)(slot + i));
    }
}

/* Returns 1 and fills st (status left to the caller) when the record is whole and sane. */
static uint8_t decode_record(const uint8_t *rec, store_state_t *st)
{
    if (get16(rec) != STORE_MAGIC || rec[OFF_LAYOUT] != STORE_LAYOUT ||
        get16(rec + OFF_CRC) != record_crc(rec) || rec[OFF_WINDOW] > MONA_WINDOW_ROTATING) {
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
    read_record(ee, STORE_SLOT_A, rec);
    uint8_t a_ok = decode_record(rec, &a);
    read_record(ee, STORE_SLOT_B, rec);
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

uint8_t store_commit(const ee_ops_t *ee, store_state_t *st, const bearing_weights_t *w,
                     uint16_t robot_id)
{
    uint8_t rec[STORE_RECORD_BYTES];
    uint16_t seq = (uint16_t)(st->seq + 1u);
    uint8_t status = st->status == MONA_WEIGHT_STATUS_SLOT_A ? MONA_WEIGHT_STATUS_SLOT_B
                                                             : MONA_WEIGHT_STATUS_SLOT_A;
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
    put16(rec + OFF_CRC, record_crc(rec));

    /* Invalidate the slot first and write its first byte last: until that final byte lands
     * the slot cannot pass the magic check, whatever mix of old and new bytes it holds. */
    ee->write(slot, 0xFFu);
    for (uint8_t i = 1; i < STORE_RECORD_BYTES; i++) {
        ee->write((uint16_t)(slot + i), rec[i]);
    }
    ee->write(slot, rec[0]);

    uint8_t back[STORE_RECORD_BYTES];
    read_record(ee, slot, back);
    if (memcmp(rec, back, sizeof rec) != 0) {
        return MONA_ERROR_EEPROM_FAILED;
    }
    st->weights = *w;
    st->robot_id = robot_id;
    st->seq = seq;
    st->status = status;
    return MONA_ERROR_NONE;
}
