/*
 * Bearing weights in EEPROM: a versioned, CRC-checked record kept in two slots, so a reset at
 * any moment of a commit leaves either the old or the new set. Hardware-free: the EEPROM is
 * reached through ee_ops_t (avr-libc on the board, an array in the host tests).
 * Layout and commit order: docs/firmware-avr.md, "EEPROM weight store".
 */
#ifndef WEIGHT_STORE_H
#define WEIGHT_STORE_H

#include <stdint.h>

#include "bearing.h"

#define STORE_MAGIC 0x4D57u /* "WM" in EEPROM byte order */
#define STORE_LAYOUT 1u
#define STORE_RECORD_BYTES 42u
#define STORE_SLOT_A 0x000u
#define STORE_SLOT_B 0x040u

typedef struct {
    uint8_t (*read)(uint16_t addr);
    void (*write)(uint16_t addr, uint8_t value);
} ee_ops_t;

typedef struct {
    bearing_weights_t weights;
    uint16_t robot_id;
    uint16_t seq;   /* sequence number of the slot in use; 0 with defaults */
    uint8_t status; /* mona_weight_status_t */
} store_state_t;

/* Boot: the newest valid slot, or defaults (eta = lambda = 1, front) when neither is valid. */
void store_load(const ee_ops_t *ee, store_state_t *st);

/*
 * Write w to the slot not in use with the next sequence number, read it back, and only then
 * make it current. Returns MONA_ERROR_NONE, or MONA_ERROR_EEPROM_FAILED (st unchanged).
 */
uint8_t store_commit(const ee_ops_t *ee, store_state_t *st, const bearing_weights_t *w,
                     uint16_t robot_id);

/*
 * The range model and bearing correction: a second record kind in the same two-slot,
 * CRC-checked store, beside the weights. An image from before it (erased or other bytes
 * there) fails the magic check: correction off (defaults), reported by INFO.
 */
#define CORR_MAGIC 0x4D43u /* "CM" in EEPROM byte order */
#define CORR_LAYOUT 1u
#define CORR_RECORD_BYTES 82u
#define CORR_SLOT_A 0x080u
#define CORR_SLOT_B 0x100u

typedef struct {
    bearing_correction_t corr;
    uint16_t seq;   /* 0 with defaults */
    uint8_t status; /* mona_weight_status_t */
} corr_state_t;

/* flags <= 3 and the bearing correction only with the range model. */
uint8_t corr_flags_valid(uint8_t flags);

void corr_store_load(const ee_ops_t *ee, corr_state_t *st);

/* As store_commit, for the correction record. */
uint8_t corr_store_commit(const ee_ops_t *ee, corr_state_t *st, const bearing_correction_t *c);

#endif
