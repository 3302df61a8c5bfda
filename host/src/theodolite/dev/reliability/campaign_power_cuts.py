"""Campaign 2: power cuts during a SET_WEIGHTS or SET_CORRECTION commit on the virtual board.

Each case commits a new random weight set, or (every CORR_EVERY-th seed) a new random
correction from the host's encoder, over the pty (one frame, no client retry) with a reset
armed in the simulator: a quarter of each kind's seeds cut right after the n-th EEPROM byte
write of the commit (n walks every byte of the record and two past it), the others k cycles
after its first byte write, with k stepping through the commit's span (measured once per
worker from its first to its last byte write, for each record) and 15 % beyond it.

After the reboot the board must answer PING; the record committed must read back as exactly
the old one with the old slot and sequence, or exactly the new one in the other slot with the
sequence one higher (GET_WEIGHTS and INFO; GET_CORRECTION and INFO), the other record
unchanged; and the host's own decoder of the EEPROM file must pick the same slot and
sequence. What is read back is the next case's old state; one board per worker serves every
case.
"""

from __future__ import annotations

import random
import struct
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

from theodolite.bearing import eeprom_image
from theodolite.bearing.client import MonaClient
from theodolite.bearing.correction import Correction
from theodolite.bearing.kernel import quantize
from theodolite.bearing.weights import Weights
from theodolite.dev.reliability import mona_frames as mf
from theodolite.dev.reliability import workers
from theodolite.dev.reliability.registry import CampaignResult, Case, Scale, campaign
from theodolite.errors import TheodoliteError
from theodolite.protocol import messages
from theodolite.protocol.crc import crc16
from theodolite.protocol.mona_spec import PROTOCOL
from theodolite.transport import TransportError

FULL_CUTS = 1700  # 1,360 SET_WEIGHTS (340 by byte write), 340 SET_CORRECTION (85 by byte write)
SMALL_CUTS = 6
CORR_EVERY = 5  # seeds 4, 9, 14, ... commit a correction
WRITE_POINTS = 44  # the weight record's bytes and two past them (those commits finish uncut)
CORR_WRITE_POINTS = eeprom_image.CORR_RECORD_BYTES + 2
BEYOND = 1.15  # cycle cuts reach this far past the commit's last byte (read-back, reply)
CYCLE_STRIDE = 7919  # a prime: seed * stride mod span visits distinct cycles
NEVER = 10**15  # cycles: an anchor that records the first write and never fires
CALIBRATION = Weights((0.5,) * 8, (1.5,) * 8, "rotating", 7)
CALIBRATION_CORR = Correction(
    tuple(27000 - 1100 * i for i in range(9)), (3,) * 9, (-5,) * 45, True, True, 1.1
)
RESET_WAIT_S = 10.0  # for the cut, or for the commit's reply on a loaded machine
ANSWER_POLL_S = 0.02
COMMIT_SEQ = 0xC3  # the commit frame's sequence number; its reply is consumed before read-back
BOARD_KEY = "power-cuts"
OTHER_SLOT = {"DEFAULTS": "SLOT_A", "SLOT_A": "SLOT_B", "SLOT_B": "SLOT_A"}


STATUS_NAMES = {v: k for k, v in PROTOCOL.enums["weight_status"].items()}
CORR_KEYS = ("flags", "emitter_gain", "range_h", "gain_g", "bearing_c")
CorrFields = tuple  # CORR_KEYS' values, arrays as tuples


def _as_fields(values) -> CorrFields:
    return tuple(tuple(v) if isinstance(v, list | tuple) else v for v in values)


def corr_fields(corr: Correction) -> CorrFields:
    """What GET_CORRECTION reads back once `corr` is committed."""
    return _as_fields(mf.correction_fields(corr)[k] for k in CORR_KEYS)


@dataclass(frozen=True)
class State:
    """Both records as the board reports them: weights and correction, slot and sequence."""

    weights: Weights
    slot: str
    seq: int
    corr: CorrFields
    corr_slot: str
    corr_seq: int


