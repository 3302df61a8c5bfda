"""A UART transmitter model for benches: drives 8N1 bytes onto a line at a given baud."""

from __future__ import annotations

from cocotb.handle import SimHandleBase
from cocotb.triggers import Timer


class UartSource:
    """Send bytes on `line` (idle high); `bit_scale` stretches every bit, to test tolerance."""

    def __init__(self, line: SimHandleBase, baud: int, bit_scale: float = 1.0):
        self.line = line
        self.bit_ns = 1e9 / baud * bit_scale
        line.value = 1

    async def write(self, data: bytes, stop_bit: int = 1) -> None:
        for byte in data:
            bits = [0] + [(byte >> i) & 1 for i in range(8)] + [stop_bit]
            for bit in bits:
                self.line.value = bit
                await Timer(self.bit_ns, "ns", round_mode="round")
            self.line.value = 1
