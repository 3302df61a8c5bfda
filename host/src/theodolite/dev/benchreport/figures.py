"""What each benchmark's machine-readable last line means: the project's targets, anchors
from the paper, the thesis, or a baseline measured in the same run."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass


class ParseError(ValueError):
    """A benchmark's last line is neither key=value pairs nor one JSON object."""


def parse_last_line(stdout: str) -> dict:
    """Figures from the last non-empty line: a JSON object or space-separated key=value."""
    lines = [ln.strip() for ln in stdout.splitlines() if ln.strip()]
    if not lines:
        raise ParseError("the command printed nothing")
    last = lines[-1]
    if last.startswith("{"):
        try:
            data = json.loads(last)
        except json.JSONDecodeError as exc:
            raise ParseError(f"last line is not valid JSON: {exc}") from None
        if not isinstance(data, dict):
            raise ParseError("last line is JSON but not an object")
        return data
    pairs = last.split()
    if not all("=" in p for p in pairs):
        raise ParseError(f"last line is not key=value pairs: {last[:80]!r}")
    return {k: _number(v) for k, v in (p.split("=", 1) for p in pairs)}


def _number(text: str):
    try:
        value = float(text)
    except ValueError:
        return text
    return int(value) if value.is_integer() and "." not in text else value


@dataclass(frozen=True)
class Figure:
    key: str  # key in the last line, or a name for a derived figure
    label: str
    unit: str = ""
    target: tuple[str, float] | None = None  # ("<=" | ">=", limit)
    anchor: str | Callable[[dict], str] = ""  # text, or text built from the same run's figures
    derive: Callable[[dict], float] | None = None  # for figures computed from others

    def value(self, figures: dict):
        if self.derive is not None:
            try:
                return self.derive(figures)
            except (KeyError, TypeError, ZeroDivisionError):
                return None
        return figures.get(self.key)

    def verdict(self, value) -> str:
        if self.target is None:
            return ""
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            return "not measured"
        op, limit = self.target
        return "ok" if (value <= limit if op == "<=" else value >= limit) else "MISSED"

    def anchor_text(self, figures: dict) -> str:
        if callable(self.anchor):
            try:
                return self.anchor(figures)
            except (KeyError, TypeError, ValueError):
                return "baseline not in this run"
        return self.anchor


def _f(key: str, fmt: str = "{:g}") -> Callable[[dict], str]:
    return lambda f: fmt.format(f[key])


FIRMWARE = [
    Figure(
        "bearing_cycles",
        "cycles per bearing, fixed-point kernel",
        "cycles",
        ("<=", 1000),
        lambda f: (
            f"naive float (sinf/cosf per bearing) {f['naive_cycles']:g}, float with "
            f"precomputed trig {f['float_cycles']:g} cycles, same run"
        ),
    ),
    Figure(
        "speedup_vs_naive",
        "speed-up over the naive float kernel",
        "x",
        (">=", 20),
        "naive float, same run",
        derive=lambda f: f["naive_cycles"] / f["bearing_cycles"],
    ),
    Figure("max_err_deg", "max bearing error vs double", "deg", ("<=", 0.02), "float64 Eq. 3"),
    Figure("flash_bytes", "firmware flash", "bytes", ("<=", 8192), "ATmega2560: 262144"),
    Figure("ram_bytes", "firmware static RAM", "bytes", ("<=", 1024), "ATmega2560: 8192"),
    Figure(
        "adc_rate_share",
        "bearing rate with the ADC running, share of the ADC bound",
        "",
        (">=", 0.9),
        lambda f: f"achieved {f['achieved_hz']:g} Hz of {f['adc_bound_hz']:g} Hz bound",
        derive=lambda f: f["achieved_hz"] / f["adc_bound_hz"],
    ),
]

_PAPER = {"uncal": "paper 18.1 (training)", "eta": "paper 9.05 (training, GA)"}
_PAPER["etalambda"] = "paper 2.8 (training, GA)"


def _quality(f: dict) -> list[Figure]:
    out = []
    order = {"heldout": 0, "gap": 1, "between": 2}
    keys = [k for k in f if k.split("_")[0] in order]
    for key in sorted(keys, key=lambda k: (order[k.split("_")[0]], k)):
        part, _, fit = key.partition("_")
        where = {
            "heldout": "held-out cells RMS",
            "between": "between-angle RMS",
            "gap": "held-out minus training RMS",
        }
        mode = fit.split("_")[0]
        anchor = _PAPER.get(mode, "") if part == "heldout" else ""
        if part != "heldout" and mode == "uncal":
            anchor = ""
        out.append(Figure(key, f"{where[part]}, {fit.replace('_', ' ')}", "deg", None, anchor))
    return out


CALIBRATION = [
    Figure(
        "ga_s",
        "paper GA protocol (100 x 50 x 100, M = 400), theodolite",
        "s",
        ("<=", 1.0),
        lambda f: (
            f"DEAP, same operators, same run: {f['deap_s']:g} s"
            + (" (scaled to 100 repetitions)" if f.get("deap_scaled") else "")
        ),
    ),
    Figure("speedup", "GA speed-up over DEAP", "x", (">=", 30), "DEAP 1.4, same run"),
    Figure(
        "lsq_ms",
        "lsq, eta mode, same data",
        "ms",
        ("<=", 50),
        lambda f: f"GA {1e3 * f['ga_s']:.0f} ms, same run",
    ),
    Figure(
        "lsq_minus_ga_rms",
        "lsq RMS minus GA best RMS (training)",
        "deg",
        ("<=", 0.0),
        lambda f: f"GA best {f['ga_rms']:g} deg, same run",
        derive=lambda f: f["lsq_rms"] - f["ga_rms"],
    ),
]

