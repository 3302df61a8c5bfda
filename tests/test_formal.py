"""The CCPU's formal proofs that finish in seconds (k-induction), through fpga/formal/run.py as
`make -C fpga formal` runs them; the deep BMC and cover runs are left to that target."""

from __future__ import annotations

import importlib.util
import sys

import pytest
from conftest import REPO

pytestmark = pytest.mark.hdl

_spec = importlib.util.spec_from_file_location("formal_run", REPO / "fpga/formal/run.py")
assert _spec is not None and _spec.loader is not None
formal = importlib.util.module_from_spec(_spec)
sys.modules["formal_run"] = formal  # dataclasses look their module up by name
_spec.loader.exec_module(formal)

# prove_order asserts all of frame_queue:prove too; the XOR-doubling decoder (prove_x2) is not
# the CCPU's build: both are left to make -C fpga formal
QUICK = [
    "uart_tx:prove",
    "uart_rx:prove",
    "quad_decoder:prove_4x",
    "frame_queue:prove_order",
    "laser_sequencer:prove",
    "slip_rx:prove",
    "status_regs:prove",
    "cmd_decoder:prove",
    "frame_writer:prove",
    "slip_tx:prove",
]


def test_quick_proofs_pass() -> None:
    proofs = formal.select(QUICK)
    assert {p.mode for p in proofs} == {"prove"}
    results = formal.run_all(proofs)
    failed = [formal.line(r) for r in results if not r.passed]
    assert not failed, "\n".join(failed)


def test_every_sby_task_has_a_mode_and_depth() -> None:
    proofs = formal.all_proofs()
    assert {p.name for p in proofs} >= set(QUICK)
    for p in proofs:
        assert p.mode in {"bmc", "prove", "cover"}, p.name
        assert p.depth > 0, p.name


def test_unknown_proof_is_a_one_line_error() -> None:
    with pytest.raises(SystemExit, match="no formal proof 'nonesuch'"):
        formal.select(["nonesuch"])
