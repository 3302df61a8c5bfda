"""Campaign 1: protocol fuzzing of the real firmware ELF in simavr, through the pty.

One case is one burst of about FRAMES_PER_BURST frames, drawn from random.Random(case seed)
(a simulator campaign: plain seeded generators, so a case replays byte for byte):

- paced bursts send one item at a time (a mutated frame, a valid request, an END/ESC or
  oversized flood) and check every reply against the model (`mona_frames.expect`): the host's
  own frame decoder predicts the firmware's framing verdicts, the documented rules its replies;
- flood bursts send everything back to back at the line's full rate (random bytes, floods,
  runs of valid frames, mutated frames); the firmware may drop bytes when its receive ring
  fills, so replies are only checked to be well formed.

Every burst ends with STREAM 0 and PING (the sentinel), which must be answered; then the
board's own counters must show no start at the reset vector that was not asked for (no
watchdog reset, no jump to 0), and the EEPROM file must be byte-identical to what it was
before the burst unless the burst held a valid, in-range SET_WEIGHTS or SET_CORRECTION; and
then only that request's record slots may differ.
"""

from __future__ import annotations

import random
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from theodolite.bearing import eeprom_image as ee
from theodolite.dev.reliability import mona_frames as mf
from theodolite.dev.reliability import workers
from theodolite.dev.reliability.registry import CampaignResult, Case, Scale, campaign
from theodolite.errors import TheodoliteError
from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL
from theodolite.protocol.slip import FrameDecoder, FrameError
from theodolite.transport import SerialPort, TransportError

FRAMES_PER_BURST = 50
# What a burst can find, in the order the table counts them.
PROBLEMS = ("crash", "hang", "unrequested reset", "EEPROM changed", "wrong reply")
FULL_BURSTS = 1400  # ~78 frames a burst: over 100,000 frames
SMALL_BURSTS = 6
COMMIT_SHARE = 0.004  # of paced items: a valid SET_WEIGHTS or SET_CORRECTION (~150 ms each)
# The EEPROM bytes each committing request may write: its record's two slots.
SLOTS = {
    "SET_WEIGHTS": [range(at, at + ee.RECORD_BYTES) for at in ee.SLOTS.values()],
    "SET_CORRECTION": [range(at, at + ee.CORR_RECORD_BYTES) for at in ee.CORR_SLOTS.values()],
}
REPLY_TIMEOUT_S = 5.0  # one paced item's replies, on a loaded machine
SENTINEL_TRIES = 3
LINE_BYTES_PER_S = 11520  # 115200 baud 8N1
POLL_S = 0.2  # between checks whether the UART has taken every byte of a flood
DRAIN_S = 1.0  # then for the firmware to work off its receive ring and answer the sentinel
BOARD_KEY = "fuzz-firmware"


class Session:
    """One virtual board and its pty, reused across bursts."""

    def __init__(self) -> None:
        from theodolite.dev.board import VirtualBoard

        self._dir = tempfile.TemporaryDirectory(prefix="fuzz-firmware-")
        self.eeprom = Path(self._dir.name) / "eeprom.bin"
        self.board = VirtualBoard(eeprom=self.eeprom, heterogeneity=0.0).start()
        self.board.set_neighbour(20.0, 8.0)
        assert self.board.port is not None
        self.port = SerialPort(self.board.port)
        self.model = FrameDecoder(PROTOCOL.max_payload)  # mirrors the firmware's decoder
        self.replies = FrameDecoder(PROTOCOL.max_payload)
        self.stats = self.board.stats()
        self.eeprom_bytes = self.eeprom.read_bytes()
        self.bursts = 0

    @property
    def sentinel_seq(self) -> int:
        return mf.SENTINEL_SEQS[self.bursts % len(mf.SENTINEL_SEQS)]

    def close(self) -> None:
        self.port.close()
        self.board.__exit__(None, None, None)
        self._dir.cleanup()


@dataclass
class Burst:
    paced: bool
    items: list[tuple[str, bytes]] = field(default_factory=list)
    frames: int = 0  # frames the firmware's decoder sees (the model's events)
    commits: set[str] = field(default_factory=set)  # the committing requests the model accepts
    verdicts: Counter[str] = field(default_factory=Counter)  # of SET_WEIGHTS, SET_CORRECTION
    problems: list[tuple[str, str]] = field(default_factory=list)  # (PROBLEMS entry, what)
    latency_s: float = 0.0  # from the last byte written to the sentinel's PING reply

    def input_hex(self) -> str:
        return " | ".join(f"{kind}:{data.hex()}" for kind, data in self.items)

    def judge(self, event: bytes | FrameError, streaming: bool) -> mf.Expect:
        """The model's reply for one frame, noting what it may commit and, for the committing
        requests, whether they commit or are refused."""
        e = mf.expect(event, streaming)
        if e.commits:
            self.commits.add(e.name)
        msg = mf.REQUEST_IDS.get(event[0]) if isinstance(event, bytes) else None
        if msg and msg.name in mf.COMMITS and e.code != mf.ERROR["BAD_LENGTH"]:
            self.verdicts[f"{msg.name} sent, {'valid' if e.commits else 'to be refused'}"] += 1
        return e


