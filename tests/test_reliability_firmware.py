"""Reliability of the virtual Mona board: the small fixed-seed fuzz and power-cut campaigns, the
model they check replies against, and the regressions of what the campaigns and the first
probe found (docs/reliability.md)."""

from __future__ import annotations

import math
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from theodolite.bearing.client import MonaClient
from theodolite.dev.reliability import mona_frames as mf
from theodolite.dev.reliability import registry
from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL
from theodolite.protocol.slip import FrameDecoder, FrameError, encode_frame

ERR = PROTOCOL.enums["error"]


def _campaign(name):
    return {c.name: c for c in registry.campaigns()}[name]


def _set_weights(seq, eta, lam, window=0):
    return messages.encode(
        PROTOCOL, "SET_WEIGHTS", "to_device", seq, eta=eta, lam=lam, window=window, robot_id=3
    )


# ------------------------------------------------------------------ the model (host only)


@pytest.mark.host
def test_every_valid_request_drawn_from_the_definition_decodes_and_is_expected_to_succeed():
    rng = random.Random(5)
    seen = set()
    for _ in range(400):
        payload = mf.valid_request(rng, allow_commit=True)
        decoded = messages.decode(PROTOCOL, payload, "to_device")
        seen.add(decoded.name)
        assert mf.expect(payload, streaming=False).name == decoded.name
    assert seen == {m.name for m in mf.REQUESTS}
    assert set(mf.COMMITS) <= seen


def _set_correction(flags=3, gain=16384, h=(100,) * 9, g=(0,) * 9, c=(0,) * 45):
    return messages.encode(
        PROTOCOL,
        "SET_CORRECTION",
        "to_device",
        9,
        flags=flags,
        emitter_gain=gain,
        range_h=h,
        gain_g=g,
        bearing_c=c,
    )


@pytest.mark.host
@pytest.mark.parametrize(
    ("payload", "commits"),
    [
        (_set_correction(), True),
        (_set_correction(flags=0, gain=1, h=(0,) * 9), True),  # the firmware's lower ends
        (_set_correction(flags=1, gain=0xFFFF, h=(32767,) * 9, g=(-128,) * 9), True),
        (_set_correction(flags=2), False),  # the bearing correction needs the range model
        (_set_correction(flags=4), False),
        (_set_correction(gain=0), False),
        (_set_correction(h=(5,) * 8 + (-1,)), False),
    ],
)
def test_the_model_refuses_a_correction_as_the_firmware_documents(payload, commits):
    e = mf.expect(payload, streaming=False)
    if commits:
        assert (e.name, e.commits) == ("SET_CORRECTION", True)
    else:
        assert (e.name, e.code, e.request_type, e.commits) == (
            "ERROR",
            ERR["OUT_OF_RANGE"],
            0x0A,
            False,
        )
    assert mf.expect(payload, streaming=True).code == ERR["BUSY"]


@pytest.mark.host
def test_set_correction_fuzz_frames_cover_valid_refused_and_every_checked_field():
    rng = random.Random(8)
    corr_type = messages.wire_type(PROTOCOL, "SET_CORRECTION", "to_device")
    valid = [mf.commit_request(rng) for _ in range(200)]
    valid = [p for p in valid if p[0] == corr_type]
    assert len(valid) > 50 and all(mf.expect(p, False).commits for p in valid)
    bad = [b for b in (mf.bad_field_request(rng) for _ in range(800)) if b[0] == corr_type]
    fields = [messages.decode(PROTOCOL, b, "to_device").fields for b in bad]
    assert sum(not mf.expect(b, False).commits for b in bad) > 0.8 * len(bad)
    assert any(f["flags"] not in mf.CORR_FLAGS_OK for f in fields)
    assert any(f["emitter_gain"] == 0 for f in fields)
    assert any(min(f["range_h"]) < 0 and f["flags"] in mf.CORR_FLAGS_OK for f in fields)


