"""CRC-16/CCITT-FALSE, the frame check of both wire protocols."""

from __future__ import annotations

import binascii

from theodolite.protocol.framing_spec import CRC_INIT


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE; equals avr-libc's _crc_xmodem_update chain started at 0xFFFF."""
    return binascii.crc_hqx(data, CRC_INIT)
