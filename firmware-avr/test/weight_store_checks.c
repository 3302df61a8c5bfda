/*
 * Host checks of the EEPROM weight store: blank EEPROM gives defaults, commits alternate
 * slots, the newest valid slot wins (with sequence wrap-around), a corrupted slot is ignored,
 * and a power loss after every possible number of byte writes of a commit leaves exactly the
 * old or the new weights; the same for the correction record, and an image from before the
 * correction boots with its weights and the correction off. Prints "ok N checks" or the failures;
 * exits 1 on failure.
 */
#include <stdio.h>
#include <string.h>

#include "weight_store.h"

#define EE_SIZE 4096u

static uint8_t ee[EE_SIZE];
static long writes_left = -1; /* < 0: unlimited; counts down to the simulated power loss */
static int failures, checks;

static uint8_t ee_read(uint16_t addr)
{
    return ee[addr];
}

static void ee_write(uint16_t addr, uint8_t value)
{
    if (writes_left == 0) {
        return; /* power is gone: the byte never lands */
    }
    if (writes_left > 0) {
        writes_left--;
    }
    ee[addr] = value;
}

static const ee_ops_t ops = {ee_read, ee_write};

static void check(int ok, const char *what, long detail)
{
    checks++;
    if (!ok) {
        failures++;
        printf("FAIL %s (%ld)\n", what, detail);
    }
}

static bearing_weights_t weights_with(uint16_t base)
{
    bearing_weights_t w;
    for (uint8_t i = 0; i < BEARING_SENSORS; i++) {
        w.eta[i] = (uint16_t)(base + i);
        w.lambda[i] = (uint16_t)(base + 100u + i);
    }
    w.window = base & 1u;
    return w;
}

static int same_state(const store_state_t *a, const store_state_t *b)
{
    return memcmp(a->weights.eta, b->weights.eta, sizeof a->weights.eta) == 0 &&
           memcmp(a->weights.lambda, b->weights.lambda, sizeof a->weights.lambda) == 0 &&
           a->weights.window == b->weights.window && a->robot_id == b->robot_id &&
           a->seq == b->seq && a->status == b->status;
}

static void blank_eeprom_gives_defaults(void)
{
    store_state_t st;
    memset(ee, 0xFF, sizeof ee);
    store_load(&ops, &st);
    check(st.status == MONA_WEIGHT_STATUS_DEFAULTS && st.seq == 0, "blank -> defaults", st.status);
    check(st.weights.eta[3] == BEARING_WEIGHT_ONE && st.weights.lambda[7] == BEARING_WEIGHT_ONE,
          "defaults are eta = lambda = 1", st.weights.eta[3]);
}

static void commits_alternate_and_survive_reboot(void)
{
    store_state_t st, booted;
    memset(ee, 0xFF, sizeof ee);
    store_load(&ops, &st);
    for (uint16_t n = 1; n <= 5; n++) {
        bearing_weights_t w = weights_with((uint16_t)(1000u * n));
        check(store_commit(&ops, &st, &w, (uint16_t)(40u + n)) == MONA_ERROR_NONE, "commit", n);
        uint8_t slot = (n & 1u) ? MONA_WEIGHT_STATUS_SLOT_A : MONA_WEIGHT_STATUS_SLOT_B;
        check(st.status == slot && st.seq == n, "slot alternates, seq counts", st.status);
        store_load(&ops, &booted);
        check(same_state(&st, &booted), "reboot finds the last commit", n);
    }
}

static void sequence_wraps_around(void)
{
    store_state_t st, booted;
    memset(ee, 0xFF, sizeof ee);
    store_load(&ops, &st);
    st.seq = 0xFFFEu; /* as if 65534 commits had happened */
    bearing_weights_t w1 = weights_with(1), w2 = weights_with(2);
    store_commit(&ops, &st, &w1, 1); /* seq 0xFFFF in A */
    store_commit(&ops, &st, &w2, 2); /* seq 0x0000 in B: newer despite being smaller */
    store_load(&ops, &booted);
    check(booted.seq == 0 && booted.status == MONA_WEIGHT_STATUS_SLOT_B, "wrap: newest wins",
          booted.seq);
}