@pytest.mark.host
@pytest.mark.parametrize(
    ("eta0", "lam0", "window", "code"),
    [
        (math.nan, 2.5, 0, "NOT_FINITE"),  # NOT_FINITE outranks OUT_OF_RANGE
        (2.5, 1.0, 9, "OUT_OF_RANGE"),  # values before the window
        (mf.FLOAT_NEXT_ABOVE_2, 1.0, 0, "OUT_OF_RANGE"),
        (-1e-30, 1.0, 0, "OUT_OF_RANGE"),
        (1.0, 1.0, 2, "BAD_WINDOW"),
        (-0.0, 2.0, 1, None),  # -0.0 counts as 0; 2 is in range
    ],
)
def test_the_model_ranks_set_weights_refusals_as_the_firmware_documents(eta0, lam0, window, code):
    payload = _set_weights(7, (eta0,) + (1.0,) * 7, (lam0,) + (1.0,) * 7, window)
    e = mf.expect(payload, streaming=False)
    if code is None:
        assert e.name == "SET_WEIGHTS" and e.commits
    else:
        assert (e.name, e.code, e.request_type, e.commits) == ("ERROR", ERR[code], 0x08, False)
    assert mf.expect(payload, streaming=True).code == ERR["BUSY"]


@pytest.mark.host
def test_every_mutation_and_flood_kind_is_drawn_and_no_fuzz_frame_uses_the_sentinel_seq():
    rng = random.Random(2)
    kinds = set()
    for _ in range(600):
        kind, data = mf.mutated_frame(rng) if rng.random() < 0.7 else mf.flood(rng)
        kinds.add(kind)
        for event in FrameDecoder(PROTOCOL.max_payload).feed(data):
            if isinstance(event, bytes) and event[0] == 0x01:  # PING
                assert event[1] not in mf.SENTINEL_SEQS
    assert kinds >= {"bit-flip", "truncate", "extend", "wrong-length", "bad-stuffing"}
    assert kinds >= {"bad-crc", "unknown-type", "bad-field", "random", "oversized"}
    assert kinds >= {"end-flood", "esc-flood", "end-esc", "valid-run"}


@pytest.mark.host
def test_frame_errors_are_expected_as_error_replies_of_request_type_0():
    e = mf.expect(FrameError("BAD_STUFFING", 3), streaming=False)
    assert (e.name, e.seq, e.request_type, e.code) == ("ERROR", 0, 0, ERR["BAD_STUFFING"])


# ------------------------------------------------------------------ the campaigns, small


@pytest.mark.avr
def test_fuzz_campaign_small_finds_nothing(firmware_build):
    result = _campaign("fuzz-firmware").run(3, "small")
    assert result.failures == 0, result.failed
    assert result.cases == 6 and result.figures["fuzz_frames"] >= 6 * mf_frames_per_burst()


def mf_frames_per_burst() -> int:
    from theodolite.dev.reliability.campaign_fuzz_firmware import FRAMES_PER_BURST

    return FRAMES_PER_BURST


@pytest.mark.avr
def test_power_cut_campaign_small_leaves_old_or_new_weights(firmware_build):
    result = _campaign("power-cuts").run(10, "small")
    assert result.failures == 0, result.failed
    assert result.figures["power_cuts"] == 6 and result.figures["torn"] == 0
    rows = dict(result.rows)
    assert rows["SET_CORRECTION cuts by cycle"] == "1" and rows["SET_CORRECTION torn"] == "0"


# ------------------------------------------------------------------ regressions


@pytest.mark.avr
@pytest.mark.parametrize("flood", [bytes([0xC0]) * 5000, bytes([0x41]) * 5000])
def test_the_board_answers_after_5000_bytes_arrive_while_it_has_nothing_to_send(
    virtual_board, flood
):
    """simavr 1.6's uart_pty went deaf for good after ~600 such bytes; the harness's own
    bridge passes every byte on."""
    before = virtual_board.stats()["rx_bytes"]
    with MonaClient.open(virtual_board.port) as client:
        client.transport.write_raw(flood)
        client.ping()
    assert virtual_board.stats()["rx_bytes"] - before >= len(flood)


