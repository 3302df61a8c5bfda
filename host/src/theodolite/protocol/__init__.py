"""Wire protocols: SLIP framing with CRC-16, and the message codecs generated from protocol/."""
