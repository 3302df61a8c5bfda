"""Run the end-to-end CCPU bench from Python: build tb_ccpu_top for the bench's parameters,
run ccpu_e2e under Icarus, return the result dictionary."""

from __future__ import annotations

import json
import tempfile
from dataclasses import asdict
from pathlib import Path

from ccpu_bench import CONFIG_ENV, RESULT_FILE, BenchConfig
from hdl_runner import BUILD_ROOT, run_bench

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
    "cmd_rx.v",
]


def run(bench: BenchConfig, seed: int = 1) -> dict:
    params = bench.hdl_parameters()
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump(asdict(bench), fh)
        config_path = fh.name
    try:
        run_bench("tb_ccpu_top", CCPU_RTL, "ccpu_e2e", params, seed, {CONFIG_ENV: config_path})
    finally:
        Path(config_path).unlink(missing_ok=True)
    return json.loads((build_dir(params) / RESULT_FILE).read_text())


def build_dir(params: dict[str, int]) -> Path:
    import hashlib

    tag = hashlib.sha1(json.dumps(params, sort_keys=True).encode()).hexdigest()[:10]
    return BUILD_ROOT / f"tb_ccpu_top-{tag}"
