"""Laser setup file: round trip, angle mapping, validation with line numbers, atomic save."""

from __future__ import annotations

import numpy as np
import pytest

from theodolite.laser.setup import (
    LaserMapping,
    Setup,
    SetupError,
    dump_setup,
    load_setup,
    parse_setup,
    save_setup,
)

pytestmark = pytest.mark.host


def test_default_setup_round_trips_through_the_file(tmp_path):
    setup = Setup().with_changes(
        baseline_mm=512.5,
        lasers={"A": LaserMapping(12.5, -1), "C": LaserMapping(-3.0, 1), "D": LaserMapping(0, 1)},
        tool_offset_mm=(1.0, -2.0, 30.0),
    )
    path = tmp_path / "lab.toml"
    save_setup(setup, path)
    assert load_setup(path) == setup
    assert [p.name for p in tmp_path.iterdir()] == ["lab.toml"]  # no temp file left behind


def test_mapping_inverts_and_wraps():
    m = LaserMapping(zero_offset_deg=100.0, direction=-1)
    raw = np.deg2rad([0.0, 30.0, 350.0])
    phi = m.geometric_rad(raw)
    np.testing.assert_allclose(np.rad2deg(phi), [100.0, 70.0, 110.0])
    np.testing.assert_allclose(m.raw_rad(phi), raw, atol=1e-12)


def edited(old: str, new: str) -> str:
    text = dump_setup(Setup())
    assert old in text
    return text.replace(old, new)


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


@pytest.mark.parametrize(
    "old, new, words",
    [
        ("baseline_mm = 400.0", "baseline_mm = -4.0", "baseline_mm must be a number > 0"),
        ("direction = 1", "direction = 2", "lasers.A.direction must be 1 or -1"),
        ("counts_per_rev = 20504", "counts_per_rev = 2.5", "counts_per_rev must be an integer"),
        ("photodiode_side_mm = 5.0", "photodiode_side_mm = 0", "photodiode_side_mm"),
        ("tool_offset_mm = [0.0, 0.0, 0.0]", "tool_offset_mm = [0.0, 0.0]", "3 numbers"),
        ("min_mm = [100.0", "min_mm = [5000.0", "must exceed min_mm"),
        ("angle_noise_deg = 0.0205", "angle_noise_deg = -1.0", "angle_noise_deg"),
    ],
)
def test_invalid_values_name_the_line(old, new, words):
    text = edited(old, new)
    with pytest.raises(SetupError, match=words) as info:
        parse_setup(text, "lab.toml")
    key = new.split(" =")[0]
    if "exceed" in words:
        key = "max_mm"
    assert f"lab.toml: line {line_of(text, key)}:" in str(info.value)


def test_syntax_error_and_missing_table_and_unknown_key():
    with pytest.raises(SetupError, match=r"not valid TOML.*line 2"):
        parse_setup('format = "theodolite.laser-setup/1"\nbaseline_mm = = 3\n')
    with pytest.raises(SetupError, match=r"missing table \[lasers.D\]"):
        parse_setup(edited("[lasers.D]", "[lasers.E]"))
    with pytest.raises(SetupError, match="unknown key 'baseline'"):
        parse_setup(edited("baseline_mm = 400.0", "baseline_mm = 400.0\nbaseline = 3"))
    with pytest.raises(SetupError, match="format must be"):
        parse_setup("baseline_mm = 3\n")


def test_unreadable_file_is_a_setup_error(tmp_path):
    with pytest.raises(SetupError, match="cannot read setup"):
        load_setup(tmp_path / "missing.toml")


def test_cli_setup_init_then_check(tmp_path):
    import subprocess
    import sys

    def run(*args):
        return subprocess.run(
            [sys.executable, "-m", "theodolite.cli", "laser", "setup", *args],
            capture_output=True,
            text=True,
        )

    path = tmp_path / "lab.toml"
    assert run(str(path), "--init", "--baseline", "512").returncode == 0
    assert load_setup(path).baseline_mm == 512.0
    again = run(str(path), "--init")
    assert again.returncode == 2 and "exists" in again.stderr
    shown = run(str(path))
    assert shown.returncode == 0 and parse_setup(shown.stdout) == load_setup(path)
    path.write_text(path.read_text().replace("direction = 1", "direction = 0", 1))
    bad = run(str(path))
    assert bad.returncode == 2 and "line" in bad.stderr and "Traceback" not in bad.stderr
