"""Campaign 2: power cuts during a SET_WEIGHTS commit on the virtual board.

Each case commits a new random weight set over the pty (one frame, no client retry) with a
reset armed in the simulator: a quarter of the seeds cut right after the n-th EEPROM byte
write of the commit (n = 1 + (seed / 4) mod WRITE_POINTS, so the cuts walk every byte of the
record), the others k cycles after its first byte write, with k stepping through the commit's
span (measured once per worker from its first to its last byte write) and 15 % beyond it.

After the reboot the board must answer PING; its weights must be exactly the old set with the
old slot and sequence, or exactly the new set in the other slot with the sequence one higher;
INFO must say the same; and the host's own decoder of the EEPROM file (`bearing.eeprom_image`)
must pick the same record. The weights read back are the next case's old set; one board per
worker serves every case.
"""

from __future__ import annotations

import random
import tempfile
import time
from pathlib import Path

from theodolite.bearing import eeprom_image
from theodolite.bearing.client import MonaClient
from theodolite.bearing.kernel import quantize
from theodolite.bearing.weights import Weights
from theodolite.dev.reliability import workers
from theodolite.dev.reliability.registry import CampaignResult, Case, Scale, campaign
from theodolite.errors import TheodoliteError
from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL
from theodolite.transport import TransportError

FULL_CUTS = 1600  # 400 by byte write, 1,200 by cycle
SMALL_CUTS = 6
WRITE_POINTS = 44  # the record's bytes and two past them (those commits finish uncut)
BEYOND = 1.15  # cycle cuts reach this far past the commit's last byte (read-back, reply)
CYCLE_STRIDE = 7919  # a prime: seed * stride mod span visits distinct cycles
NEVER = 10**15  # cycles: an anchor that records the first write and never fires
CALIBRATION = Weights((0.5,) * 8, (1.5,) * 8, "rotating", 7)
RESET_WAIT_S = 10.0  # for the cut, or for the commit's reply on a loaded machine
ANSWER_POLL_S = 0.02
COMMIT_SEQ = 0xC3  # the commit frame's sequence number; its reply is consumed before read-back
BOARD_KEY = "power-cuts"
OTHER_SLOT = {"DEFAULTS": "SLOT_A", "SLOT_A": "SLOT_B", "SLOT_B": "SLOT_A"}


class Session:
    def __init__(self) -> None:
        from theodolite.dev.board import VirtualBoard

        self._dir = tempfile.TemporaryDirectory(prefix="power-cuts-")
        self.eeprom = Path(self._dir.name) / "eeprom.bin"
        self.board = VirtualBoard(eeprom=self.eeprom, heterogeneity=0.0).start()
        assert self.board.port is not None
        self.client = MonaClient.connect(self.board.port)
        self.client.set_weights(Weights.defaults())  # a stored set to start from
        # One whole commit, timed from its first byte write to its last: the cycle cuts' span.
        self.board.reset_cycles_after_next_write(NEVER)
        self.client.set_weights(CALIBRATION)
        stats = self.board.stats()
        self.board.cancel_resets()
        self.span = stats["write_cycle"] - stats["anchor_cycle"]
        self.state = self.read_back()

    def read_back(self) -> tuple[Weights, str, int]:
        self.client.handshake()
        weights = self.client.get_weights()
        info = self.client.info()
        slot, seq = self.client.weight_store()
        if (info.weight_status, info.weight_seq) != (slot, seq):
            raise TheodoliteError(
                f"INFO says {info.weight_status} seq {info.weight_seq}, "
                f"GET_WEIGHTS says {slot} seq {seq}"
            )
        return weights, slot, seq

    def close(self) -> None:
        self.client.close()
        self.board.__exit__(None, None, None)
        self._dir.cleanup()


def random_weights(rng: random.Random) -> Weights:
    def values() -> tuple[float, ...]:
        return tuple(rng.choice((0.0, 2.0, rng.uniform(0.0, 2.0))) for _ in range(8))

    return Weights(values(), values(), rng.choice(("front", "rotating")), rng.randrange(65536))


