/* CRC-16/CCITT-FALSE step (poly 0x1021, MSB first); chains start at FRAME_CRC_INIT. */
#ifndef CRC16_H
#define CRC16_H

#include <stdint.h>

#ifdef __AVR__
#include <util/crc16.h>
/* avr-libc's hand-written assembly; same result as the portable version below. */
#define crc16_update(crc, byte) _crc_xmodem_update((crc), (byte))
#else
/* The C equivalent that avr-libc documents for _crc_xmodem_update. */
static inline uint16_t crc16_update(uint16_t crc, uint8_t byte)
{
    crc ^= (uint16_t)byte << 8;
    for (uint8_t i = 0; i < 8; i++) {
        crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}
#endif

#endif
