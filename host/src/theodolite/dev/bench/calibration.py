"""`theodolite bench calibration`: the calibration figures (docs/bearing-calibration.md).

1. The paper protocol (100 repetitions x 50 generations x population 100, M = 400, eta
   mode) with theodolite's vectorised GA (fast search objective, one and two threads) and
   with DEAP running the same operators in this process, on whichever objective is quicker
   for its one individual per call; and the SIMD level numpy found.
2. lsq on the same data: time, and RMS against the GA's best.
3. Quality on several strongly heterogeneous simulated robots: held-out RMS uncalibrated /
   eta / eta-lambda per optimiser and the train-vs-held-out gap.
4. The range model and range-aware correction (dev/bench/range_correction.py), on robots
   1..N (--robots): beside the board's range, a richer model in float on the host
   (range_candidate.py) and the bound, an estimator that knows each robot's own scene
   model (range_bound.py).
The last line is machine-readable: key=value pairs separated by spaces.
"""

from __future__ import annotations

import random
import sys
import time
from dataclasses import dataclass

import numpy as np

from theodolite import progress
from theodolite.bearing import dataset as ds_mod
from theodolite.bearing import evaluate as ev_mod
from theodolite.bearing import ga, model, optimize, plans
from theodolite.bearing.calibration import FitSettings, fit
from theodolite.bearing.scene import Robot
from theodolite.bearing.search_objective import SearchObjective
from theodolite.dev.bench import range_correction
from theodolite.errors import TheodoliteError

PAPER_ROBOT_SEED = 1
LSQ_TIMING_RUNS = 20
QUALITY_HETEROGENEITY = 1.5  # "strong": half again the typical spread
HOLDOUT_FRACTION = 0.25
READ_RAW_SETS = 8
GA_TARGET_S, SPEEDUP_TARGET, LSQ_TARGET_MS = 1.0, 30.0, 50.0
PER_CALL_ROUNDS, PER_CALL_CALLS = 5, 200  # to pick the objective DEAP is quicker with
# numpy SIMD levels, best first; numpy vectorises arctan2 (SVML) from AVX512_SKX on
SIMD_LEVELS = ("AVX512_SPR", "AVX512_ICL", "AVX512_SKX", "AVX512F", "AVX2", "AVX", "SSE42")
SVML_LEVEL = "AVX512_SKX"


@dataclass(frozen=True)
class CalibrationBench:
    robots: int = 5  # simulated robots for the quality table
    deap_repeats: int = 100  # DEAP repetitions run (fewer: its time is scaled to 100)
    seed: int = 0  # of every optimiser
    engine: str = "auto"  # scoring engine


def paper_data(robot_seed: int, heterogeneity: float = 1.0, plan: str = "paper") -> ds_mod.Dataset:
    rng = np.random.default_rng([0x4E4F4953, robot_seed, len(plan)])  # one stream per plan
    robot = Robot.from_seed(robot_seed, heterogeneity)
    return ds_mod.simulate(robot, plans.get_plan(plan), READ_RAW_SETS, rng=rng)


def between_data(robot_seed: int, heterogeneity: float) -> ds_mod.Dataset:
    """The dense plan's angles inside [-30, 30] deg that the paper plan does not measure."""
    dense = paper_data(robot_seed, heterogeneity, "dense")
    paper_angles = plans.get_plan("paper").angles_deg
    keep = (np.abs(dense.angle_deg) <= 30) & ~np.isin(dense.angle_deg, paper_angles)
    return dense.subset(keep)


# -- DEAP with the same operators ------------------------------------------------------------


