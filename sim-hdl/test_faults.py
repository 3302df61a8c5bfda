"""Campaign 4's small fixed-seed version (docs/reliability.md): the scenarios of
fault_scenarios.SMALL on the physics bench under Verilator (the full set: make reliability)."""

from __future__ import annotations

import pytest

from theodolite_hdl import fault_scenarios as fs


@pytest.mark.hdl
def test_small_fault_scenarios_behave_as_documented():
    chosen = [s for s in fs.scenarios() if s.name in fs.SMALL]
    verdicts = [v for _, v in fs.run_scenarios(chosen, "verilator")]
    assert len(verdicts) == len(fs.SMALL)
    failed = [f"{v.name}: {v.detail}" for v in verdicts if not v.ok]
    assert not failed, failed


@pytest.mark.hdl
def test_serial_line_at_1e3_and_corrupted_commands_small():
    """ccpu-link-hdl's small run: no forged frame, >= 99 % of intact frames, every corrupted
    command refused and counted, the mode and mask untouched."""
    from theodolite.dev.reliability.campaign_ccpu_link_hdl import run

    result = run(1, "small")
    assert result.cases == 1 and result.failures == 0, result.worst
    assert result.figures["link_bad_fixes"] == 0