def _commit_frame(w: Weights, seq: int) -> bytes:
    window = PROTOCOL.enums["window"][w.window.upper()]
    return messages.encode(
        PROTOCOL,
        "SET_WEIGHTS",
        "to_device",
        seq,
        eta=w.eta,
        lam=w.lam,
        window=window,
        robot_id=w.robot_id,
    )


def cut_point(seed: int, span: int) -> tuple[str, int]:
    """("write", n): right after the n-th byte write; ("cycle", k): k cycles after the first.
    A quarter of the seeds walk the record's bytes; the rest step through the commit's span
    and BEYOND it by a prime stride, so consecutive seeds cut at distinct cycles."""
    if seed % 4 == 0:
        return "write", 1 + (seed // 4) % WRITE_POINTS
    return "cycle", seed * CYCLE_STRIDE % max(1, round(span * BEYOND))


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


def run_cut(s: Session, seed: int, points: set) -> tuple[bool, str, bool, bool, int]:
    """One cut: (failed, detail, the reset happened, torn, bytes written before it); adds the
    point it cut at to `points`."""
    rng = random.Random(seed)
    new = random_weights(rng)
    how, at = cut_point(seed, s.span)
    old, old_slot, old_seq = s.state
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
    if cut:
        points.add((how, at))
    written = after["eeprom_writes"] - before["eeprom_writes"]
    where = f"cut {how} {at}: after {written} byte writes"
    try:
        got, slot, seq = s.state = s.read_back()
    except TheodoliteError as exc:
        return True, f"{where}: the board did not come back: {exc}", cut, False, written
    if after["boots"] - before["boots"] != after["resets"] - before["resets"]:
        return True, f"{where}: a reset nobody asked for", cut, False, written
    if (got, slot, seq) == (old, old_slot, old_seq):
        outcome = "old"
    elif (got, slot, seq) == (quantize(new), OTHER_SLOT[old_slot], (old_seq + 1) & 0xFFFF):
        outcome = "new"
    else:
        return True, f"{where}: torn: {slot} seq {seq} holds {got}", cut, True, written
    on_file = eeprom_image.weights_in_image(s.eeprom.read_bytes())
    slot_letter = slot.removeprefix("SLOT_")
    if on_file is not None and (on_file[1], on_file[2]) != (slot_letter, seq):
        return (
            True,
            f"{where}: the host decoder picks {on_file[1:]}, the board {slot}",
            cut,
            False,
            written,
        )
    return False, f"{where}: {outcome} set ({slot} seq {seq})", cut, False, written


def task(seeds: list[int]) -> CampaignResult:
    result = CampaignResult()
    cuts = torn = by_write = by_cycle = 0
    session = workers.worker_board(BOARD_KEY, Session)
    points = result.distinct.setdefault("cut points (by write, by cycle)", set())
    for seed in seeds:
        failed, detail, cut, was_torn, written = run_cut(session, seed, points)
        cuts += cut
        torn += was_torn
        by_write += cut and seed % 4 == 0
        by_cycle += cut and seed % 4 != 0
        # the closest call: a cut late in the commit, when most of the record is written
        result.record(
            Case(seed, f"SET_WEIGHTS of seed {seed}", detail), failed=failed, score=written
        )
        if failed:
            session = workers.replace_board(BOARD_KEY, Session)
    result.figures["power_cuts"] = cuts
    result.figures["torn"] = torn
    result.rows += [("cuts by byte write", str(by_write)), ("cuts by cycle", str(by_cycle))]
    return result


@campaign("power-cuts", number=2, title="power cuts during a SET_WEIGHTS commit in simavr")
def run(seed: int, scale: Scale) -> CampaignResult:
    seeds = CampaignResult.case_seeds(seed, scale, full=FULL_CUTS, small=SMALL_CUTS)
    return workers.run_counted(task, seeds, "power cuts", scale)