def deap_ga(objective, n_params: int, config: ga.GAConfig, repetitions: int, seed: int, progress):
    """The paper's GA written the usual DEAP way: one individual per objective call."""
    from deap import base, creator, tools

    if not hasattr(creator, "TheodoliteFitness"):
        creator.create("TheodoliteFitness", base.Fitness, weights=(1.0,))  # maximise 1/J
        creator.create("TheodoliteIndividual", list, fitness=creator.TheodoliteFitness)
    length = n_params * config.bits
    rnd = random.Random(seed)

    def evaluate(ind):
        j = float(objective(ga.decode(np.asarray(ind, dtype=np.uint8), config)[None, :])[0])
        ind.j = j
        return (float(ga.selection_weight(np.array(j))),)

    def mutate_one_bit_per_gene(ind):
        for k in range(n_params):
            ind[k * config.bits + rnd.randrange(config.bits)] ^= 1
        return (ind,)

    def one_point(a, b):  # tools.cxOnePoint with our Random instance
        cut = rnd.randint(1, length - 1)
        a[cut:], b[cut:] = b[cut:], a[cut:]
        return a, b

    toolbox = base.Toolbox()
    toolbox.register(
        "individual", lambda: creator.TheodoliteIndividual(rnd.randint(0, 1) for _ in range(length))
    )
    toolbox.register("evaluate", evaluate)
    toolbox.register("mate", one_point)
    toolbox.register("mutate", mutate_one_bit_per_gene)
    random.seed(seed)  # tools.selRoulette draws from the module-level random
    toolbox.register("select", tools.selRoulette)
    best = []
    for rep in range(repetitions):
        pop = [toolbox.individual() for _ in range(config.population)]
        for ind in pop:
            ind.fitness.values = toolbox.evaluate(ind)
        for _gen in range(config.generations):
            elite = toolbox.clone(tools.selBest(pop, 1)[0])
            offspring = [toolbox.clone(ind) for ind in toolbox.select(pop, len(pop))]
            for a, b in zip(offspring[0::2], offspring[1::2], strict=True):
                if rnd.random() < config.crossover_rate:
                    toolbox.mate(a, b)
                    del a.fitness.values, b.fitness.values
            for ind in offspring:
                if rnd.random() < config.mutation_rate:
                    toolbox.mutate(ind)
                    del ind.fitness.values
            if config.elite:
                offspring[0] = elite
            for ind in offspring:
                if not ind.fitness.valid:
                    ind.fitness.values = toolbox.evaluate(ind)
            pop = offspring
        best.append(min(ind.j for ind in pop))
        if progress:
            progress(rep + 1, repetitions)
    return min(best)


# -- the benchmark ---------------------------------------------------------------------------


def simd_level() -> tuple[str, bool]:
    """The best SIMD level numpy found on this CPU, and whether its arctan2 is vectorised."""
    from numpy._core._multiarray_umath import __cpu_features__ as found  # np.show_runtime's

    level = next((name for name in SIMD_LEVELS if found.get(name)), "baseline")
    return level, bool(found.get(SVML_LEVEL))


def _per_call_us(objective, params: np.ndarray) -> float:
    """Best time of one single-individual call, as DEAP makes them."""
    rounds = []
    for _ in range(PER_CALL_ROUNDS):
        start = time.perf_counter()
        for _ in range(PER_CALL_CALLS):
            objective(params)
        rounds.append((time.perf_counter() - start) / PER_CALL_CALLS)
    return min(rounds) * 1e6


def _time_ga(objective, runs: int = 3) -> tuple[float, float, ga.GAResult]:
    """Min and median wall time of the full paper protocol over `runs` runs."""
    ga.run(objective, 5, ga.GAConfig(generations=1, repetitions=2))  # load BLAS, warm caches
    times, result = [], None
    for _ in range(runs):
        start = time.perf_counter()
        result = ga.run(objective, 5, ga.GAConfig(), seed=0)
        times.append(time.perf_counter() - start)
    return min(times), float(np.median(times)), result


def _time_lsq(data) -> tuple[float, float, optimize.FitResult]:
    times, fit = [], None
    for _ in range(LSQ_TIMING_RUNS):
        start = time.perf_counter()
        fit = optimize.fit_lsq(data.angle_deg, data.intensities, "eta")
        times.append(time.perf_counter() - start)
    return min(times), float(np.median(times)), fit


