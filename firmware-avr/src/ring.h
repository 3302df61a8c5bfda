/* Single-producer single-consumer byte ring; size is a power of two up to 256. Hardware-free. */
#ifndef RING_H
#define RING_H

#include <stdint.h>

typedef struct {
    volatile uint8_t head; /* written by the producer only */
    volatile uint8_t tail; /* written by the consumer only */
    uint8_t mask;
    uint8_t *data;
} ring_t;

static inline void ring_init(ring_t *r, uint8_t *data, uint16_t size)
{
    r->head = r->tail = 0;
    r->mask = (uint8_t)(size - 1u);
    r->data = data;
}

/* Returns 0 (and drops the byte) when the ring is full. */
static inline uint8_t ring_put(ring_t *r, uint8_t byte)
{
    uint8_t next = (uint8_t)((r->head + 1u) & r->mask);
    if (next == r->tail) {
        return 0;
    }
    r->data[r->head] = byte;
    r->head = next;
    return 1;
}

/* Returns 0 when the ring is empty. */
static inline uint8_t ring_get(ring_t *r, uint8_t *byte)
{
    if (r->tail == r->head) {
        return 0;
    }
    *byte = r->data[r->tail];
    r->tail = (uint8_t)((r->tail + 1u) & r->mask);
    return 1;
}

#endif
