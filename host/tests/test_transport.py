"""SerialPort and SerialTransport over pyserial's loop:// URL: raw bytes, framing round trip and
the three timeout cases."""

from __future__ import annotations

import pytest

from theodolite.protocol.slip import encode_frame
from theodolite.transport import CorruptFrame, NoReply, SerialPort, SerialTransport, TransportError

pytestmark = pytest.mark.host


@pytest.fixture
def loop():
    with SerialTransport("loop://", max_payload=32) as t:
        yield t


def test_sent_payload_comes_back(loop):
    loop.send(b"\x01\x02hello")
    assert loop.receive(timeout=0.2) == b"\x01\x02hello"


def test_no_data(loop):
    with pytest.raises(NoReply, match=r"no reply from loop:// within 0.05 s: is the firmware"):
        loop.receive(timeout=0.05)


def test_partial_frame_reports_its_length(loop):
    loop.write_raw(encode_frame(b"\x01\x02abc")[:-3])
    with pytest.raises(NoReply, match=r"partial frame \(5 bytes\)"):
        loop.receive(timeout=0.05)


def test_stream_stopped_after_idle_bytes(loop):
    loop.write_raw(b"\xc0\xc0")
    with pytest.raises(NoReply, match="stopped before a whole frame"):
        loop.receive(timeout=0.05)


def test_corrupt_frame_is_named(loop):
    frame = bytearray(encode_frame(b"\x01\x02abc"))
    frame[3] ^= 0x40
    loop.write_raw(bytes(frame))
    with pytest.raises(CorruptFrame, match="BAD_CRC after 7 bytes"):
        loop.receive(timeout=0.2)


def test_unopenable_port_says_what_to_check():
    with pytest.raises(TransportError, match=r"cannot open /dev/nonexistent-tty: .*check the port"):
        SerialTransport("/dev/nonexistent-tty", max_payload=32)


def test_trace_sees_both_directions():
    seen = []
    with SerialTransport("loop://", 32, trace=lambda d, b: seen.append(d)) as t:
        t.send(b"\x01\x02")
        t.receive(timeout=0.2)
    assert seen[0] == ">" and "<" in seen


def test_serial_port_reads_what_arrived_and_nothing_after_its_timeout():
    with SerialPort("loop://", timeout=0.01) as port:
        port.write(b"\xc0abc")
        got = b""
        while len(got) < 4:
            got += port.read()
        assert got == b"\xc0abc"
        assert port.read() == b""


def test_serial_port_refuses_an_unopenable_port_in_one_line():
    with pytest.raises(TransportError, match=r"cannot open /dev/nonexistent-tty: .*port name$"):
        SerialPort("/dev/nonexistent-tty")
