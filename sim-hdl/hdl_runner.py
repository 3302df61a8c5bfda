"""Build and run one cocotb bench under Icarus through the cocotb 2.x runner API.

Each parameter set gets its own build directory, and every run has an explicit seed, so a
failure reproduces with the same command.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from cocotb_tools.check_results import get_results
from cocotb_tools.runner import get_runner

HDL_DIR = Path(__file__).resolve().parent
RTL_DIR = HDL_DIR.parent / "fpga" / "rtl"
BUILD_ROOT = HDL_DIR / "sim_build"


def run_bench(
    toplevel: str,
    rtl: list[str],
    test_module: str,
    parameters: dict[str, int],
    seed: int,
    extra_env: dict[str, str] | None = None,
    test_dir: Path | None = None,
) -> None:
    """Build sim-hdl/hdl/<toplevel>.v with fpga/rtl/<rtl>, run test_module; fail on any failure.

    test_dir (default: the build directory) is where the simulation runs and writes its
    files; give each run its own when several processes may run the same bench at once."""
    tag = hashlib.sha1(json.dumps(parameters, sort_keys=True).encode()).hexdigest()[:10]
    build_dir = BUILD_ROOT / f"{toplevel}-{tag}"
    runner = get_runner("icarus")
    runner.build(
        sources=[HDL_DIR / "hdl" / f"{toplevel}.v", *(RTL_DIR / name for name in rtl)],
        includes=[RTL_DIR],
        hdl_toplevel=toplevel,
        parameters=parameters,
        build_dir=build_dir,
        timescale=("1ns", "1ps"),
    )
    results = runner.test(
        hdl_toplevel=toplevel,
        test_module=test_module,
        build_dir=build_dir,
        test_dir=test_dir or build_dir,
        seed=seed,
        extra_env=extra_env or {},
    )
    num_tests, num_failed = get_results(Path(results))
    assert num_tests > 0, f"{test_module}: no cocotb test ran"
    assert num_failed == 0, f"{test_module}: {num_failed} of {num_tests} cocotb tests failed"