@pytest.mark.avr
def test_a_stream_at_every_set_still_reads_requests_back_to_back(virtual_board):
    """The main loop read one byte per pass, and a pass with a streamed frame lasts a set:
    requests arrived at 300 B/s and overran the 128-byte ring. Now every waiting byte is
    read, and five 80-byte requests in a row each get their reply."""
    with MonaClient.open(virtual_board.port) as client:
        client.start_stream(1)
        frames = [encode_frame(_set_weights(40 + i, (1.0,) * 8, (1.0,) * 8)) for i in range(5)]
        client.transport.write_raw(b"".join(frames))
        replies = []
        deadline = time.monotonic() + 10.0
        while len(replies) < 5 and time.monotonic() < deadline:
            reply = messages.decode(PROTOCOL, client.transport.receive(), "to_host")
            if reply.name != "BEARING":
                replies.append(reply)
        client.stop_stream()
    assert [(r.seq, r.fields["code"]) for r in replies] == [(40 + i, ERR["BUSY"]) for i in range(5)]


@pytest.mark.avr
def test_a_requested_reset_is_counted_as_asked_and_not_as_a_watchdog_reset(virtual_board):
    virtual_board.reset()
    with MonaClient.open(virtual_board.port) as client:
        client.handshake()
    stats = virtual_board.stats()
    assert (stats["boots"], stats["resets"], stats["watchdog_resets"]) == (2, 1, 0)


WATCHDOG_PROGRAM = """
#include <avr/wdt.h>
int main(void)
{
    wdt_enable(WDTO_15MS);
    for (;;) {
    }
}
"""


@pytest.mark.avr
def test_a_firmware_the_watchdog_resets_is_counted_from_mcusr(firmware_build, tmp_path):
    """The fuzz campaign's "0 unrequested resets" reads these counters: a program that never
    feeds its watchdog must show up in them."""
    from theodolite.dev.board import VirtualBoard

    (tmp_path / "wd.c").write_text(WATCHDOG_PROGRAM)
    elf = tmp_path / "wd.elf"
    subprocess.run(
        ["avr-gcc", "-mmcu=atmega2560", "-Os", str(tmp_path / "wd.c"), "-o", str(elf)], check=True
    )
    with VirtualBoard(elf, firmware_build / "virtual_board") as board:
        deadline = time.monotonic() + 10.0
        while board.stats()["watchdog_resets"] < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        stats = board.stats()
    assert stats["watchdog_resets"] >= 3 and stats["resets"] == 0
    assert stats["boots"] - 1 - stats["resets"] >= stats["watchdog_resets"]


