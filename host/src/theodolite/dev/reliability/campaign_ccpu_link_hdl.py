"""Campaign 3, HDL side: the CCPU's serial line itself corrupted (one bit flipped in a byte
with probability 1e-3, both ways) while the host tracks it in closed loop (the physics bench
of sim-hdl, under Verilator), and corrupted commands sent on purpose: each must be refused,
counted in STATUS.command_errors, reported by COMMAND_ERROR, and change nothing (the mode,
the laser mask and the captures carry on)."""

from __future__ import annotations

import random

from theodolite.dev.reliability.campaign_ccpu_link import _frame_spans
from theodolite.dev.reliability.registry import CampaignResult, Case, Scale, campaign
from theodolite.laser.frames import CcpuFrameReader, CommandEncoder

RATE = 1e-3
REVS = {"full": 40.0, "small": 12.0, "one": 40.0}
BAD_COMMANDS = {"full": 30, "small": 8, "one": 30}
INTACT_TARGET = 0.99
SIMULATOR = "verilator"


def bad_commands(rng: random.Random, n: int, revs: float) -> list[list]:
    """n commands that would stop the CCPU (idle, every laser off), one bit flipped in each
    (END bytes left alone: a flipped END is a framing fault the link run covers)."""
    enc = CommandEncoder()
    out = []
    for k in range(n):
        good = bytearray(enc.set_mode("idle") if k % 2 else enc.set_config(0, 4, 700))
        i = rng.randrange(1, len(good) - 1)
        good[i] ^= 1 << rng.randrange(8)
        at = 3.0 + (revs - 6.0) * k / n
        out.append([at, bytes(good).hex()])
    return out


def check(r: dict, sent_bad: int) -> list[str]:
    problems = []
    stream = bytes.fromhex(r["stream"])
    noisy = r["frames"]
    spans = _frame_spans(stream)
    hit = set(r["rx_hit_offsets"])
    intact = [s for s in spans if not any(i in hit for i in range(s[0], s[1] + 1))]
    genuine = len(noisy) - _forged(r)
    statuses = [f for f in noisy if f["type"] == "STATUS"]
    if statuses and statuses[-1]["command_errors"] < sent_bad:
        problems.append(
            f"{statuses[-1]['command_errors']} command errors for {sent_bad} bad commands"
        )
    if any(s["laser_mask"] != 7 or s["mode"] == "idle" for s in statuses):
        problems.append("a corrupted command changed the mode or the laser mask")
    if not any("COMMAND_ERROR" in s["faults"] for s in statuses):
        problems.append("no STATUS reported COMMAND_ERROR")
    r["intact"] = len(intact)
    r["share"] = min(1.0, genuine / len(intact)) if intact else 1.0
    return problems


@campaign("ccpu-link-hdl", number=3, title="the CCPU's serial line corrupted at 1e-3 (cocotb)")
def run(seed: int, scale: Scale) -> CampaignResult:
    from theodolite_hdl import fault_scenarios as fs
    from theodolite_hdl.ccpu_bench import BenchConfig
    from theodolite_hdl.fault_run import build
    from theodolite_hdl.fault_run import run as run_bench

    result = CampaignResult()
    for case_seed in result.case_seeds(seed, scale, full=1, small=1):
        rng = random.Random(case_seed)
        revs = REVS[scale]
        timed = bad_commands(rng, BAD_COMMANDS[scale], revs)
        bench = fs.bench("tracking", revs)
        build(BenchConfig(**bench), SIMULATOR)
        cfg = {
            "bench": bench,
            "line_error_rate": RATE,
            "line_seed": case_seed,
            "timed_commands": timed,
        }
        r = run_bench(cfg, case_seed, SIMULATOR, prebuilt=True)
        problems = check(r, len(timed))
        forged = _forged(r)
        if forged:
            problems.append(f"{forged} forged frames")
        if r["share"] < INTACT_TARGET:
            problems.append(f"{r['share']:.4f} of intact frames decoded")
        last = [f for f in r["frames"] if f["type"] == "STATUS"][-1]
        result.record(
            Case(case_seed, f"line 1e-3 both ways, {revs:g} revolutions, {len(timed)} bad commands",
                 "; ".join(problems) or "as documented"),
            failed=bool(problems),
            score=1.0 - r["share"],
        )  # fmt: skip
        result.figures["link_bad_fixes"] = forged
        result.rows += [
            ("line bytes from the CCPU", f"{len(r['stream']) // 2:,} ({r['rx_flipped']} flipped)"),
            ("bytes to the CCPU", f"{r['tx_bytes']:,} ({r['tx_flipped']} flipped on the line)"),
            ("intact frames decoded", f"{r['share']:.4f} of {r['intact']}"),
            ("forged frames", str(forged)),
            ("fixes", str(len(r["fixes"]))),
            ("bad commands sent", f"{len(timed)}: command_errors {last['command_errors']}, "
             f"commands_ok {last['commands_ok']}"),
        ]  # fmt: skip
    return result


def _forged(r: dict) -> int:
    """Frames the host decoded from the corrupted line that the CCPU never sent."""
    from theodolite_hdl.fault_bench import frame_dict

    stream = bytes.fromhex(r["stream"])
    sent = {repr(frame_dict(f)) for f in CcpuFrameReader().feed(stream)}
    return sum(repr({k: v for k, v in f.items() if k != "rev"}) not in sent for f in r["frames"])