def make_burst(rng: random.Random) -> Burst:
    burst = Burst(paced=rng.random() < 0.5)
    model = FrameDecoder(PROTOCOL.max_payload)
    events = 0
    while events < FRAMES_PER_BURST:
        r = rng.random()
        if burst.paced and r < COMMIT_SHARE:
            item = ("valid", mf.encode_frame(mf.commit_request(rng)))
        elif r < 0.6:
            item = mf.mutated_frame(rng)
        elif r < 0.75 or burst.paced:
            item = ("valid", mf.encode_frame(mf.valid_request(rng, allow_commit=False)))
        else:
            item = mf.flood(rng)
        if burst.paced and item[0] in ("random", "end-esc", "valid-run"):
            continue  # reply-heavy input overruns the receive ring; flood bursts send it
        burst.items.append(item)
        events += len(list(model.feed(item[1])))
    burst.frames = events
    return burst


def _read_replies(
    s: Session, burst: Burst, deadline: float, want: int | None = None
) -> list[messages.Decoded]:
    """Replies (BEARING frames dropped) until `want` arrived (None: the sentinel's PING) or
    the deadline."""
    got: list[messages.Decoded] = []

    def done() -> bool:
        return _sentinel_answered(s, got) if want is None else len(got) >= want

    while time.monotonic() < deadline and not done():
        chunk = s.port.read()
        for event in s.replies.feed(chunk):
            if isinstance(event, FrameError):
                burst.problems.append(
                    ("wrong reply", f"the board sent a corrupted frame ({event.code})")
                )
                continue
            try:
                reply = messages.decode(PROTOCOL, event, "to_host")
            except messages.MessageError as exc:
                burst.problems.append(("wrong reply", f"undecodable reply {event.hex()}: {exc}"))
                continue
            if reply.name == "ERROR" and reply.fields["code"] not in mf.ERROR.values():
                burst.problems.append(("wrong reply", f"ERROR code {reply.fields['code']}"))
            stale = reply.seq in mf.SENTINEL_SEQS and reply.seq != s.sentinel_seq
            if reply.name != "BEARING" and not (stale and reply.name in ("STREAM", "PING")):
                got.append(reply)
    return got


def _sentinel_answered(s: Session, got: list[messages.Decoded]) -> bool:
    """Both halves answered: the PING alone would not prove the stream stopped (the ring
    may have dropped the STREAM 0 in front of it)."""
    mine = [r for r in got if r.seq == s.sentinel_seq]
    stopped = any(r.name == "STREAM" and r.fields["sets"] == 0 for r in mine)
    return stopped and any(r.name == "PING" for r in mine)


def _run_paced(s: Session, burst: Burst) -> None:
    streaming = False
    for kind, data in burst.items + [("sentinel", mf.sentinel(s.sentinel_seq))]:
        expected = []
        for event in s.model.feed(data):
            expected.append(burst.judge(event, streaming))
            streaming = mf.streams_after(event, streaming)
        s.port.write(data)
        start = time.monotonic()
        got = _read_replies(s, burst, start + REPLY_TIMEOUT_S, want=len(expected))
        if kind == "sentinel":
            burst.latency_s = time.monotonic() - start
        if len(got) < len(expected):
            what = "hang" if kind == "sentinel" else "wrong reply"
            burst.problems.append(
                (
                    what,
                    f"{kind} {data.hex()}: {len(got)} of {len(expected)} replies within "
                    f"{REPLY_TIMEOUT_S} s (expected {', '.join(map(str, expected))})",
                )
            )
            return
        for e, r in zip(expected, got, strict=False):
            if not e.matches(r):
                burst.problems.append(
                    ("wrong reply", f"{kind} {data.hex()}: expected {e}, got {r.name} {r.fields}")
                )
        if len(got) > len(expected):
            extra = len(got) - len(expected)
            burst.problems.append(("wrong reply", f"{kind} {data.hex()}: {extra} extra replies"))