class Session:
    def __init__(self) -> None:
        from theodolite.dev.board import VirtualBoard

        self._dir = tempfile.TemporaryDirectory(prefix="power-cuts-")
        self.eeprom = Path(self._dir.name) / "eeprom.bin"
        self.board = VirtualBoard(eeprom=self.eeprom, heterogeneity=0.0).start()
        assert self.board.port is not None
        self.client = MonaClient.connect(self.board.port)
        self.client.set_weights(Weights.defaults())  # a stored set to start from
        # One whole commit of each record, timed from its first byte write to its last: the
        # cycle cuts' spans.
        self.span = self._timed(lambda: self.client.set_weights(CALIBRATION))
        self.corr_span = self._timed(lambda: self.client.set_correction(CALIBRATION_CORR))
        self.state = self.read_back()

    def _timed(self, commit) -> int:
        self.board.reset_cycles_after_next_write(NEVER)
        commit()
        stats = self.board.stats()
        self.board.cancel_resets()
        return stats["write_cycle"] - stats["anchor_cycle"]

    def read_back(self) -> State:
        self.client.handshake()
        weights = self.client.get_weights()
        info = self.client.info()
        slot, seq = self.client.weight_store()
        if (info.weight_status, info.weight_seq) != (slot, seq):
            raise TheodoliteError(
                f"INFO says {info.weight_status} seq {info.weight_seq}, "
                f"GET_WEIGHTS says {slot} seq {seq}"
            )
        got = self.client.request("GET_CORRECTION")
        corr = _as_fields(got[k] for k in CORR_KEYS)
        corr_slot, corr_seq, flags = self.client.correction_state()
        said = STATUS_NAMES[got["correction_status"]]
        if (corr_slot, flags) != (said, got["flags"]):
            raise TheodoliteError(
                f"INFO says correction {corr_slot} flags {flags}, GET_CORRECTION says "
                f"{said} flags {got['flags']}"
            )
        return State(weights, slot, seq, corr, corr_slot, corr_seq)

    def close(self) -> None:
        self.client.close()
        self.board.__exit__(None, None, None)
        self._dir.cleanup()


def random_weights(rng: random.Random) -> Weights:
    def values() -> tuple[float, ...]:
        return tuple(rng.choice((0.0, 2.0, rng.uniform(0.0, 2.0))) for _ in range(8))

    return Weights(values(), values(), rng.choice(("front", "rotating")), rng.randrange(65536))


def is_correction(seed: int) -> bool:
    return seed % CORR_EVERY == CORR_EVERY - 1


def _commit_frame(new: Weights | Correction, seq: int) -> bytes:
    if isinstance(new, Correction):
        fields = mf.correction_fields(new)
        return messages.encode(PROTOCOL, "SET_CORRECTION", "to_device", seq, **fields)
    window = PROTOCOL.enums["window"][new.window.upper()]
    return messages.encode(
        PROTOCOL,
        "SET_WEIGHTS",
        "to_device",
        seq,
        eta=new.eta,
        lam=new.lam,
        window=window,
        robot_id=new.robot_id,
    )


