"""Run the end-to-end CCPU bench from Python: build tb_ccpu_top for the bench's parameters,
run ccpu_e2e under Icarus or Verilator, return the result dictionary."""

from __future__ import annotations

import json
import tempfile
from dataclasses import asdict
from pathlib import Path

from theodolite_hdl.ccpu_bench import CONFIG_ENV, RESULT_FILE, BenchConfig
from theodolite_hdl.hdl_runner import BUILD_ROOT, build_bench, run_bench

CCPU_RTL = [
    "ccpu_top.v",
    "input_filter.v",
    "quad_decoder.v",
    "angle_counter.v",
    "photo_capture.v",
    "laser_sequencer.v",
    "frame_queue.v",
    "slip_tx.v",
    "uart_tx.v",
    "uart_rx.v",
    "slip_rx.v",
    "cmd_decoder.v",
    "frame_writer.v",
    "status_regs.v",
    "us_tick.v",
    "step_timer.v",
    "reg_copy.v",
]


def build(bench: BenchConfig, simulator: str = "icarus") -> Path:
    """Build tb_ccpu_top for the bench's parameters; parallel runs then share the build."""
    return build_bench("tb_ccpu_top", CCPU_RTL, bench.hdl_parameters(), simulator)


def run(
    bench: BenchConfig,
    seed: int = 1,
    simulator: str = "icarus",
    prebuilt: bool = False,
    netlist: Path | None = None,
) -> dict:
    """One run in its own directory (events.txt, results), so runs in parallel never mix.
    netlist: ccpu_top synthesised for these parameters (theodolite_hdl.gatesim) instead of
    the RTL."""
    params = bench.hdl_parameters()
    BUILD_ROOT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ccpu-run-", dir=BUILD_ROOT) as tmp:
        run_dir = Path(tmp)
        config_path = run_dir / "bench_config.json"
        config_path.write_text(json.dumps(asdict(bench)))
        run_bench(
            "tb_ccpu_top",
            CCPU_RTL,
            "theodolite_hdl.ccpu_e2e",
            params,
            seed,
            {CONFIG_ENV: str(config_path)},
            test_dir=run_dir,
            simulator=simulator,
            prebuilt=prebuilt,
            netlist=netlist,
        )
        return json.loads((run_dir / RESULT_FILE).read_text())
