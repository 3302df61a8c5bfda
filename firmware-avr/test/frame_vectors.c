/*
 * Runs the C framing code over commands on stdin, for tests/test_framing_vectors.py:
 *   crc HEX        -> the CRC-16 as 4 hex digits
 *   enc HEX        -> the encoded frame in hex
 *   dec MAX HEX    -> one line per decoder event ("OK <payload hex>" or "ERR <code>"), then "END"
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "frame.h"

#define LINE_MAX_BYTES 4096

static size_t parse_hex(const char *hex, uint8_t *out, size_t cap)
{
    size_t n = 0;
    while (hex[0] && hex[1] && n < cap) {
        unsigned v;
        if (sscanf(hex, "%2x", &v) != 1) {
            break;
        }
        out[n++] = (uint8_t)v;
        hex += 2;
    }
    return n;
}

static void put_hex(uint8_t byte, void *ctx)
{
    (void)ctx;
    printf("%02x", byte);
}

static void print_hex(const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; i++) {
        printf("%02x", data[i]);
    }
}

int main(void)
{
    static char line[2 * LINE_MAX_BYTES + 64];
    static uint8_t data[LINE_MAX_BYTES];
    while (fgets(line, sizeof line, stdin)) {
        line[strcspn(line, "\r\n")] = 0;
        if (strncmp(line, "crc ", 4) == 0) {
            size_t n = parse_hex(line + 4, data, 255);
            printf("%04x\n", frame_crc16(data, (uint8_t)n));
        } else if (strncmp(line, "enc ", 4) == 0) {
            size_t n = parse_hex(line + 4, data, 255);
            frame_write(data, (uint8_t)n, put_hex, 0);
            printf("\n");
        } else if (strncmp(line, "dec ", 4) == 0) {
            char *rest;
            unsigned long max_payload = strtoul(line + 4, &rest, 10);
            size_t n = parse_hex(rest + 1, data, sizeof data);
            static uint8_t buf[256 + FRAME_CRC_BYTES];
            frame_rx_t rx;
            frame_rx_init(&rx, buf, (uint8_t)(max_payload + FRAME_CRC_BYTES));
            for (size_t i = 0; i < n; i++) {
                frame_event_t ev = frame_rx_push(&rx, data[i]);
                if (ev == FRAME_OK) {
                    printf("OK ");
                    print_hex(buf, frame_rx_payload_len(&rx));
                    printf("\n");
                } else if (ev != FRAME_NONE) {
                    printf("ERR %d\n", (int)ev);
                }
            }
            printf("END\n");
        } else {
            fprintf(stderr, "unknown command: %s\n", line);
            return 2;
        }
        fflush(stdout);
    }
    return 0;
}
