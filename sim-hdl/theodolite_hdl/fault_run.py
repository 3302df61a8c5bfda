"""Run one fault scenario of the physics bench (fault_bench) and return its result."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from theodolite_hdl.ccpu_bench import CONFIG_ENV, RESULT_FILE, BenchConfig
from theodolite_hdl.ccpu_run import CCPU_RTL
from theodolite_hdl.hdl_runner import BUILD_ROOT, build_bench, run_bench


def build(bench: BenchConfig, simulator: str = "icarus") -> Path:
    return build_bench("tb_ccpu_top", CCPU_RTL, bench.hdl_parameters(), simulator)


def run(cfg: dict, seed: int = 1, simulator: str = "icarus", prebuilt: bool = False) -> dict:
    """cfg as fault_bench reads it ({"bench": {...}, "faults": [...], ...})."""
    params = BenchConfig(**cfg["bench"]).hdl_parameters()
    BUILD_ROOT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ccpu-fault-", dir=BUILD_ROOT) as tmp:
        run_dir = Path(tmp)
        path = run_dir / "fault_config.json"
        path.write_text(json.dumps(cfg))
        run_bench(
            "tb_ccpu_top",
            CCPU_RTL,
            "theodolite_hdl.fault_bench",
            params,
            seed,
            {CONFIG_ENV: str(path)},
            test_dir=run_dir,
            simulator=simulator,
            prebuilt=prebuilt,
        )
        return json.loads((run_dir / RESULT_FILE).read_text())