def _run_flood(s: Session, burst: Burst) -> None:
    data = b"".join(d for _, d in burst.items)
    for event in s.model.feed(data):
        burst.judge(event, False)
    list(s.model.feed(mf.sentinel(s.sentinel_seq)))
    data += mf.sentinel(s.sentinel_seq)
    delivered = s.board.stats()["rx_bytes"] + len(data)  # once the UART has taken it all
    writer = threading.Thread(target=s.port.write, args=(data,), daemon=True)
    writer.start()
    deadline = time.monotonic() + 20.0 + 3 * len(data) / LINE_BYTES_PER_S
    got: list[messages.Decoded] = []
    while not _sentinel_answered(s, got) and time.monotonic() < deadline:
        got += _read_replies(s, burst, time.monotonic() + POLL_S)
        if not writer.is_alive() and s.board.stats()["rx_bytes"] >= delivered:
            got += _read_replies(s, burst, time.monotonic() + DRAIN_S)
            break
    writer.join(timeout=5.0)
    end = time.monotonic()
    for _ in range(SENTINEL_TRIES - 1):  # the ring may have dropped part of the sentinel
        if _sentinel_answered(s, got):
            break
        s.port.write(mf.sentinel(s.sentinel_seq))
        got += _read_replies(s, burst, time.monotonic() + REPLY_TIMEOUT_S)
    burst.latency_s = time.monotonic() - end
    if not _sentinel_answered(s, got):
        burst.problems.append(("hang", f"no STREAM 0 and PING replies ({SENTINEL_TRIES} tries)"))


def run_burst(s: Session, burst: Burst) -> None:
    """Send the burst, then check liveness, resets and the EEPROM."""
    s.bursts += 1
    try:
        (_run_paced if burst.paced else _run_flood)(s, burst)
    except TransportError as exc:
        burst.problems.append(("hang", f"the pty failed: {exc}"))
    if not s.board.alive():
        burst.problems.append(("crash", f"the simulator died: {s.board.log().strip()[-300:]}"))
        return
    stats = s.board.stats()
    boots = stats["boots"] - s.stats["boots"]
    asked = stats["resets"] - s.stats["resets"]
    watchdog = stats["watchdog_resets"] - s.stats["watchdog_resets"]
    if boots != asked or watchdog:
        burst.problems.append(
            ("unrequested reset", f"{boots - asked} starts nobody asked for ({watchdog} watchdog)")
        )
    s.stats = stats
    after = s.eeprom.read_bytes()
    if after != s.eeprom_bytes:
        allowed = [r for name in burst.commits for r in SLOTS[name]]
        changed = [i for i, (a, b) in enumerate(zip(s.eeprom_bytes, after, strict=True)) if a != b]
        stray = [i for i in changed if not any(i in r for r in allowed)]
        if stray:
            sent = " and ".join(sorted(burst.commits)) or "no valid SET_WEIGHTS or SET_CORRECTION"
            burst.problems.append(
                ("EEPROM changed", f"{len(stray)} bytes from 0x{stray[0]:03X} changed after {sent}")
            )
    s.eeprom_bytes = after


def task(seeds: list[int]) -> CampaignResult:
    result = CampaignResult()
    frames = 0
    found = dict.fromkeys(PROBLEMS, 0)
    verdicts: Counter[str] = Counter()
    session = workers.worker_board(BOARD_KEY, Session)
    for seed in seeds:
        burst = make_burst(random.Random(seed))
        try:
            run_burst(session, burst)
        except TheodoliteError as exc:  # the control socket died with the simulator
            burst.problems.append(("crash", str(exc)))
        frames += burst.frames
        verdicts += burst.verdicts
        mode = "paced" if burst.paced else "flood"
        if burst.problems:
            for what in {what for what, _ in burst.problems}:
                found[what] += 1
            what, text = burst.problems[0]
            result.record(Case(seed, burst.input_hex(), f"{mode}: {what}: {text}"), failed=True)
            session = workers.replace_board(BOARD_KEY, Session)
        else:
            detail = f"{mode}: PING answered {burst.latency_s:.2f} s after the burst"
            result.record(
                Case(seed, burst.input_hex(), detail), failed=False, score=burst.latency_s
            )
    result.figures["fuzz_frames"] = frames
    result.rows += [(f"bursts with: {what}", str(n)) for what, n in found.items()]
    result.rows += [(what, str(n)) for what, n in sorted(verdicts.items())]
    return result


@campaign("fuzz-firmware", number=1, title="protocol fuzzing of the firmware ELF in simavr")
def run(seed: int, scale: Scale) -> CampaignResult:
    seeds = CampaignResult.case_seeds(seed, scale, full=FULL_BURSTS, small=SMALL_BURSTS)
    return workers.run_counted(task, seeds, "fuzz bursts", scale)