CCPU = [
    Figure(
        "revs_per_fix_acquisition",
        "revolutions per fix, acquisition",
        "rev",
        ("<=", 3.0),
        "thesis machine about 4.5",
    ),
    Figure(
        "revs_per_fix_tracking",
        "revolutions per fix, tracking",
        "rev",
        ("<=", 1.2),
        "thesis about 4.5; physical limit 1.0",
    ),
    Figure(
        "quantisation_deg",
        "angle quantisation (simulated clock)",
        "deg",
        ("<=", 0.001),
        lambda f: (
            f"without interpolation {f['quantisation_deg_no_interpolation']:.4f} deg; "
            "thesis 360/10252 = 0.035 deg"
        ),
    ),
    Figure("quantisation_deg_hardware", "angle quantisation at 48 MHz, 10 rev/s", "deg"),
    Figure(
        "position_error_mm_1m",
        "position error at 1 m, noise-free",
        "mm",
        ("<=", 0.05),
        "the thesis's 0.035 deg step is 0.61 mm of arc at 1 m (computed, not measured)",
    ),
    Figure("position_error_mm_typical", "position error, typical noise, tetrahedron", "mm"),
    Figure("ccpu_error_mm_typical", "  of which CCPU (vs ideal Eq. 5.3)", "mm"),
    Figure("receiver_bias_mm_typical", "  receiver's Eq. 5.3 bias", "mm"),
    Figure("up5k_lc", "iCE40 UP5K logic cells", "LC", ("<=", 3500), "UP5K has 5280"),
    Figure("fmax_mhz", "Fmax, iCEBreaker build (nextpnr seed 1)", "MHz", None, "clock 48 MHz"),
    Figure(
        "fmax_worst_mhz",
        "Fmax, worst of nextpnr seeds 1-7 (make -C fpga timing-sweep)",
        "MHz",
        (">=", 53),
        lambda f: (
            f"worst seed {f.get('fmax_worst_seed', '?')}; by seed {f.get('fmax_by_seed_mhz')}"
        ),
    ),
    Figure("xc7_lut", "7-series LUTs (synth_xilinx)", "LUT"),
    Figure("xc7_ff", "7-series FFs (synth_xilinx)", "FF"),
    Figure(
        "wall_s_per_fix",
        "wall seconds per simulated tracking fix",
        "s",
        ("<=", 2.0),
        lambda f: f"simulator {f.get('simulator', 'icarus')}",
    ),
    Figure("wall_s_per_fix_acquisition", "  per acquisition fix (3 revolutions)", "s"),
    Figure(
        "wall_s_per_fix_icarus",
        "wall seconds per simulated tracking fix, Icarus",
        "s",
        ("<=", 2.0),
        "the simulator of record, for comparison",
    ),
    Figure("crc_errors", "CRC errors in the simulated runs", "", ("<=", 0)),
]

LASER = [
    Figure(
        "triangulation_fixes_per_s",
        "vectorised triangulation",
        "fixes/s",
        (">=", 1e6),
        "thesis refresh 0.8 fixes/s",
    ),
    Figure(
        "decode_x_line_rate_1mbaud",
        "frame decoding vs the 1 Mbaud line rate",
        "x",
        (">=", 10),
        "line rate = 1.0",
    ),
    Figure("pipeline_x_line_rate_1mbaud", "decode + angles + fix + NDJSON vs line rate", "x"),
    Figure(
        "track_latency_ms_median",
        "track latency, last byte -> NDJSON (median)",
        "ms",
        ("<=", 5),
        "thesis: one fix per 1.25 s",
    ),
    Figure("track_latency_ms_p95", "track latency, 95th percentile", "ms"),
    Figure(
        "mc_vs_analytic_max_rel",
        "Monte-Carlo vs analytic std, worst relative difference",
        "",
        ("<=", 0.05),
        "thesis Section 6.3: analytic only",
    ),
]

RIG = [
    Figure(
        "consecutive_tracking_fixes",
        "laser track --port vs the live rig: consecutive fixes, CCPU tracking",
        "fixes",
        (">=", 50),
        lambda f: f"{f['counts_per_rev']} counts/rev, noise {f['noise']}",
    ),
    Figure(
        "revs_per_fix_tracking_mean",
        "  revolutions per fix (simulated time), mean",
        "rev",
        ("<=", 1.2),
        "target 1.0-1.2; thesis about 4.5 per fix",
    ),
    Figure("revs_per_fix_tracking_max", "  revolutions per fix, max", "rev"),
    Figure("set_window_sent", "  SET_WINDOW commands sent by the host", ""),
    Figure("crc_errors", "  CRC errors", "", ("<=", 0)),
    Figure("sim_to_wall_ratio", "live rig: simulated s per wall s", ""),
    Figure("sim_revs_per_wall_s", "live rig: simulated revolutions per wall s", "rev/s"),
    Figure("sim_to_cpu_ratio", "live rig: simulated s per CPU s of the simulator", ""),
]


def figures_for(suite: str, values: dict) -> list[Figure]:
    table = {
        "firmware": FIRMWARE,
        "calibration": CALIBRATION,
        "ccpu": CCPU,
        "laser": LASER,
        "rig": RIG,
    }
    figs = list(table[suite])
    if suite == "calibration":
        figs += _quality(values)
    return figs
