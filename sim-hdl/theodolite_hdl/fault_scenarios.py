"""Campaign 4's scenarios (issue 13): each a fault of the physics bench (fault_events) and what
the CCPU must do about it, checked on the frames the host decoded (fault_bench).

Time base: a revolution of 1024 counts (256 lines) at 24 clocks a count, SET_CONFIG's motor
timeout at 1.5 revolutions (the design's default, 2.5, could not raise STALL within two
revolutions), STATUS once a revolution. A fault is on for [ON, OFF) revolutions; its bits must
show within RAISE_REVS of ON and be gone within CLEAR_REVS of OFF; captures must keep coming
(no gap over HANG_REVS); a glitch below the filter width must leave the CCPU's bytes exactly
those of the run without it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from theodolite.laser.frames import CommandEncoder
from theodolite_hdl import fault_events as fe
from theodolite_hdl.fault_run import run

LINES = 256
CLOCKS_PER_COUNT = 24
BAUD = 12_000_000
FILTER = 4  # SET_CONFIG.glitch_width: a level must hold this many clocks
ON, OFF, END = 2.5, 5.5, 9.0
TRACKING_BY = 5.0  # revolutions: the host tracks by then
RAISE_REVS = CLEAR_REVS = 2.0
REACQUIRE_REVS = 3.0
HANG_REVS = 2.0
MOTORS = "ACD"
REV_US = LINES * 4 * CLOCKS_PER_COUNT / 48e6 * 1e6
TIMEOUT_US = int(1.5 * REV_US)


def bench(mode: str = "acquisition", revs: float = END) -> dict:
    return dict(
        scene={"lines": LINES},
        mode=mode,
        fixes=1,
        clocks_per_count=CLOCKS_PER_COUNT,
        baud=BAUD,
        max_revs=revs,
        commands=[CommandEncoder().set_config(7, FILTER, TIMEOUT_US).hex()],
    )


@dataclass
class Scenario:
    name: str
    faults: list
    check: str  # which check below
    mode: str = "acquisition"
    args: dict = field(default_factory=dict)


def scenarios() -> list[Scenario]:
    out = []
    inputs = [(f"enc_a_{MOTORS[m]}", fe.enc_a(m)) for m in range(3)]
    inputs += [(f"enc_b_{MOTORS[m]}", fe.enc_b(m)) for m in range(3)]
    inputs += [(f"beam_{MOTORS[m]}", fe.beam(m)) for m in range(3)]
    inputs += [(f"photo_{p}", fe.photo_line(p)) for p in range(4)]
    for name, sig in inputs:
        for below, width in ((True, FILTER - 1), (False, FILTER + 1)):
            g = {
                "kind": "glitch",
                "signal": sig,
                "width_clocks": width,
                "on_rev": ON,
                "off_rev": OFF,
            }
            kind = "below" if below else "above"
            out.append(
                Scenario(f"glitch-{kind}-{name}", [g], f"glitch_{kind}", args={"signal": sig})
            )
    w = {"on_rev": ON, "off_rev": OFF}
    for m in range(3):
        bit = f"ILLEGAL_{MOTORS[m]}"
        out.append(
            Scenario(
                f"illegal-{MOTORS[m]}",
                [{"kind": "illegal", "motor": m, **w}],
                "status_bit",
                args={"bit": bit},
            )
        )
    out.append(
        Scenario(
            "stall-restart-C",
            [{"kind": "stall", "motor": 1, **w}],
            "status_bit",
            args={"bit": "STALL_C"},
        )
    )
    out.append(
        Scenario(
            "no-beam-break-D",
            [{"kind": "no_beam_break", "motor": 2, **w}],
            "status_bit",
            args={"bit": "STALL_D"},
        )
    )
    out.append(
        Scenario(
            "photo-stuck-high-2",
            [{"kind": "stuck_high", "photo": 2, **w}],
            "photo_stuck",
            args={"photo": 2, "bit": "PHOTO_STUCK_2"},
        )
    )
    out.append(
        Scenario(
            "photo-stuck-low-3",
            [{"kind": "stuck_low", "photo": 3, **w}],
            "photo_dark",
            args={"photo": 3},
        )
    )
    refl = [{"kind": "reflection", "laser": laser, "photo": 2, **w} for laser in range(3)]
    out.append(Scenario("reflection-photo-2", refl, "reflection"))
    # out of view once the host tracks (its acquisition fix comes at about 3.2 revolutions)
    for name, out_revs in (("out-of-view-1rev", 1.0), ("out-of-view-4rev", 4.0)):
        on, off = TRACKING_BY, TRACKING_BY + out_revs
        f = {"kind": "out_of_view", "on_rev": on, "off_rev": off}
        args = {"on": on, "off": off, "end": off + 8.0}
        out.append(Scenario(name, [f], "reacquire", mode="tracking", args=args))
    return out


SMALL = (
    "glitch-below-photo_0",
    "glitch-above-photo_1",
    "illegal-A",
    "stall-restart-C",
    "out-of-view-1rev",
)


@dataclass
class Verdict:
    name: str
    ok: bool
    raise_revs: float | None
    clear_revs: float | None
    detail: str


def _statuses(r):
    return [f for f in r["frames"] if f["type"] == "STATUS"]


def _captures(r):
    return [f for f in r["frames"] if f["type"] == "CAPTURE"]


def _hang(r, end: float) -> str | None:
    revs = [0.0] + [c["rev"] for c in _captures(r)] + [end]
    gap = max(b - a for a, b in zip(revs, revs[1:], strict=False))
    return f"captures stopped for {gap:.2f} revolutions" if gap > HANG_REVS else None


def _revs(x: float | None) -> str:
    return "never" if x is None else f"{x:.2f}"


def _status_bit(r, bit: str, off: float, problems: list[str]):
    """When STATUS bit `bit` was first raised after ON and first clear after `off`
    (revolutions after each), with a problem for every bound it misses."""
    seen = [s["rev"] for s in _statuses(r) if bit in s["faults"]]
    during = [t for t in seen if ON <= t]
    raised = during[0] - ON if during else None
    after = [s["rev"] for s in _statuses(r) if s["rev"] >= off and bit not in s["faults"]]
    cleared = after[0] - off if after else None
    late = [t for t in seen if t >= off + CLEAR_REVS]
    if raised is None or raised > RAISE_REVS:
        problems.append(f"{bit} not raised within {RAISE_REVS:g} revolutions")
    if cleared is None or cleared > CLEAR_REVS or late:
        problems.append(f"{bit} not cleared within {CLEAR_REVS:g} revolutions")
    if [t for t in seen if t < ON]:
        problems.append(f"{bit} before the fault")
    return raised, cleared


def evaluate(sc: Scenario, r: dict, clean: dict) -> Verdict:
    problems: list[str] = []
    notes: list[str] = []
    end = sc.args.get("end", END)
    on = sc.args.get("on", ON)
    hang = _hang(r, end)
    if hang:
        problems.append(hang)
    off = sc.args.get("off", OFF)
    raised = cleared = None
    if sc.check == "glitch_below":
        if r["stream"] != clean["stream"]:
            problems.append("a glitch below the filter width changed the CCPU's bytes")
    elif sc.check == "glitch_above":
        sig = sc.args["signal"]
        faults = {b for s in _statuses(r) for b in s["faults"]}
        if faults:
            problems.append(f"status bits {sorted(faults)} for a legal glitch")
        if sig >= fe.photo_line(0):
            p = sig - fe.photo_line(0)
            most = max([c["pulses"][p] for c in _captures(clean)], default=0)
            extra = [c for c in _captures(r) if ON <= c["rev"] and c["pulses"][p] > most]
            if not extra:
                problems.append("no capture counted the glitch as a pulse: the filter ate it")
            raised = extra[0]["rev"] - ON if extra else None
        elif sig >= fe.beam(0):
            m = sig - fe.beam(0)
            mine = {s["rev_counts"][m] for s in _statuses(r)} - {
                s["rev_counts"][m] for s in _statuses(clean)
            }
            if not mine:
                problems.append("no short revolution latched: the filter ate the glitch")
        elif r["probed"] and r["direction_changes"] == 0:
            problems.append("the decoders never changed direction: the filter ate the glitch")
    elif sc.check == "status_bit":
        raised, cleared = _status_bit(r, sc.args["bit"], off, problems)
    elif sc.check in ("photo_dark", "photo_stuck", "reflection"):
        if sc.check == "photo_stuck":  # the STATUS bit, and its captures as a dark one's
            bit_revs = _status_bit(r, sc.args["bit"], off, problems)
        p = sc.args.get("photo", 2)
        lit = {c["laser"] for c in _captures(clean) if c["pulses"][p] > 0}

        def shows(c):
            return "REFLECTION" in c["flags"] if sc.check == "reflection" else c["pulses"][p] == 0

        caps = [c for c in _captures(r) if c["laser"] in lit]
        on_caps = [c["rev"] - ON for c in caps if c["rev"] >= ON and shows(c)]
        raised = on_caps[0] if on_caps else None
        after = [c["rev"] - off for c in caps if c["rev"] >= off and not shows(c)]
        cleared = after[0] if after else None
        wrong_during = [c for c in caps if ON + RAISE_REVS <= c["rev"] < off and not shows(c)]
        wrong_after = [c for c in caps if c["rev"] >= off + CLEAR_REVS and shows(c)]
        if raised is None or raised > RAISE_REVS or wrong_during:
            problems.append(f"photodiode {p} not reported within {RAISE_REVS:g} revolutions")
        if cleared is None or cleared > CLEAR_REVS or wrong_after:
            problems.append(f"photodiode {p} not back within {CLEAR_REVS:g} revolutions")
        if sc.check == "photo_stuck":
            notes.append(f"its pulses 0 / back {_revs(raised)} / {_revs(cleared)}")
            raised, cleared = bit_revs
    elif sc.check == "reacquire":
        fixes = r["fixes"]
        during = [f for f in fixes if on + 1.0 <= f[0] < off]
        if during:
            problems.append(f"{len(during)} fixes while the receiver was out of view")
        nohit = [c["rev"] - on for c in _captures(r) if c["rev"] >= on and not c["hit"]]
        raised = nohit[0] if nohit else None
        if raised is None or raised > RAISE_REVS:
            problems.append("no NO_HIT capture within two revolutions")
        # re-acquired: the first fix of tracking captures after the return; the first fix of
        # any kind (the host's acquisition fix, when it fell back to acquisition) beside it
        back = [f[0] - off for f in fixes if f[0] >= off]
        tracked = [f[0] - off for f in fixes if f[0] >= off and f[2]]
        cleared = tracked[0] if tracked else None
        if back:
            notes.append(f"first fix {back[0]:.2f} rev after the return")
        if cleared is None or cleared > REACQUIRE_REVS:
            problems.append(f"no tracking fix within {REACQUIRE_REVS:g} revolutions of the return")
    detail = "; ".join(problems + notes) if problems else "; ".join(["as documented", *notes])
    return Verdict(sc.name, not problems, raised, cleared, detail)


def run_scenarios(
    chosen: list[Scenario], simulator: str = "verilator", seed: int = 1, progress=None
):
    """Run the clean references and the scenarios; yields (Scenario, Verdict)."""
    from theodolite_hdl.ccpu_bench import BenchConfig
    from theodolite_hdl.fault_run import build

    build(BenchConfig(**bench()), simulator)
    clean = {}
    for sc in chosen:
        end = sc.args.get("end", END)
        if (sc.mode, end) not in clean:
            ref = {"bench": bench(sc.mode, end)}
            clean[sc.mode, end] = run(ref, seed, simulator, prebuilt=True)
        # the direction probe reads a net inside ccpu_top: Icarus only (Verilator's is not public)
        probe = simulator == "icarus" and sc.check == "glitch_above"
        cfg = {"bench": bench(sc.mode, end), "faults": sc.faults, "probe_direction": probe}
        try:
            r = run(cfg, seed, simulator, prebuilt=True)
        except AssertionError as exc:  # the cocotb test itself failed: the bench's own log says why
            yield sc, Verdict(sc.name, False, None, None, f"bench failed: {exc}")
            continue
        r["probed"] = probe
        yield sc, evaluate(sc, r, clean[sc.mode, end])


# The campaign runs under Verilator; these scenarios, one of each fault the RTL reports with a
# STATUS bit or a fall-back of its own, run under Icarus (the simulator of record) as well.
ICARUS_CROSS_CHECK = ("illegal-A", "no-beam-break-D", "photo-stuck-high-2")


def icarus_cross_check(chosen: list[Scenario], seed: int = 1):
    """Each scenario under Icarus and Verilator: yields (Scenario, what differs or None)."""
    from theodolite_hdl.ccpu_bench import BenchConfig
    from theodolite_hdl.fault_run import build

    for simulator in ("verilator", "icarus"):
        build(BenchConfig(**bench()), simulator)
    for sc in chosen:
        cfg = {"bench": bench(sc.mode, sc.args.get("end", END)), "faults": sc.faults}
        fast, ref = (run(cfg, seed, sim, prebuilt=True) for sim in ("verilator", "icarus"))
        if fast["stream"] != ref["stream"]:
            yield sc, "the UART bytes differ"
        elif fast["frames"] != ref["frames"]:  # each decoded frame with its time (revolutions)
            yield sc, "the same bytes at other times"
        else:
            yield sc, None
