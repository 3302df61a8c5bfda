"""The bearing half of the demo: the real firmware in simavr, talked to over a pty.

Everything goes through the committed parts: `VirtualBoard` (simulated robot and neighbour),
`MonaClient` (the serial protocol), `dataset.collect` (the plan, saved after every cell),
`calibration.fit` (the paper's GA and lsq), `evaluate`, `layout` and `plots`.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from theodolite import progress
from theodolite.bearing import correction as corr_mod
from theodolite.bearing import dataset as ds_mod
from theodolite.bearing import evaluate as ev_mod
from theodolite.bearing import model, plans
from theodolite.bearing.calibration import FitSettings, fit, fit_correction
from theodolite.bearing.client import MonaClient
from theodolite.bearing.kernel import quantize
from theodolite.bearing.layout import fmt_deg, relayout
from theodolite.bearing.plans import Plan
from theodolite.bearing.weights import FRONT_SENSORS, Weights, save_weights
from theodolite.dev import checkout
from theodolite.dev.demo.tables import write_table
from theodolite.errors import TheodoliteError

BUILD_TIMEOUT_S = 600
FITS = (("eta", "ga"), ("eta", "lsq"), ("eta-lambda", "ga"), ("eta-lambda", "lsq"))
PAPER_COLUMNS = (0.0, 15.0, 30.0, -15.0, -30.0)  # the column order of Tables 4, 6 and 10
PAPER_RMS = {"uncalibrated": 18.1, "eta": 9.05, "eta-lambda": 2.8}  # Section 6.2 fitness


class DemoError(TheodoliteError):
    """A demo step could not produce its result."""


@dataclass
class BearingConfig:
    robot_seed: int = 1
    heterogeneity: float = 1.0
    noise_mv: float = 4.0  # the scene model's noise floor, on every simulated conversion
    sets: int = 8  # READ_RAW sets per calibration sample
    plan: Plan = field(
        default_factory=lambda: Plan(
            "paper",
            (-30.0, -15.0, 0.0, 15.0, 30.0),
            tuple(float(d) for d in range(5, 21)),
            5,
            "the paper's M = 400: 5 angles x 16 distances 5-20 cm x 5 repeats",
        )
    )
    heldout: Plan = field(
        default_factory=lambda: Plan(
            "held-out",
            (-30.0, -15.0, 0.0, 15.0, 30.0),
            tuple(d + 0.5 for d in range(5, 20)),
            2,
            "the paper's 5 angles x 15 distances between the trained ones (5.5-19.5 cm) x 2",
        )
    )
    # the range model and correction: trained on plan range, judged between its cells
    range_plan: Plan = field(default_factory=lambda: plans.get_plan("range"))
    range_heldout: Plan = field(default_factory=lambda: plans.get_plan("range-between"))
    ga_repeats: int = 100  # Table 2 and Section 6.2
    ga_generations: int = 50
    ga_population: int = 100
    lsq_starts: int = 16
    seed: int = 0


def label(mode: str, optimizer: str) -> str:
    return f"{mode} {optimizer}"


def build_firmware() -> str:
    """make -C firmware-avr all sim: the ELF and the simavr harness."""
    firmware = checkout.find("the demo").firmware_dir
    cmd = ["make", "--no-print-directory", "-C", str(firmware), "all", "sim"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise DemoError(f"{' '.join(cmd)} took over {BUILD_TIMEOUT_S} s") from None
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
        raise DemoError(f"firmware build failed: {' | '.join(tail)}")
    size = [ln for ln in proc.stdout.splitlines() if "Program:" in ln or "Data:" in ln]
    return "; ".join(" ".join(s.split()) for s in size) or "up to date"


class BoardSession:
    """The virtual board and a client on its pty, for the length of the bearing steps."""

    def __init__(self, cfg: BearingConfig, out: Path, log):
        from theodolite.dev.board import VirtualBoard

        self.cfg, self.out, self.log = cfg, out, log
        eeprom = out / "eeprom.bin"
        eeprom.unlink(missing_ok=True)  # a fresh robot: no weights until the demo uploads
        self.board = VirtualBoard(
            robot_seed=cfg.robot_seed, heterogeneity=cfg.heterogeneity, eeprom=eeprom
        )
        self.client: MonaClient | None = None

    def start(self) -> str:
        self.board.start()
        self.board.set_noise(self.cfg.robot_seed, self.cfg.noise_mv)
        self.client = MonaClient.open(self.board.port)
        ping = self.client.handshake()
        info = self.client.info()
        return (
            f"port {self.board.port}, firmware {ping.firmware_version}, protocol "
            f"{ping.protocol_version}, weights {info.weight_status}; robot seed "
            f"{self.cfg.robot_seed}, heterogeneity {self.cfg.heterogeneity:g}, "
            f"noise {self.cfg.noise_mv:g} mV"
        )

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        self.board.__exit__(None, None, None)

    def place(self, angle: float, distance: float) -> None:
        self.board.set_neighbour(angle, distance)
        self.client.read_raw(self.cfg.sets)  # may hold samples taken before the move

    # -- step 2 ----------------------------------------------------------------------------

    def collect(self, plan: Plan | None = None, name: str = "paper") -> ds_mod.Dataset:
        plan = plan or self.cfg.plan
        path = self.out / f"dataset_{name}.csv"
        path.unlink(missing_ok=True)  # the demo measures afresh (collect would resume)
        comments = (
            f"theodolite demo: virtual board robot_seed={self.cfg.robot_seed} heterogeneity="
            f"{self.cfg.heterogeneity:g} noise_mv={self.cfg.noise_mv:g} plan={plan.name}"
            f" sets={self.cfg.sets}",
        )
        return ds_mod.collect(
            plan,
            path,
            self.place,
            lambda: self.client.read_raw(self.cfg.sets),
            progress.bar(f"  collect {name}"),
            comments,
        )

    # -- step 4 ----------------------------------------------------------------------------

    def upload_reset_verify(self, weights: Weights) -> dict:
        slot, seq = self.client.upload(weights)
        self.board.reset()
        self.client.handshake()
        info = self.client.info()
        back = self.client.get_weights()
        persisted = back == quantize(weights) and (info.weight_status, info.weight_seq) == (
            slot,
            seq,
        )
        if not persisted:
            raise DemoError(
                f"after reset the board reports {info.weight_status} sequence {info.weight_seq}"
                f" and weights {back}; uploaded {slot} sequence {seq}"
            )
        eeprom = self.board.eeprom
        return {"slot": slot, "seq": seq, "eeprom_file": str(eeprom), "persisted": True}

    # -- step 5 ----------------------------------------------------------------------------

    def measure_heldout(self, weights: Weights, what: str) -> tuple[ev_mod.Evaluation, dict]:
        """Upload `weights`, then GET_BEARING at every held-out point (fresh set each)."""
        self.client.upload(weights)
        plan = self.cfg.heldout
        angles, dists, est, valid, intens = [], [], [], [], []
        bar = progress.bar(f"  on-board {what}")
        cells = [(a, d) for a in plan.angles_deg for d in plan.distances_cm]
        for k, (a, d) in enumerate(cells):
            self.place(a, d)
            for _ in range(plan.repeats):
                self.client.read_raw(1)  # wait for a set measured after the last bearing
                b = self.client.get_bearing()
                angles.append(a)
                dists.append(d)
                est.append(b.deg)
                valid.append(b.valid)
                intens.append(b.s)
            if bar:
                bar(k + 1, len(cells))
        angle_deg, est_deg = np.array(angles), np.array(est)
        intensities = np.array(intens, dtype=np.int64)
        host_est, _ = ev_mod.estimate(intensities, quantize(weights), ev_mod.resolve_engine("auto"))
        agree = float(np.max(np.abs(model.wrap_deg(host_est - est_deg))))
        ev = ev_mod.Evaluation(
            "board",
            angle_deg,
            np.array(dists),
            model.wrap_deg(angle_deg - est_deg),
            np.array(valid),
        )
        return ev, {"host_vs_board_max_deg": agree, "bearings": int(angle_deg.size)}

    # -- step 7: range and corrected bearing --------------------------------------------

    def measure_corrected(
        self, weights: Weights, corr: corr_mod.Correction, plan: Plan, what: str
    ) -> tuple[ev_mod.Evaluation, ev_mod.Evaluation, dict]:
        """GET_BEARING at every point of `plan` with weights and correction on the board:
        (Eq. 3 from the same intensities on the host, the board's corrected bearing and
        range, agreement of host and board)."""
        angles, dists, est, valid, intens, sat, rng, rst = [], [], [], [], [], [], [], []
        bar = progress.bar(f"  on-board {what}")
        cells = [(a, d) for a in plan.angles_deg for d in plan.distances_cm]
        for k, (a, d) in enumerate(cells):
            self.place(a, d)
            for _ in range(plan.repeats):
                self.client.read_raw(1)
                b = self.client.get_bearing()
                angles.append(a)
                dists.append(d)
                est.append(b.deg)
                valid.append(b.valid)
                intens.append(b.s)
                sat.append(b.saturated)
                rng.append(b.range_01mm)
                rst.append(corr_mod.RANGE_STATUS[b.range_status])
            if bar:
                bar(k + 1, len(cells))
        angle_deg, dist = np.array(angles), np.array(dists)
        s = np.array(intens, dtype=np.int64)
        host = corr_mod.range_batch(s, np.array(sat), weights, corr)
        board = (np.array(est), np.array(rng), np.array(rst))
        host_deg = host.angle.astype(np.float64) * 360.0 / 65536.0
        agree = {
            "host_vs_board_max_deg": float(np.max(np.abs(model.wrap_deg(host_deg - board[0])))),
            "range_host_vs_board_max_01mm": int(np.max(np.abs(host.range_01mm - board[1]))),
            "range_status_agree": bool((host.status == board[2]).all()),
            "bearings": int(angle_deg.size),
        }
        stored = quantize(weights)
        plain = ev_mod.evaluate(
            ds_mod.Dataset(angle_deg, dist, np.zeros(dist.size, int), s), stored
        )
        corrected = ev_mod.Evaluation(
            "board",
            angle_deg,
            dist,
            model.wrap_deg(angle_deg - board[0]),
            np.array(valid),
            {
                "range_cm": board[1] / 100.0,
                "range_status": board[2],
                # the status without the refused sectors (they depend on the host's tables only)
                "range_status_unrefused": corr_mod.range_batch(
                    s, np.array(sat), weights, corr.without_refusal()
                ).status,
            },
        )
        return plain, corrected, agree

    def range_step(self, log) -> dict:
        """Collect plan range, fit eta-lambda (lsq) and the correction on it, upload both,
        then read range and corrected bearing on board at the paper's held-out points and
        on plan range-between."""
        cfg = self.cfg
        data = self.collect(cfg.range_plan, "range")
        weights = fit(data, FitSettings(mode="eta-lambda", optimizer="lsq", seed=cfg.seed)).weights
        corr = fit_correction(data, weights)
        save_weights(
            self.out / "weights_range.json",
            weights,
            mode="eta-lambda",
            optimizer="lsq",
            seed=cfg.seed,
            dataset_sha256=data.sha256,
            scored_with="kernel",
            correction=corr.to_document(),
        )
        self.client.upload(weights)
        slot, seq = self.client.set_correction(corr)
        log(
            f"  eta-lambda lsq + correction on plan {cfg.range_plan.name} (M = {data.size}) in "
            f"EEPROM: correction slot {slot.split('_')[1]}, sequence {seq}"
        )
        out = {"weights": weights, "correction": corr}
        out["paper"] = self.measure_corrected(weights, corr, cfg.heldout, "corrected (paper)")
        out["between"] = self.measure_corrected(
            weights, corr, cfg.range_heldout, "corrected (between)"
        )
        plain, corrected, agree = out["between"]
        st = corrected.range_stats()
        rel = "-" if st["range_rel_rms"] is None else f"{st['range_rel_rms']:.1%}"
        log(
            f"  {cfg.range_heldout.name}: eta-lambda {plain.rms:.3f} deg, corrected "
            f"{corrected.rms:.3f} deg (ratio {corrected.rms / plain.rms:.3f}); range relative "
            f"RMS {rel} on unflagged readings ({st['range_refused_share']:.0%} refused as "
            f"unresolved); host = board within {agree['host_vs_board_max_deg']:.4f} deg, "
            f"{agree['range_host_vs_board_max_01mm']} x 0.1 mm"
        )
        return out


# -- step 3 (no board needed) ----------------------------------------------------------------


def calibrate(cfg: BearingConfig, data: ds_mod.Dataset, out: Path, log) -> dict:
    """The four fits; returns {label: {"weights", "ga", "seconds", "train_rms", ...}}."""
    before = ev_mod.evaluate(data)
    fits: dict = {}
    for mode, optimizer in FITS:
        name = label(mode, optimizer)
        settings = FitSettings(
            mode=mode,
            optimizer=optimizer,
            seed=cfg.seed,
            repeats=cfg.ga_repeats,
            generations=cfg.ga_generations,
            population=cfg.ga_population,
            starts=cfg.lsq_starts,
        )
        result = fit(data, settings, progress.bar(f"  {name}") if optimizer == "ga" else None)
        weights = result.weights
        after = ev_mod.evaluate(data, weights)
        save_weights(
            out / f"weights_{mode.replace('-', '_')}_{optimizer}.json",
            weights,
            mode=mode,
            optimizer=optimizer,
            seed=cfg.seed,
            dataset_sha256=data.sha256,
            fitness={"J_deg2": after.j, "rms_deg": after.rms, "holdout_rms_deg": None},
            scored_with=after.engine,
        )
        fits[name] = {
            "mode": mode,
            "optimizer": optimizer,
            "weights": weights,
            "ga": result.ga,
            "seconds": result.seconds,
            "train_rms": after.rms,
        }
        rms = f"{before.rms:6.2f} -> {after.rms:6.2f}"
        log(f"  {name:16} training RMS {rms} deg in {result.seconds:.2f} s")
    rows = [["uncalibrated (Eq. 1)", "", f"{before.rms:.3f}", "", f"{PAPER_RMS['uncalibrated']}"]]
    data_json = {"M": data.size, "engine": before.engine, "uncalibrated_rms_deg": before.rms}
    for name, f in fits.items():
        settings = (
            f"{cfg.ga_repeats} rep x {cfg.ga_generations} gen x pop {cfg.ga_population}"
            if f["optimizer"] == "ga"
            else f"linear start + least squares, {cfg.lsq_starts} starts"
        )
        rows.append(
            [name, settings, f"{f['train_rms']:.3f}", f"{f['seconds']:.2f}", PAPER_RMS[f["mode"]]]
        )
        data_json[name] = {"train_rms_deg": f["train_rms"], "seconds": f["seconds"]}
    text = write_table(
        out,
        "calibration",
        f"Calibration on the collected M = {data.size} (training RMS, firmware kernel)",
        ["weights", "optimiser", "training RMS (deg)", "time (s)", "paper RMS (deg)"],
        rows,
        data_json,
    )
    log(text)
    fits["_uncalibrated_train_rms"] = before.rms
    return fits


def choose(fits: dict) -> str:
    """The fit to keep on the robot: the lowest training RMS (held-out data stays unseen)."""
    names = [n for n in fits if not n.startswith("_")]
    return min(names, key=lambda n: fits[n]["train_rms"])


def heldout_tables(cfg: BearingConfig, results: dict, fits: dict, out: Path) -> str:
    """Tables 4, 6, 10 (per-angle mean error) from on-board bearings, and Table 9."""
    header = ["weights (on board)", *[f"{a:g} deg" for a in PAPER_COLUMNS]]
    header += ["held-out RMS", "training RMS", "M", "host = board"]
    rows, data = [], {}
    for name, (ev, extra) in results.items():
        by = ev.mean_error_by_angle()
        train = (
            fits["_uncalibrated_train_rms"] if name == "uncalibrated" else fits[name]["train_rms"]
        )
        rows.append(
            [
                name,
                *[f"{by[a]:+.3f}" if a in by else "" for a in PAPER_COLUMNS],
                f"{ev.rms:.3f}",
                f"{train:.3f}",
                str(ev.m),
                f"{extra['host_vs_board_max_deg']:.4f}",
            ]
        )
        data[name] = {**ev.to_json(), "train_rms_deg": train, **extra}
    text = write_table(
        out,
        "tables_4_6_10",
        "Average bearing error per angle on the held-out plan, measured on board (deg; the "
        f"form of the paper's Tables 4, 6, 10); {cfg.heldout.description}; last column: "
        "largest |host kernel - board| bearing on the same intensities",
        header,
        rows,
        data,
    )
    lrows, ldata = [], {}
    for name in (n for n in fits if not n.startswith("_") and fits[n]["mode"] == "eta-lambda"):
        for m in relayout(fits[name]["weights"], FRONT_SENSORS):
            psi, new, alpha = fmt_deg(m.psi_deg), fmt_deg(m.psi_new_deg), fmt_deg(m.alpha_deg)
            lrows.append([name, f"IR{m.sensor + 1}", psi, f"{m.lam:.4f}", new, alpha])
            ldata.setdefault(name, []).append(
                {
                    "sensor": f"IR{m.sensor + 1}",
                    "psi_deg": m.psi_deg,
                    "lambda": m.lam,
                    "psi_new_deg": m.psi_new_deg,
                    "alpha_deg": m.alpha_deg,
                }
            )
    text += "\n" + write_table(
        out,
        "table_9",
        "Sensor re-layout implied by the lambda weights (Eq. 6-7, the form of Table 9)",
        ["weights", "sensor", "psi (deg)", "lambda", "psi_new (deg)", "alpha (deg)"],
        lrows,
        ldata,
    )
    return text


def range_tables(cfg: BearingConfig, ranged: dict, out: Path) -> tuple[str, dict]:
    """The corrected rows of Tables 4, 6, 10 and the range table per distance."""
    header = ["on board", *[f"{a:g} deg" for a in PAPER_COLUMNS], "held-out RMS", "M"]
    rows, data = [], {}
    plain, corrected, agree = ranged["paper"]
    for name, ev in (("eta-lambda lsq (plan range)", plain), ("corrected (plan range)", corrected)):
        by = ev.mean_error_by_angle()
        rows.append(
            [
                name,
                *[f"{by[a]:+.3f}" if a in by else "" for a in PAPER_COLUMNS],
                f"{ev.rms:.3f}",
                str(ev.m),
            ]
        )
        data[name] = ev.to_json()
    data["agreement"] = agree
    text = write_table(
        out,
        "tables_4_6_10_corrected",
        "Average bearing error per angle on the paper's held-out plan with the range-aware "
        "correction (deg; Tables 4, 6, 10 form); weights and correction fitted on plan range",
        header,
        rows,
        data,
    )
    plain_b, corr_b, agree_b = ranged["between"]
    rrows, rdata = [], {}
    for d, st in corr_b.range_by_distance().items():
        at = corr_b.distance_cm == d
        rrows.append(
            [
                f"{d:g}",
                "-" if st["range_rel_rms"] is None else f"{st['range_rel_rms']:.1%}",
                "-" if st["range_rms_cm"] is None else f"{st['range_rms_cm']:.3f}",
                f"{st['range_flagged_share']:.0%}",
                f"{np.sqrt(np.mean(plain_b.errors[at] ** 2)):.3f}",
                f"{np.sqrt(np.mean(corr_b.errors[at] ** 2)):.3f}",
            ]
        )
        rdata[f"{d:g}"] = st
    total = corr_b.range_stats()
    rdata["all"] = {
        **total,
        "eta_lambda_rms_deg": plain_b.rms,
        "corrected_rms_deg": corr_b.rms,
        "ratio": corr_b.rms / plain_b.rms,
        **agree_b,
    }
    text += "\n" + write_table(
        out,
        "range_by_distance",
        f"Range and bearing on board per distance, plan {cfg.range_heldout.name} "
        "(angles and distances between the trained ones): range error over the unflagged "
        "readings, flagged = saturated window (nearer than), beyond the table, or in a sector "
        "calibration marked unresolved (no range)",
        [
            "distance (cm)",
            "range rel RMS",
            "range RMS (cm)",
            "flagged",
            "eta-lambda RMS (deg)",
            "corrected RMS (deg)",
        ],
        rrows,
        rdata,
    )
    headline = {
        "corrected_heldout_rms_deg": corr_b.rms,
        "eta_lambda_heldout_rms_deg": plain_b.rms,
        "corrected_ratio": corr_b.rms / plain_b.rms,
        "range_rel_rms": total["range_rel_rms"],
        "range_flagged_share": total["range_flagged_share"],
    }
    return text, headline


def range_plots(ranged: dict, out: Path) -> list[Path]:
    from theodolite.bearing import plots as bplots

    plain, corrected, _ = ranged["between"]
    return [
        bplots.error_vs_distance(
            plain,
            "on board, plan range-between: eta-lambda",
            out / "error_vs_distance_range_eta_lambda.png",
        ),
        bplots.error_vs_distance(
            corrected,
            "on board, plan range-between: corrected",
            out / "error_vs_distance_corrected.png",
        ),
        bplots.range_error_vs_distance(
            corrected,
            "on board, plan range-between: range error",
            out / "range_error_vs_distance.png",
        ),
    ]


def plots(results: dict, fits: dict, out: Path) -> list[Path]:
    from theodolite.bearing import plots as bplots

    paths = []
    for name, (ev, _) in results.items():
        tag = name.replace(" ", "_").replace("-", "_")
        paths.append(
            bplots.error_vs_distance(
                ev,
                f"on board, held-out plan: {name} (Figs. 7, 12, 17)",
                out / f"error_vs_distance_{tag}.png",
            )
        )
        paths.append(
            bplots.error_spread(
                ev,
                f"on board, held-out plan: {name} (Figs. 8, 13, 18)",
                out / f"error_spread_{tag}.png",
            )
        )
    for name, f in fits.items():
        if name.startswith("_") or f["ga"] is None:
            continue
        tag = f["mode"].replace("-", "_")
        paths.append(
            bplots.fitness_history(
                f["ga"].history,
                f"GA fitness, {f['mode']} (Figs. 10, 15)",
                out / f"fitness_{tag}.png",
            )
        )
        sensors = [f"IR{i + 1}" for i in FRONT_SENSORS]
        names = [f"eta{k + 1}\n{ir}" for k, ir in enumerate(sensors)]
        if f["mode"] != "eta":
            names += [f"lambda{k + 1}\n{ir}" for k, ir in enumerate(sensors)]
        paths.append(
            bplots.weight_distributions(
                f["ga"].rep_params,
                names,
                f"GA weights over {len(f['ga'].rep_params)} repetitions (Figs. 9, 14)",
                out / f"weights_{tag}.png",
            )
        )
    return paths