def _quality(robots: int, seed: int, engine: str) -> tuple[list[dict], str]:
    rows = []
    bar = progress.bar("quality")
    total = robots * 6
    done = 0
    for r in range(robots):
        robot_seed = 100 + r
        data = paper_data(robot_seed, QUALITY_HETEROGENEITY)
        mask = ds_mod.holdout_mask(data, HOLDOUT_FRACTION, seed + robot_seed)
        train, held = data.subset(~mask), data.subset(mask)
        between = between_data(robot_seed, QUALITY_HETEROGENEITY)
        row = {
            "robot": robot_seed,
            "uncal_train": ev_mod.evaluate(train, None, engine).rms,
            "uncal_held": ev_mod.evaluate(held, None, engine).rms,
            "uncal_between": ev_mod.evaluate(between, None, engine).rms,
        }
        for mode in ("eta", "eta-lambda"):
            for optimizer in ("ga", "lsq", "de"):
                result = fit(train, FitSettings(mode=mode, optimizer=optimizer, seed=seed))
                weights, seconds = result.weights, result.seconds
                key = f"{mode.replace('-', '')}_{optimizer}"
                row[f"{key}_train"] = ev_mod.evaluate(train, weights, engine).rms
                row[f"{key}_held"] = ev_mod.evaluate(held, weights, engine).rms
                row[f"{key}_between"] = ev_mod.evaluate(between, weights, engine).rms
                row[f"{key}_s"] = seconds
                done += 1
                if bar:
                    bar(done, total)
        rows.append(row)
    return rows, engine


QUALITY_KEYS = [f"{m}_{o}" for m in ("eta", "etalambda") for o in ("ga", "lsq", "de")]


def _per_robot(rows: list[dict], mean: dict, part: str, title: str) -> list[str]:
    head = f"{'robot':>5}  {'uncal':>6}  " + "  ".join(f"{k:>13}" for k in QUALITY_KEYS)
    lines = [title, head, "-" * len(head)]
    for row in [*rows, {**mean, "robot": "mean"}]:
        cells = "  ".join(f"{row[f'{k}_{part}']:13.3f}" for k in QUALITY_KEYS)
        lines.append(f"{row['robot']:>5}  {row[f'uncal_{part}']:6.3f}  {cells}")
    return lines + [""]


def _fmt_quality(rows: list[dict]) -> tuple[str, dict]:
    mean = {k: float(np.mean([row[k] for row in rows])) for k in rows[0] if k != "robot"}
    lines = _per_robot(rows, mean, "train", "training RMS (deg):")
    lines += _per_robot(rows, mean, "held", "held-out RMS (deg), whole (angle, distance) cells:")
    lines += _per_robot(rows, mean, "between", "RMS (deg) at angles between the trained ones:")
    lines.append("mean over robots (deg):   train  held-out   between  gap held  gap between")
    for k in ["uncal", *QUALITY_KEYS]:
        t, h, b = mean[f"{k}_train"], mean[f"{k}_held"], mean[f"{k}_between"]
        lines.append(f"{k:22}{t:8.3f}{h:10.3f}{b:10.3f}{h - t:10.3f}{b - t:13.3f}")
    return "\n".join(lines), mean


