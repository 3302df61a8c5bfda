"""A UART receiver model for benches, independent of the RTL: it samples the line like a PC's
UART would (start bit found on the falling edge, each bit sampled at its middle)."""

from __future__ import annotations

from cocotb.handle import SimHandleBase
from cocotb.triggers import FallingEdge, Timer


class FramingError(AssertionError):
    """The stop bit was not high, or the line was not idle where a start bit was expected."""


class UartSink:
    """Decode 8N1 bytes from `line` at `baud`; `received` collects them in order."""

    def __init__(self, line: SimHandleBase, baud: int):
        self.line = line
        self.bit_ns = 1e9 / baud
        self.received: list[int] = []
        self.bit_times_ns: list[float] = []  # sim time of each start-bit edge

    async def run(self) -> None:
        """Receive forever; start it with cocotb.start_soon()."""
        import cocotb.utils

        while True:
            await FallingEdge(self.line)
            self.bit_times_ns.append(cocotb.utils.get_sim_time("ns"))
            await Timer(self.bit_ns / 2, "ns", round_mode="round")
            if int(self.line.value) != 0:
                raise FramingError("start bit did not hold for half a bit")
            byte = 0
            for i in range(8):
                await Timer(self.bit_ns, "ns", round_mode="round")
                byte |= int(self.line.value) << i
            await Timer(self.bit_ns, "ns", round_mode="round")
            if int(self.line.value) != 1:
                raise FramingError(f"stop bit low after byte 0x{byte:02X}")
            self.received.append(byte)