@pytest.mark.avr
@pytest.mark.parametrize("mode", [[], ["--bootloader"]], ids=["elf", "bootloader"])
def test_sigkill_of_sim_board_stops_the_simulator_and_its_folder_is_removed(firmware_build, mode):
    """The folder holds the EEPROM, the control socket and, in bootloader mode, the flash."""
    from theodolite.dev.board import remove_orphaned_folders

    cli = subprocess.Popen(
        [sys.executable, "-m", "theodolite.cli", "sim", "board", *mode],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert cli.stdout.readline().startswith("port: ")
        folder = Path(cli.stdout.readline().split(":", 1)[1].strip()).parent
        children = Path(f"/proc/{cli.pid}/task/{cli.pid}/children").read_text().split()
        simulator = Path(f"/proc/{children[0]}")
    finally:
        cli.send_signal(signal.SIGKILL)
        cli.wait()
    deadline = time.monotonic() + 10.0
    while simulator.exists() and time.monotonic() < deadline:
        time.sleep(0.05)  # the harness notices its parent is gone and exits (init reaps it)
    assert not simulator.exists()
    # Nobody ran the CLI's cleanup; the next board's start (here, or any other on this
    # machine, which may come first) removes the folder of an owner that is gone.
    remove_orphaned_folders()
    assert not folder.exists()


@pytest.mark.avr
def test_a_commit_the_cut_missed_is_read_back_though_the_next_request_reuses_its_seq(
    firmware_build,
):
    """Found by power-cuts: a cut past the record's last byte never fires, the commit's reply
    stayed in the pty, and a read-back PING with the same sequence number took it for its
    own ("PING was answered with SET_WEIGHTS"). The reply is consumed before the read-back."""
    from theodolite.dev.reliability import campaign_power_cuts as pc

    seed = 4 * (pc.WRITE_POINTS - 1)  # a write cut after byte 44: past the 42-byte record
    assert pc.cut_point(seed, span=1) == ("write", pc.WRITE_POINTS)
    session = pc.Session()
    try:
        session.client._seq = pc.COMMIT_SEQ - 1  # the read-back's PING gets the commit's seq
        failed, detail, cut, torn, _ = pc.run_cut(session, seed, set())
    finally:
        session.close()
    assert not failed and not cut and not torn, detail
    assert "new record" in detail


@pytest.mark.avr
def test_a_correction_commit_cut_midway_reads_back_the_old_correction(firmware_build):
    """Campaign 2 on the correction record: cut after 41 of its 82 byte writes, the board
    boots with the old correction (slot, sequence, every table entry), the weights as they
    were, and the host decoder of the EEPROM file picks the same slot."""
    from theodolite.dev.reliability import campaign_power_cuts as pc

    seed = pc.CORR_EVERY * 4 * 40 + pc.CORR_EVERY - 1
    assert pc.is_correction(seed) and pc.cut_point(seed, span=1) == ("write", 41)
    session = pc.Session()
    try:
        old = session.state
        failed, detail, cut, torn, written = pc.run_cut(session, seed, set())
    finally:
        session.close()
    assert not failed and cut and not torn and written == 41, detail
    assert "old record (SLOT_A seq 1)" in detail and session.state == old


@pytest.mark.avr
def test_corrections_write_only_when_valid_and_only_their_slots(firmware_build):
    """Campaign 1's EEPROM rule for SET_CORRECTION: refused ones (flags, gain, H) leave the
    file byte-identical; a valid one changes bytes of the correction slots only; and the
    check itself flags a change outside the committed request's slots."""
    from theodolite.dev.reliability import campaign_fuzz_firmware as fz

    session = fz.Session()
    try:
        before = session.eeprom_bytes
        refused = [_set_correction(flags=2), _set_correction(gain=0), _set_correction(h=(-1,) * 9)]
        burst = fz.Burst(paced=True, items=[("bad-field", encode_frame(p)) for p in refused])
        fz.run_burst(session, burst)
        assert not burst.problems and not burst.commits
        assert session.eeprom_bytes == before
        get = messages.encode(PROTOCOL, "GET_CORRECTION", "to_device", 11)
        burst = fz.Burst(paced=True, items=[("valid", encode_frame(_set_correction()))] * 2)
        burst.items.append(("valid", encode_frame(get)))
        fz.run_burst(session, burst)
        assert not burst.problems and burst.commits == {"SET_CORRECTION"}
        changed = {
            i for i, (a, b) in enumerate(zip(before, session.eeprom_bytes, strict=True)) if a != b
        }
        assert changed and changed <= set(range(0x080, 0x080 + 82)) | set(range(0x100, 0x100 + 82))
        # The same valid commit again, as if the weights' slot A had held other bytes before.
        session.eeprom_bytes = b"\x00" + session.eeprom_bytes[1:]
        burst = fz.Burst(paced=True, items=[("valid", encode_frame(_set_correction()))])
        fz.run_burst(session, burst)
        assert [what for what, _ in burst.problems] == ["EEPROM changed"]
    finally:
        session.close()