static void corrupted_newest_slot_falls_back(void)
{
    store_state_t st, booted;
    memset(ee, 0xFF, sizeof ee);
    store_load(&ops, &st);
    bearing_weights_t w1 = weights_with(10), w2 = weights_with(20);
    store_commit(&ops, &st, &w1, 1);
    store_commit(&ops, &st, &w2, 2);
    ee[STORE_SLOT_B + 9] ^= 0x04u; /* one flipped bit in eta of the newest slot */
    store_load(&ops, &booted);
    check(booted.status == MONA_WEIGHT_STATUS_SLOT_A && booted.weights.eta[0] == 10,
          "bad CRC slot ignored", booted.status);
}

static void torn_commit_leaves_old_or_new(int prior_commits)
{
    uint8_t base[EE_SIZE];
    store_state_t before, after, booted;
    memset(ee, 0xFF, sizeof ee);
    store_load(&ops, &before);
    for (int n = 0; n < prior_commits; n++) {
        bearing_weights_t w = weights_with((uint16_t)(300u + n));
        store_commit(&ops, &before, &w, (uint16_t)n);
    }
    memcpy(base, ee, sizeof ee);
    bearing_weights_t next = weights_with(7777);
    for (long k = 0; k <= STORE_RECORD_BYTES + 1; k++) {
        memcpy(ee, base, sizeof ee);
        after = before;
        writes_left = k;
        store_commit(&ops, &after, &next, 99);
        writes_left = -1;
        store_load(&ops, &booted);                  /* the reboot after the power came back */
        int complete = k >= STORE_RECORD_BYTES + 1; /* the record plus its invalidation byte */
        if (complete) {
            check(booted.seq == (uint16_t)(before.seq + 1u) && booted.weights.eta[0] == 7777 &&
                      booted.robot_id == 99,
                  "complete commit is the new set", k);
        } else {
            check(same_state(&booted, &before), "torn commit is the old set", k);
        }
    }
}

static bearing_correction_t corr_with(int8_t base)
{
    bearing_correction_t c;
    bearing_correction_default(&c);
    for (uint8_t i = 0; i < CORR_L_NODES; i++) {
        c.h[i] = (int16_t)(20000 + 100 * base + i);
    }
    for (uint8_t i = 0; i < CORR_T_NODES; i++) {
        c.g[i] = (int8_t)(base - (int8_t)i);
        for (uint8_t j = 0; j < CORR_Y_NODES; j++) {
            c.c[i][j] = (int8_t)(base + (int8_t)(i * 5 + j));
        }
    }
    c.flags = CORR_FLAG_RANGE | CORR_FLAG_BEARING;
    c.emitter_gain = (uint16_t)(16000 + base);
    return c;
}

static int same_corr(const corr_state_t *a, const corr_state_t *b)
{
    return memcmp(&a->corr.h, &b->corr.h, sizeof a->corr.h) == 0 &&
           memcmp(&a->corr.g, &b->corr.g, sizeof a->corr.g) == 0 &&
           memcmp(&a->corr.c, &b->corr.c, sizeof a->corr.c) == 0 &&
           a->corr.flags == b->corr.flags && a->corr.emitter_gain == b->corr.emitter_gain &&
           a->seq == b->seq && a->status == b->status;
}

