"""cocotb module for one configured end-to-end CCPU run (used by tests, the CLI and the bench).

The configuration is a JSON BenchConfig named by $CCPU_BENCH_CONFIG; the result dictionary is
written to bench_result.json in the run directory.
"""

from __future__ import annotations

import json

import cocotb

from theodolite_hdl.ccpu_bench import RESULT_FILE, CcpuBench, load_config


@cocotb.test()
async def run_configured_bench(dut):
    bench = CcpuBench(dut, load_config())
    result = await bench.run()
    with open(RESULT_FILE, "w") as fh:
        json.dump(result, fh)