def cut_point(seed: int, span: int) -> tuple[str, int]:
    """("write", n): right after the n-th byte write; ("cycle", k): k cycles after the first.
    A quarter of each record's seeds walk its bytes; the rest step through the commit's span
    (of that record) and BEYOND it by a prime stride, so consecutive seeds cut at distinct
    cycles."""
    n, points = (
        (seed // CORR_EVERY, CORR_WRITE_POINTS) if is_correction(seed) else (seed, WRITE_POINTS)
    )
    if n % 4 == 0:
        return "write", 1 + (n // 4) % points
    return "cycle", seed * CYCLE_STRIDE % max(1, round(span * BEYOND))


def expected_new(old: State, new: Weights | Correction) -> State:
    """The state a finished commit of `new` leaves: its record in the other slot, the
    sequence one higher, the other record as it was."""
    if isinstance(new, Correction):
        return replace(
            old,
            corr=corr_fields(new),
            corr_slot=OTHER_SLOT[old.corr_slot],
            corr_seq=(old.corr_seq + 1) & 0xFFFF,
        )
    return replace(
        old, weights=quantize(new), slot=OTHER_SLOT[old.slot], seq=(old.seq + 1) & 0xFFFF
    )


def correction_in_image(data: bytes) -> tuple[str, int] | None:
    """(slot, seq) of the correction the firmware boots with from this EEPROM image, by the
    record's layout (docs/firmware-avr.md): the newer valid slot, or None."""
    found = []
    for name, at in eeprom_image.CORR_SLOTS.items():
        rec = data[at : at + eeprom_image.CORR_RECORD_BYTES]
        body = rec[: eeprom_image.CORR_RECORD.size]
        magic, layout, flags, seq, _gain, *tables = eeprom_image.CORR_RECORD.unpack(body)
        (crc,) = struct.unpack("<H", rec[len(body) :])
        valid = (magic, layout, crc) == (
            eeprom_image.CORR_MAGIC,
            eeprom_image.CORR_LAYOUT,
            crc16(body),
        )
        if valid and flags in mf.CORR_FLAGS_OK and min(tables[:9]) >= 0:
            found.append((name, seq))
    if len(found) == 2:
        ahead = (found[0][1] - found[1][1]) & 0xFFFF  # int16(seq_a - seq_b) > 0: A is newer
        return found[0] if 0 < ahead < 0x8000 else found[1]
    return found[0] if found else None


def _commit_answered(s: Session) -> bool:
    """Whether the commit's own reply arrived (it is consumed here, so that the read-back's
    requests never take it for theirs)."""
    try:
        payload = s.client.transport.receive(ANSWER_POLL_S)
    except TransportError:
        return False
    try:
        return messages.decode(PROTOCOL, payload, "to_host").seq == COMMIT_SEQ
    except messages.MessageError:
        return False


def _await_cut(s: Session, resets: int, how: str, at: int) -> None:
    """Until the reset happened, or the commit answered and no cut can come any more (a write
    cut: every byte is written; a cycle cut: its cycle has passed)."""
    deadline = time.monotonic() + RESET_WAIT_S
    answered = False
    while time.monotonic() < deadline:
        stats = s.board.stats()
        if stats["resets"] > resets:
            return
        if answered and (how == "write" or stats["cycles"] > stats["anchor_cycle"] + at):
            if s.board.stats()["resets"] == resets:
                return
        answered = answered or _commit_answered(s)


def _on_file(s: Session, got: State, correction: bool) -> str | None:
    """What is wrong with the host decoder's pick from the EEPROM file, if anything."""
    data = s.eeprom.read_bytes()
    if correction:
        picked, slot, seq = correction_in_image(data), got.corr_slot, got.corr_seq
    else:
        on_file = eeprom_image.weights_in_image(data)
        picked, slot, seq = on_file and on_file[1:], got.slot, got.seq
    if picked is not None and picked != (slot.removeprefix("SLOT_"), seq):
        return f"the host decoder picks {picked}, the board {slot} seq {seq}"
    return None


def run_cut(s: Session, seed: int, points: set) -> tuple[bool, str, bool, bool, int]:
    """One cut: (failed, detail, the reset happened, torn, bytes written before it); adds the
    point it cut at to `points`."""
    rng = random.Random(seed)
    correction = is_correction(seed)
    new = mf.random_correction(rng) if correction else random_weights(rng)
    how, at = cut_point(seed, s.corr_span if correction else s.span)
    old = s.state
    before = s.board.stats()
    if how == "write":
        s.board.reset_after_eeprom_writes(at)
    else:
        s.board.reset_cycles_after_next_write(at)
    s.client.transport.send(_commit_frame(new, seq=COMMIT_SEQ))
    _await_cut(s, before["resets"], how, at)
    s.board.cancel_resets()  # a cut past the commit's last byte never fires
    after = s.board.stats()
    cut = after["resets"] > before["resets"]
    record = "SET_CORRECTION" if correction else "SET_WEIGHTS"
    if cut:
        points.add((record, how, at))
    written = after["eeprom_writes"] - before["eeprom_writes"]
    where = f"{record} cut {how} {at}: after {written} byte writes"
    try:
        got = s.state = s.read_back()
    except TheodoliteError as exc:
        return True, f"{where}: the board did not come back: {exc}", cut, False, written
    if after["boots"] - before["boots"] != after["resets"] - before["resets"]:
        return True, f"{where}: a reset nobody asked for", cut, False, written
    if got == old:
        outcome = "old"
    elif got == expected_new(old, new):
        outcome = "new"
    else:
        return True, f"{where}: torn: {got}", cut, True, written
    wrong = _on_file(s, got, correction)
    if wrong:
        return True, f"{where}: {wrong}", cut, False, written
    slot, seq = (got.corr_slot, got.corr_seq) if correction else (got.slot, got.seq)
    return False, f"{where}: {outcome} record ({slot} seq {seq})", cut, False, written


def task(seeds: list[int]) -> CampaignResult:
    result = CampaignResult()
    cuts = torn = 0
    counts = {
        f"{record} {what}": 0
        for record in ("SET_WEIGHTS", "SET_CORRECTION")
        for what in ("cuts by byte write", "cuts by cycle", "torn")
    }
    session = workers.worker_board(BOARD_KEY, Session)
    points = result.distinct.setdefault("cut points (by record, write or cycle)", set())
    for seed in seeds:
        failed, detail, cut, was_torn, written = run_cut(session, seed, points)
        record = "SET_CORRECTION" if is_correction(seed) else "SET_WEIGHTS"
        how = cut_point(seed, 1)[0]
        cuts += cut
        torn += was_torn
        counts[f"{record} cuts by {'byte write' if how == 'write' else 'cycle'}"] += cut
        counts[f"{record} torn"] += was_torn
        # the closest call: a cut late in the commit, when most of the record is written
        size = eeprom_image.CORR_RECORD_BYTES if is_correction(seed) else eeprom_image.RECORD_BYTES
        case = Case(seed, f"{record} of seed {seed}", detail)
        result.record(case, failed=failed, score=written / size)
        if failed:
            session = workers.replace_board(BOARD_KEY, Session)
    result.figures["power_cuts"] = cuts
    result.figures["torn"] = torn
    result.rows += [(what, str(n)) for what, n in counts.items()]
    return result


@campaign(
    "power-cuts",
    number=2,
    title="power cuts during SET_WEIGHTS and SET_CORRECTION commits in simavr",
)
def run(seed: int, scale: Scale) -> CampaignResult:
    seeds = CampaignResult.case_seeds(seed, scale, full=FULL_CUTS, small=SMALL_CUTS)
    return workers.run_counted(task, seeds, "power cuts", scale)
