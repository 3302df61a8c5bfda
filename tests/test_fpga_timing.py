"""fpga/scripts/sdf_slack.py: register-to-register slack from an SDF as nextpnr writes it."""

from __future__ import annotations

import importlib.util
import json
import os
import sys

import pytest
from conftest import REPO

pytestmark = pytest.mark.host

# a flip-flop a -> LUT l -> flip-flop b (setup on its LUT input), a pin into b's other input
# (not clocked: left out), and b's own output back into a (a second endpoint)
SDF = r"""(DELAYFILE
  (SDFVERSION "3.0")
  (TIMESCALE 1ps)
  (CELL
    (CELLTYPE "top")
    (INSTANCE )
    (DELAY
      (ABSOLUTE
        (INTERCONNECT ccpu.a_DFFLC/O ccpu.l_SB_LUT4_O_LC/I0 (500:500:500) (500:500:500))
        (INTERCONNECT ccpu.l_SB_LUT4_O_LC/O ccpu.b\[2\].q_DFFLC/I1 (300:300:300) (300:300:300))
        (INTERCONNECT pin_in/O ccpu.b\[2\].q_DFFLC/I2 (9000:9000:9000) (9000:9000:9000))
        (INTERCONNECT ccpu.b\[2\].q_DFFLC/O ccpu.a_DFFLC/I0 (100:100:100) (100:100:100))
      )
    )
  )
  (CELL
    (CELLTYPE "ICESTORM_LC")
    (INSTANCE ccpu.a_DFFLC)
    (DELAY
      (ABSOLUTE
        (IOPATH CLK O (1000:1000:1000) (1000:1000:1000))
      )
    )
    (TIMINGCHECK
      (SETUPHOLD (posedge I0) (posedge CLK) (700:700:700) (0:0:0))
    )
    )
  (CELL
    (CELLTYPE "ICESTORM_LC")
    (INSTANCE ccpu.l_SB_LUT4_O_LC)
    (DELAY
      (ABSOLUTE
        (IOPATH I0 O (1200:1200:1200) (1200:1200:1200))
      )
    )
    )
  (CELL
    (CELLTYPE "ICESTORM_LC")
    (INSTANCE ccpu.b\[2\].q_DFFLC)
    (DELAY
      (ABSOLUTE
        (IOPATH CLK O (1100:1100:1100) (1100:1100:1100))
      )
    )
    (TIMINGCHECK
      (SETUPHOLD (posedge I1) (posedge CLK) (800:800:800) (0:0:0))
      (SETUPHOLD (negedge I1) (posedge CLK) (750:750:750) (0:0:0))
      (SETUPHOLD (posedge I2) (posedge CLK) (800:800:800) (0:0:0))
    )
    )
)
"""


