"""The synthesised CCPU (yosys synth_ice40, simulated with yosys's iCE40 cell models) sends the
RTL's UART bytes at the RTL's simulated times through the same end-to-end bench: the short
case. The long scene is `make -C fpga gatesim`."""

from __future__ import annotations

import pytest

from theodolite_hdl.gatesim import cross_check, short_bench


@pytest.mark.hdl
def test_the_netlist_sends_the_rtls_bytes_at_the_same_times():
    bench = short_bench(lines=128, fixes=1)
    bench.max_revs = 1.6  # the STATUS after reset, the period's, and the first window's CAPTURE
    r = cross_check(bench, seed=11)
    assert r["bytes_rtl"] >= 64, r  # 94 bytes when this was written
    assert r["identical"], r
