"""make bench's report: parsing the benchmarks' last lines and judging figures against targets."""

from __future__ import annotations

import pytest

from theodolite.dev.benchreport.figures import ParseError, figures_for, parse_last_line

pytestmark = pytest.mark.host

FIRMWARE_LINE = (
    "table\n\nbearing_cycles=900 float_cycles=5000 naive_cycles=24000 max_err_deg=0.01 "
    "flash_bytes=8022 ram_bytes=895 adc_bound_hz=1201.92 achieved_hz=1100.5\n"
)


def test_key_value_last_line():
    f = parse_last_line(FIRMWARE_LINE)
    assert f["bearing_cycles"] == 900 and isinstance(f["bearing_cycles"], int)
    assert f["achieved_hz"] == pytest.approx(1100.5)


def test_json_last_line_and_text_values():
    f = parse_last_line('row 1\n{"revs_per_fix_tracking": 1.1, "fmax_mhz": null}\n')
    assert f == {"revs_per_fix_tracking": 1.1, "fmax_mhz": None}
    assert parse_last_line("engine=kernel robots=3")["engine"] == "kernel"


@pytest.mark.parametrize("text", ["", "just a table row", "{not json", "[1, 2]"])
def test_unreadable_last_line_is_refused(text):
    with pytest.raises(ParseError):
        parse_last_line(text)


def test_verdicts_derived_figures_and_anchors():
    values = parse_last_line(FIRMWARE_LINE)
    figs = {fig.key: fig for fig in figures_for("firmware", values)}
    assert figs["bearing_cycles"].verdict(900) == "ok"
    assert figs["bearing_cycles"].verdict(1001) == "MISSED"
    assert figs["speedup_vs_naive"].value(values) == pytest.approx(24000 / 900)
    assert figs["adc_rate_share"].value(values) == pytest.approx(1100.5 / 1201.92)
    assert "24000" in figs["bearing_cycles"].anchor_text(values)
    assert figs["ram_bytes"].verdict(None) == "not measured"


def test_calibration_quality_rows_carry_the_papers_anchor():
    values = {"heldout_uncal": 14.0, "heldout_etalambda_ga": 2.7, "gap_eta_lsq": 0.1}
    figs = {f.key: f for f in figures_for("calibration", values)}
    assert "18.1" in figs["heldout_uncal"].anchor_text(values)
    assert "2.8" in figs["heldout_etalambda_ga"].anchor_text(values)
    assert figs["gap_eta_lsq"].anchor_text(values) == ""