@pytest.fixture(scope="module")
def sdf_slack():
    path = REPO / "fpga" / "scripts" / "sdf_slack.py"
    spec = importlib.util.spec_from_file_location("sdf_slack", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks itself up there
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def test_slack_is_the_period_less_the_path_and_the_setup(sdf_slack):
    rows = sdf_slack.slacks(sdf_slack.parse(SDF), 10_000.0)
    by_pin = {pin: (slack, source) for slack, pin, source in rows}
    # a: clock-to-out 1000, net 500, LUT 1200, net 300; the larger of the two setups, 800
    assert by_pin[("ccpu.b[2].q_DFFLC", "I1")] == (
        10_000 - 3000 - 800,
        "ccpu.a_DFFLC",
    )
    assert by_pin[("ccpu.a_DFFLC", "I0")] == (
        10_000 - 1200 - 700,
        "ccpu.b[2].q_DFFLC",
    )
    # the pin's path is not clocked
    assert ("ccpu.b[2].q_DFFLC", "I2") not in by_pin
    assert [r[1] for r in rows][0] == ("ccpu.b[2].q_DFFLC", "I1")  # worst first


def test_blocks_fold_packing_suffixes_and_indices(sdf_slack):
    assert sdf_slack.block("ccpu.b[2].q_DFFLC") == "ccpu.b[k].q"
    assert sdf_slack.block("ccpu.l_SB_LUT4_O_LC") == "ccpu.l"


def test_the_command_lists_failing_groups_and_ends_with_json(sdf_slack, tmp_path, capsys):
    sdf = tmp_path / "t.sdf"
    sdf.write_text(SDF)
    assert sdf_slack.main(["sdf_slack.py", str(sdf), "400"]) == 0  # 2.5 ns: a -> b fails
    lines = capsys.readouterr().out.splitlines()
    assert "1 failing" in lines[0] and "worst slack -1.30 ns" in lines[0]
    assert "ccpu.a -> ccpu.b[k].q" in lines[1]
    assert json.loads(lines[-1]) == {
        "mhz": 400.0,
        "endpoints": 2,
        "failing": 1,
        "worst_slack_ns": -1.3,
    }


def test_a_missing_sdf_is_a_one_line_error(sdf_slack, tmp_path, capsys):
    assert sdf_slack.main(["sdf_slack.py", str(tmp_path / "none.sdf"), "60"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: no SDF at") and "make -C fpga bitstream" in err


@pytest.mark.parametrize("mhz", ["sixty", "0", "-5"])
def test_a_bad_frequency_is_a_one_line_error(sdf_slack, tmp_path, capsys, mhz):
    sdf = tmp_path / "t.sdf"
    sdf.write_text(SDF)
    assert sdf_slack.main(["sdf_slack.py", str(sdf), mhz]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: MHZ must be a positive number") and err.count("\n") == 1


# ---------------------------------------------------------------- timing_sweep.py

FAKE_NEXTPNR = """#!/bin/sh
# nextpnr-ice40 stand-in: writes the --report JSON with an Fmax of 50 + seed MHz
while [ $# -gt 0 ]; do
  case "$1" in
    --seed) seed=$2; shift ;;
    --report) report=$2; shift ;;
  esac
  shift
done
cat > "$report" <<JSON
{"fmax": {"clk": {"achieved": $((50 + seed)).5, "constraint": 48}},
 "utilization": {"ICESTORM_LC": {"used": $((3400 + seed)), "available": 5280}}}
JSON
"""


@pytest.fixture
def timing_sweep(tmp_path, monkeypatch):
    path = REPO / "fpga" / "scripts" / "timing_sweep.py"
    spec = importlib.util.spec_from_file_location("timing_sweep", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["timing_sweep"] = module
    spec.loader.exec_module(module)
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "nextpnr-ice40"
    fake.write_text(FAKE_NEXTPNR)
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}:{os.environ['PATH']}")
    for name in ("design.json", "pins.pcf"):
        (tmp_path / name).write_text("{}")
    return module


def sweep(module, tmp_path, *extra):
    return module.main(
        [str(tmp_path / "design.json"), str(tmp_path / "pins.pcf"), str(tmp_path / "out"), *extra]
    )


def test_the_sweep_prints_each_seed_and_the_worst(timing_sweep, tmp_path, capsys):
    assert sweep(timing_sweep, tmp_path, "--seeds", "1-4", "--min-mhz", "51") == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("seed 1: Fmax  51.50 MHz, 3401 logic cells")
    assert lines[4].startswith("worst: seed 1, 51.50 MHz (meets >= 51 MHz on every seed)")
    figures = json.loads(lines[-1])
    assert figures["fmax_by_seed_mhz"] == {"1": 51.5, "2": 52.5, "3": 53.5, "4": 54.5}
    assert figures["fmax_worst_seed"] == 1 and figures["up5k_lc_seed1"] == 3401
    assert figures["sweep_meets_targets"] is True


def test_a_seed_under_the_target_fails_the_sweep(timing_sweep, tmp_path, capsys):
    assert sweep(timing_sweep, tmp_path, "--seeds", "1,5", "--min-mhz", "53") == 1
    out = capsys.readouterr().out
    assert "worst: seed 1, 51.50 MHz (MISSES >= 53 MHz on every seed)" in out
    # too many cells (3403) at the first seed swept
    assert (
        sweep(timing_sweep, tmp_path, "--seeds", "3", "--min-mhz", "50", "--max-lcs", "3400") == 1
    )


@pytest.mark.parametrize("seeds", ["0-3", "a-b", "1,,2"])
def test_bad_seeds_are_a_usage_error(timing_sweep, tmp_path, capsys, seeds):
    with pytest.raises(SystemExit) as exc:
        sweep(timing_sweep, tmp_path, "--seeds", seeds)
    assert exc.value.code == 2
    assert "seeds" in capsys.readouterr().err