def run(args: CalibrationBench) -> int:
    if args.robots < 1 or not 1 <= args.deap_repeats <= 100:
        raise TheodoliteError("--robots must be >= 1 and --deap-repeats 1..100")
    try:
        import deap  # noqa: F401
    except ImportError:
        raise TheodoliteError(
            "DEAP is missing: make deps installs the dev extra (deap==1.4.4)"
        ) from None
    engine = ev_mod.resolve_engine(args.engine)
    data = paper_data(PAPER_ROBOT_SEED)
    exact = model.Objective(data.angle_deg, data.intensities, "eta")
    search = SearchObjective(data.angle_deg, data.intensities, "eta")  # as calibrate runs it
    single = SearchObjective(data.angle_deg, data.intensities, "eta", threads=1)
    level, svml = simd_level()
    print(f"paper protocol: robot {PAPER_ROBOT_SEED}, M = {data.size}, eta mode, Table 2 GA")
    print(
        f"numpy {np.__version__} SIMD: {level} "
        + ("(arctan2 vectorised, SVML)" if svml else f"(no {SVML_LEVEL}: arctan2 is scalar)")
    )
    ga_min, ga_med, ga_result = _time_ga(search)
    ga1_min, ga1_med, _ = _time_ga(single)
    one = np.ones((1, 5))
    exact_us, search_us = _per_call_us(exact, one), _per_call_us(single, one)
    deap_objective = exact if exact_us <= search_us else single
    deap_start = time.perf_counter()
    deap_j = deap_ga(
        deap_objective, 5, ga.GAConfig(), args.deap_repeats, args.seed, progress.bar("deap")
    )
    deap_s = (time.perf_counter() - deap_start) * 100 / args.deap_repeats
    scaled = args.deap_repeats != 100
    lsq_min, lsq_med, lsq_fit = _time_lsq(data)
    exact64 = model.Objective(data.angle_deg, data.intensities, "eta", dtype=np.float64)
    ga_rms = float(np.sqrt(exact64(ga_result.best_params)[0]))  # the search's J is float32
    lsq_rms = np.sqrt(lsq_fit.j)
    speedup, speedup1 = deap_s / ga_min, deap_s / ga1_min
    threads = f"{search.threads} thread{'s' if search.threads > 1 else ''}"
    note = f" (ran {args.deap_repeats}, scaled to 100)" if scaled else ""
    print(f"{'':28}{'time':>12}{'target':>12}{'best RMS (deg)':>16}")
    target = f"<= {GA_TARGET_S:g} s"
    print(f"{f'GA, {threads} (min of 3)':28}{ga_min:11.3f}s{target:>12}{ga_rms:16.4f}")
    print(f"{'  median':28}{ga_med:11.3f}s")
    print(f"{'GA, 1 thread (min of 3)':28}{ga1_min:11.3f}s")
    print(f"{'  median':28}{ga1_med:11.3f}s")
    print(f"{'DEAP, same operators':28}{deap_s:11.3f}s{'':12}{np.sqrt(deap_j):16.4f}{note}")
    print(f"{f'speed-up, {threads}':28}{speedup:11.1f}x{f'>= {SPEEDUP_TARGET:g}x':>12}")
    print(f"{'speed-up, 1 thread':28}{speedup1:11.1f}x")
    print(
        f"DEAP calls the {'arctan2' if deap_objective is exact else 'fast'} objective, the "
        f"quicker for one individual: {exact_us:.1f} us (arctan2) vs {search_us:.1f} us (fast)"
    )
    print(f"{'lsq eta (min of 20)':28}{lsq_min * 1e3:10.2f}ms{'<= 50 ms':>12}{lsq_rms:16.4f}")
    print(f"{'lsq eta (median)':28}{lsq_med * 1e3:10.2f}ms")
    print(f"lsq RMS - GA best RMS: {lsq_rms - ga_rms:+.4f} deg (float model, training data)\n")
    rows, _ = _quality(args.robots, args.seed, engine)
    table, mean = _fmt_quality(rows)
    print(
        f"quality: {args.robots} robots at heterogeneity {QUALITY_HETEROGENEITY}, paper plan, "
        f"{HOLDOUT_FRACTION:.0%} of cells held out, scored with {engine}"
    )
    print(table)
    fields = {
        "ga_s": f"{ga_min:.3f}",
        "ga_median_s": f"{ga_med:.3f}",
        "ga_threads": search.threads,
        "ga1_s": f"{ga1_min:.3f}",
        "ga1_median_s": f"{ga1_med:.3f}",
        "speedup1": f"{speedup1:.1f}",
        "simd": level,
        "deap_s": f"{deap_s:.3f}",
        "deap_scaled": int(scaled),
        "speedup": f"{speedup:.1f}",
        "lsq_ms": f"{lsq_min * 1e3:.2f}",
        "lsq_median_ms": f"{lsq_med * 1e3:.2f}",
        "ga_rms": f"{ga_rms:.4f}",
        "lsq_rms": f"{lsq_rms:.4f}",
        "robots": args.robots,
        "engine": engine,
        "heldout_uncal": f"{mean['uncal_held']:.3f}",
    }
    fields["between_uncal"] = f"{mean['uncal_between']:.3f}"
    for k in QUALITY_KEYS:
        fields[f"heldout_{k}"] = f"{mean[k + '_held']:.3f}"
        fields[f"between_{k}"] = f"{mean[k + '_between']:.3f}"
        fields[f"gap_{k}"] = f"{mean[k + '_held'] - mean[k + '_train']:.3f}"
    corrected, corrected_fields = range_correction.report(
        range_correction.run_all(args.robots, args.seed)
    )
    print(f"\n{corrected}\n")
    fields.update(corrected_fields)
    sys.stdout.flush()
    print(" ".join(f"{k}={v}" for k, v in fields.items()))
    return 0
