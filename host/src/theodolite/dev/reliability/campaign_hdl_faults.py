"""Campaign 4: HDL faults in cocotb, each a scenario of the CCPU physics bench (the Verilog
under Verilator, which sends the same bytes as Icarus: docs/hdl-simulators.md). The scenarios
and their checks are sim-hdl's `theodolite_hdl.fault_scenarios`; a case is one scenario, its
seed the scene's. The full run adds one case per scenario of `ICARUS_CROSS_CHECK`: the same
fault under Icarus, the simulator of record, must give Verilator's frames at the same times."""

from __future__ import annotations

from theodolite.dev.reliability.registry import CampaignResult, Case, Scale, campaign

SIMULATOR = "verilator"


@campaign("hdl-faults", number=4, title="HDL fault scenarios of the CCPU physics bench (cocotb)")
def run(seed: int, scale: Scale) -> CampaignResult:
    from theodolite.progress import bar
    from theodolite_hdl import fault_scenarios as fs

    every = fs.scenarios()
    result_seeds = CampaignResult.case_seeds(seed, scale, full=len(every), small=0)
    # case seed s runs scenario s mod N, so SCALE=one replays a reported case alone
    picked = [(s, every[s % len(every)]) for s in result_seeds]
    if scale == "small":
        picked = [(i, sc) for i, sc in enumerate(every) if sc.name in fs.SMALL]
    result = CampaignResult()
    behaved = 0
    progress = bar("hdl faults")
    chosen = [sc for _, sc in picked]
    runs = fs.run_scenarios(chosen, SIMULATOR)
    for done, ((case_seed, sc), (_, v)) in enumerate(zip(picked, runs, strict=True), 1):
        behaved += v.ok
        raise_s = "-" if v.raise_revs is None else f"{v.raise_revs:.2f}"
        clear_s = "-" if v.clear_revs is None else f"{v.clear_revs:.2f}"
        result.record(
            Case(case_seed, sc.name, f"raised {raise_s}, cleared {clear_s} rev: {v.detail}"),
            failed=not v.ok,
            score=v.raise_revs or 0.0,
        )
        verdict = "PASS" if v.ok else "FAIL"
        result.rows.append((sc.name, f"{verdict}: raise {raise_s}, clear {clear_s} rev"))
        if progress is not None:
            progress(done, len(chosen))
    result.figures["hdl_faults"] = (behaved, len(chosen))
    if scale == "full":
        _cross_check(result, seed, fs)
    return result


def _cross_check(result: CampaignResult, seed: int, fs) -> None:
    every = {sc.name: (i, sc) for i, sc in enumerate(fs.scenarios())}
    same = 0
    picked = [every[name][1] for name in fs.ICARUS_CROSS_CHECK]
    for sc, differs in fs.icarus_cross_check(picked, seed):
        same += differs is None
        result.record(
            Case(every[sc.name][0], f"{sc.name} under Icarus", differs or "Verilator's frames"),
            failed=differs is not None,
        )
    result.rows.append(("Icarus = Verilator", f"{same} of {len(picked)} scenarios, every frame"))
