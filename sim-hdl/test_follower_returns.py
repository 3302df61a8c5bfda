"""The host's WindowFollower against the CCPU Verilog when a probe takes the revolution after
the receiver comes back (docs/laser-tools.md, section 7): campaign 4's out-of-view scenario,
its check and its bench, with the receiver out of view until just before the first probe.
Slow: a Verilator run of about 18 revolutions (the campaign's own out-of-view scenarios
return before any probe)."""

from __future__ import annotations

import pytest

from theodolite_hdl import fault_scenarios as fs

OUT_REVS = 4.6  # back at 9.6 revolutions; the first probe is sent at about 9.7


@pytest.mark.hdl
@pytest.mark.slow
def test_a_receiver_back_during_a_probe_is_tracked_within_three_revolutions():
    from theodolite_hdl.ccpu_bench import BenchConfig
    from theodolite_hdl.fault_run import build, run

    on, off = fs.TRACKING_BY, fs.TRACKING_BY + OUT_REVS
    fault = {"kind": "out_of_view", "on_rev": on, "off_rev": off}
    args = {"on": on, "off": off, "end": off + 8.0}
    sc = fs.Scenario("out-of-view-probe", [fault], "reacquire", mode="tracking", args=args)
    build(BenchConfig(**fs.bench()), "verilator")
    r = run({"bench": fs.bench(sc.mode, args["end"]), "faults": sc.faults}, 1, "verilator", True)
    verdict = fs.evaluate(sc, r, clean={})  # the reacquire check needs no clean run
    assert verdict.ok, verdict.detail
    modes = [(f["rev"], f["mode"]) for f in r["frames"] if f["type"] == "STATUS"]
    probes = [t for t, mode in modes if mode == "acquisition" and on < t]
    assert probes and probes[0] < off + 1.0  # the probe took the revolution after the return
    assert [m for t, m in modes if t > probes[-1]][-1] == "tracking"
    caps = [f for f in r["frames"] if f["type"] == "CAPTURE" and probes[0] < f["rev"] < off + 3]
    acquired = [c for c in caps if "TRACKING" not in c["flags"]]
    assert len(acquired) == 1  # one acquisition window, then tracking again
