"""fpga/scripts/sdf_slack.py: register-to-register slack from an SDF as nextpnr writes it."""

from __future__ import annotations

import importlib.util
import json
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
