"""`theodolite bearing layout`: Eq. 6-7 with the paper's Table 8 lambdas gives Table 9."""

from __future__ import annotations

import pytest

from theodolite.bearing.layout import fmt_deg, relayout
from theodolite.bearing.weights import FRONT_SENSORS, Weights, save_weights
from theodolite.cli import main

pytestmark = pytest.mark.host

TABLE_8 = {0: 0.2717, 1: 0.3148, 2: 0.9599, 6: 1.3060, 7: 1.0440}  # IR1 IR2 IR3 IR7 IR8
TABLE_9_CORRECTED = ["0", "30.834", "3.609", "27.54", "1.98"]  # the paper prints 19.8 for IR8


def paper_weights() -> Weights:
    lam = [TABLE_8.get(i, 1.0) for i in range(8)]
    return Weights((1.0,) * 8, tuple(lam))


def test_relayout_follows_eq_6_and_7():
    moves = relayout(paper_weights(), FRONT_SENSORS)
    assert [fmt_deg(m.alpha_deg) for m in moves] == TABLE_9_CORRECTED
    ir2 = moves[1]
    assert ir2.psi_new_deg == pytest.approx(0.3148 * 45)
    assert ir2.alpha_deg == pytest.approx(abs(0.3148 * 45 - 45))


def test_layout_command_prints_table_9(tmp_path, capsys):
    path = tmp_path / "w.json"
    save_weights(path, paper_weights())
    assert main(["bearing", "layout", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()[1:]
    assert [line.split()[0] for line in lines] == ["IR1", "IR2", "IR3", "IR7", "IR8"]
    assert [line.split()[-1] for line in lines] == TABLE_9_CORRECTED


def test_layout_all_sensors(tmp_path, capsys):
    path = tmp_path / "w.json"
    save_weights(path, paper_weights())
    assert main(["bearing", "layout", "--all", str(path)]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 9


def test_fmt_deg_strips_zeros():
    assert [fmt_deg(v) for v in (0.0, -0.0001, 27.54, 1.98, 30.834, 90.0)] == [
        "0",
        "0",
        "27.54",
        "1.98",
        "30.834",
        "90",
    ]


def test_layout_of_a_bad_file_is_one_line_error(tmp_path, capsys):
    path = tmp_path / "w.json"
    path.write_text("{not json")
    assert main(["bearing", "layout", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1


def test_layout_plot_is_a_png(tmp_path, capsys):
    path, png = tmp_path / "w.json", tmp_path / "layout.png"
    save_weights(path, paper_weights())
    assert main(["bearing", "layout", str(path), "--plot", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert f"plot {png}" in capsys.readouterr().out
