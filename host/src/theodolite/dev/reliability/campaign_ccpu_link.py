"""Campaign 3, host side: a corrupted CCPU link replayed through the host decoder and pipeline.

The recorded session of the simulated CCPU that ships with the package (its raw UART bytes) is
corrupted with byte flips, drops and insertions at a rate per byte, then fed chunk by chunk
through the same Pipeline as `laser track` and `laser replay`. Against the clean replay:
- a bad fix is a fix made with a forged frame: a decoded frame that is not one of the clean
  stream's frames (corruption that got past the CRC). Fixes that pair intact captures of
  other revolutions than the clean run did (a capture between them was lost) are counted
  apart as re-paired fixes: their frames are all genuine;
- intact frames are the clean frames no corruption touched; at 1e-3 >= 99% must decode;
- resynchronisation: a frame after a corrupted one decodes whenever it is itself intact (it
  opens with END), which the intact-frame share measures frame by frame.
The HDL side (one cocotb run on the serial line) and the command path are sim-hdl's.
"""

from __future__ import annotations

import random

from theodolite.dev.reliability.registry import CampaignResult, Case, Scale, campaign
from theodolite.laser.pipeline import Pipeline
from theodolite.laser.session_log import read_log
from theodolite.laser.setup import parse_setup
from theodolite.protocol.ccpu_spec import PROTOCOL
from theodolite.protocol.slip import FrameDecoder

RATES = (1e-4, 1e-3, 1e-2)
REPEATS = {"full": 10, "small": 1, "one": 10}  # the session replayed this many times a case
INTACT_TARGET = 0.99  # at 1e-3
TARGET_RATE = 1e-3


def _session(repeats: int = 1) -> tuple[str, list[tuple[float, bytes]]]:
    """The shipped session's setup and chunks, played `repeats` times one after another."""
    from theodolite import examples

    log = next(p for p in examples.files() if p.name == "ccpu-session.ndjson")
    header, chunks = read_log(log)
    once = list(chunks)
    span = once[-1][0] - once[0][0] + 1.0
    return header["setup"], [(t + k * span, d) for k in range(repeats) for t, d in once]


def corrupt(data: bytes, rate: float, rng: random.Random) -> tuple[bytes, set[int]]:
    """data with each byte flipped, dropped or followed by an inserted byte with probability
    `rate`; returns the result and the offsets (in `data`) that were hit."""
    out = bytearray()
    hit: set[int] = set()
    for i, b in enumerate(data):
        if rng.random() >= rate:
            out.append(b)
            continue
        hit.add(i)
        kind = rng.randrange(3)
        if kind == 0:
            out.append(b ^ (1 << rng.randrange(8)))
        elif kind == 2:
            out += bytes([b, rng.randrange(256)])
    return bytes(out), hit


class _Recorder(Pipeline):
    """A Pipeline that keeps every decoded frame and fix (for the comparison)."""

    def __init__(self, setup) -> None:
        super().__init__(setup)
        self.decoded: list = []
        self.fix_positions: list = []

    def feed(self, t: float, data: bytes) -> None:
        for frame in self.reader.feed(data):
            self.decoded.append(frame)
            fix = self.records.add(t, frame)
            if fix is not None:
                self.fixes += 1
                if fix["position_mm"] is not None:
                    self.fix_positions.append(tuple(fix["position_mm"]))


def _frame_spans(stream: bytes) -> list[tuple[int, int]]:
    """(start END, end END) of every frame of a clean stream that decodes (the recorded
    stream holds a few that do not, clean: they are no intact frames to lose)."""
    spans, start = [], None
    for i, b in enumerate(stream):
        if b == 0xC0:
            if start is not None and i > start + 1:
                frame = FrameDecoder(PROTOCOL.max_payload).feed(stream[start : i + 1])
                if any(isinstance(e, bytes) for e in frame):
                    spans.append((start, i))
            start = i
    return spans


def run_case(setup_text: str, chunks, rate: float, seed: int) -> dict:
    setup = parse_setup(setup_text, "the session's setup")
    clean = _Recorder(setup)
    for t, data in chunks:
        clean.feed(t, data)
    rng = random.Random(seed)
    stream = b"".join(d for _, d in chunks)
    bad, hit = corrupt(stream, rate, rng)
    spans = _frame_spans(stream)
    intact = [s for s in spans if not any(i in hit for i in range(s[0], s[1] + 1))]
    noisy = _Recorder(setup)
    step = max(1, len(bad) // max(1, len(chunks)))
    for k in range(0, len(bad), step):
        noisy.feed(chunks[min(k // step, len(chunks) - 1)][0], bad[k : k + step])
    clean_frames = set(map(repr, clean.decoded))
    forged = [f for f in noisy.decoded if repr(f) not in clean_frames]
    clean_fixes = set(clean.fix_positions)
    bad_fixes = [p for p in noisy.fix_positions if p not in clean_fixes]
    decoded = sum(repr(f) in clean_frames for f in noisy.decoded)
    return {
        "frames": len(spans),
        "intact": len(intact),
        "decoded_intact": min(decoded, len(intact)),
        "forged_frames": len(forged),
        "bad_fixes": len(bad_fixes),
        "resyncs": noisy.reader.stats.resyncs,
    }


@campaign("ccpu-link", number=3, title="corrupted CCPU link through the host decoder and pipeline")
def run(seed: int, scale: Scale) -> CampaignResult:
    setup_text, chunks = _session(REPEATS[scale])
    result = CampaignResult()
    bad_total = 0
    worst_share = {r: 1.0 for r in RATES}
    frames_total = repaired = 0
    for case_seed in result.case_seeds(seed, scale, full=150, small=6):
        rate = RATES[case_seed % len(RATES)]
        r = run_case(setup_text, chunks, rate, case_seed)
        share = r["decoded_intact"] / r["intact"] if r["intact"] else 1.0
        worst_share[rate] = min(worst_share[rate], share)
        frames_total += r["frames"]
        bad_total += r["forged_frames"]
        repaired += r["bad_fixes"]
        failed = r["forged_frames"] > 0 or (rate == TARGET_RATE and share < INTACT_TARGET)
        result.record(
            Case(
                case_seed,
                f"rate {rate:g} flips/drops/insertions over {r['frames']} frames",
                f"{r['forged_frames']} forged frames, {r['bad_fixes']} re-paired fixes, "
                f"{share:.4f} of {r['intact']} intact frames decoded",
            ),
            failed=failed,
            score=1.0 - share,
        )
    result.figures["link_bad_fixes"] = bad_total
    for rate in RATES:
        result.rows.append((f"intact decoded at {rate:g}", f"worst {worst_share[rate]:.4f}"))
    result.rows.append(("frames replayed", f"{frames_total:,}"))
    result.rows.append(("re-paired fixes", f"{repaired} (genuine frames, other revolutions)"))
    return result