/* An image written before the correction existed: weights survive, correction defaults. */
static void old_image_gets_correction_defaults(void)
{
    store_state_t st;
    corr_state_t cs;
    memset(ee, 0xFF, sizeof ee);
    store_load(&ops, &st);
    bearing_weights_t w = weights_with(4321);
    store_commit(&ops, &st, &w, 5);
    store_load(&ops, &st);
    corr_store_load(&ops, &cs);
    check(st.status == MONA_WEIGHT_STATUS_SLOT_A && st.weights.eta[0] == 4321,
          "old image: weights survive", st.status);
    check(cs.status == MONA_WEIGHT_STATUS_DEFAULTS && cs.corr.flags == 0 && cs.seq == 0,
          "old image: correction off", cs.status);
    memset(ee + CORR_SLOT_A, 0x00, CORR_RECORD_BYTES); /* zeros, not erased: still no record */
    corr_store_load(&ops, &cs);
    check(cs.status == MONA_WEIGHT_STATUS_DEFAULTS, "zeroed correction slot: defaults", cs.status);
}

static void correction_commits_leave_the_weights_alone(void)
{
    store_state_t st, booted;
    corr_state_t cs, cb;
    memset(ee, 0xFF, sizeof ee);
    store_load(&ops, &st);
    bearing_weights_t w = weights_with(555);
    store_commit(&ops, &st, &w, 3);
    corr_store_load(&ops, &cs);
    for (int8_t n = 1; n <= 3; n++) {
        bearing_correction_t c = corr_with(n);
        check(corr_store_commit(&ops, &cs, &c) == MONA_ERROR_NONE, "correction commit", n);
        corr_store_load(&ops, &cb);
        check(same_corr(&cs, &cb) && cb.seq == (uint16_t)n, "reboot finds the correction", n);
    }
    store_load(&ops, &booted);
    check(same_state(&st, &booted), "weights untouched by correction commits", booted.seq);
    corr_store_load(&ops, &cb); /* seq 1 and 3 went to A, 2 to B */
    check(cb.seq == 3 && cb.status == MONA_WEIGHT_STATUS_SLOT_A, "newest valid wins", cb.seq);
    ee[CORR_SLOT_A + 40] ^= 0x10u; /* the newest corrupt: the older one */
    corr_store_load(&ops, &cb);
    check(cb.seq == 2 && cb.status == MONA_WEIGHT_STATUS_SLOT_B, "bad CRC falls back", cb.seq);
}

static void torn_correction_commit_leaves_old_or_new(int prior_commits)
{
    uint8_t base[EE_SIZE];
    corr_state_t before, after, booted;
    memset(ee, 0xFF, sizeof ee);
    corr_store_load(&ops, &before);
    for (int n = 0; n < prior_commits; n++) {
        bearing_correction_t c = corr_with((int8_t)(10 + n));
        corr_store_commit(&ops, &before, &c);
    }
    memcpy(base, ee, sizeof ee);
    bearing_correction_t next = corr_with(99);
    for (long k = 0; k <= CORR_RECORD_BYTES + 1; k++) {
        memcpy(ee, base, sizeof ee);
        after = before;
        writes_left = k;
        corr_store_commit(&ops, &after, &next);
        writes_left = -1;
        corr_store_load(&ops, &booted);
        if (k >= CORR_RECORD_BYTES + 1) {
            check(booted.seq == (uint16_t)(before.seq + 1u) && booted.corr.g[0] == 99,
                  "complete correction commit is the new one", k);
        } else {
            check(same_corr(&booted, &before), "torn correction commit is the old one", k);
        }
    }
}

int main(void)
{
    old_image_gets_correction_defaults();
    correction_commits_leave_the_weights_alone();
    for (int prior = 0; prior <= 2; prior++) {
        torn_correction_commit_leaves_old_or_new(prior);
    }
    blank_eeprom_gives_defaults();
    commits_alternate_and_survive_reboot();
    sequence_wraps_around();
    corrupted_newest_slot_falls_back();
    for (int prior = 0; prior <= 3; prior++) {
        torn_commit_leaves_old_or_new(prior);
    }
    printf("%s %d checks\n", failures ? "FAILED" : "ok", checks);
    return failures ? 1 : 0;
}
