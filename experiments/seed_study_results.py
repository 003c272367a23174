"""A seed study's figures: each finished run's training summary and test metrics, and over seeds each metric's
mean with its 95% t interval and each compared pair's Welch difference (experiments/seed_study.py runs the
study, experiments/seed_study_tables.py writes these as tables).

Intervals: over seeds, mean +- t(0.975, n - 1) s / sqrt(n) (the seeds are a sample of training runs; with
three seeds t is 4.30, so the intervals are wide by design).  A comparison of two variants is the difference
of their means with Welch's interval; "inconclusive" where it holds 0.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import stats

from binpick.experiments.seed_study_spec import SeedStudySpec, Variant
from binpick.sim import files

METRICS = {"map50": "mAP50", "map50_95": "mAP50-95", "ap_small": "AP_small", "center_error_px": "centre error, px",
           "at_threshold.precision": "precision", "at_threshold.recall": "recall", "at_threshold.f1": "F1"}
LOWER_IS_BETTER = {"center_error_px"}  # of the proposals matched to a part (IoU >= 0.5), mean over the test set
RANGE = {k: (0.0, math.inf) if k == "center_error_px" else (0.0, 1.0) for k in METRICS}  # the rest are fractions
FITNESS = {"map50": 0.1, "map50_95": 0.9}  # train.py's: which epoch's weights are best.pt
LATE_EPOCHS = 5


def job_done(spec: SeedStudySpec, out: Path, variant: Variant, seed: int) -> bool:
    """Whether one variant and seed has every evaluation written (its training finished)."""
    return all((spec.eval_dir(out, variant, seed, t) / "metrics.json").is_file() for t in spec.tests)


def training_summary(log_csv: Path, epochs: int) -> dict:
    """From a training run's log.csv: epochs run, the best epoch (the first with the highest fitness, as
    best.pt keeps it) and its validation metrics, whether the run stopped early, and `late_gain`: how much the
    best fitness of the last LATE_EPOCHS epochs is above the best before them (near 0: validation stopped
    rising at this budget; None for shorter runs)."""
    import csv

    rows = list(csv.DictReader(log_csv.read_text(encoding="utf-8").splitlines()))
    fitness = [sum(w * float(r[k]) for k, w in FITNESS.items()) for r in rows]
    best = int(np.argmax(fitness))
    late = max(fitness[-LATE_EPOCHS:]) - max(fitness[:-LATE_EPOCHS]) if len(fitness) > LATE_EPOCHS else None
    return {"epochs_run": len(rows), "best_epoch": best + 1, "val_fitness": fitness[best], "late_gain": late,
            "val": {k: float(rows[best][k]) for k in METRICS if k in rows[best]}, "stopped_early": len(rows) < epochs}


def mean_interval(values: list[float | None], bounds: tuple[float, float] = (-math.inf, math.inf)) -> dict | None:
    """Mean of per-seed values and its 95% t interval (None for one value), cut to `bounds`, the range the metric
    can take (the true mean lies inside it, so the cut interval covers it as often); None values (a metric a test
    set cannot give, such as AP_small without small parts) are left out, and with them all, the result is None."""
    x = np.asarray([v for v in values if v is not None], float)
    if not len(x):
        return None
    n, mean = len(x), float(x.mean())
    if n < 2:
        return {"n": n, "mean": mean, "sd": None, "ci95": None}
    sd = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return {"n": n, "mean": mean, "sd": sd, "ci95": [max(bounds[0], mean - half), min(bounds[1], mean + half)]}


def welch_difference(a: list[float | None], b: list[float | None], lower_is_better: bool = False) -> dict | None:
    """mean(a) - mean(b) with Welch's 95% interval and two-sided p-value; verdict "A better", "B better" or
    "inconclusive" (the interval holds 0, or a side has fewer than two seeds); better is higher, or lower with
    lower_is_better.  None values are left out; None where a side has none."""
    xa, xb = (np.asarray([v for v in x if v is not None], float) for x in (a, b))
    if not len(xa) or not len(xb):
        return None
    diff = float(xa.mean() - xb.mean())
    if len(xa) < 2 or len(xb) < 2:
        return {"diff": diff, "ci95": None, "p": None, "verdict": "inconclusive"}
    va, vb = xa.var(ddof=1) / len(xa), xb.var(ddof=1) / len(xb)
    se = math.sqrt(va + vb)
    if se == 0:
        ci, p = [diff, diff], (1.0 if diff == 0 else 0.0)
    else:
        df = (va + vb) ** 2 / (va ** 2 / (len(xa) - 1) + vb ** 2 / (len(xb) - 1))
        half = float(stats.t.ppf(0.975, df)) * se
        ci, p = [diff - half, diff + half], float(2 * stats.t.sf(abs(diff) / se, df))
    higher = "A" if ci[0] > 0 else "B" if ci[1] < 0 else None
    better = higher if not lower_is_better or higher is None else {"A": "B", "B": "A"}[higher]
    verdict = f"{better} better" if better else "inconclusive"
    return {"diff": diff, "ci95": ci, "p": p, "verdict": verdict}


def study_results(spec: SeedStudySpec, out: Path) -> dict:
    """Per variant: each finished seed's training summary and test metrics; per variant and test set: each
    metric's mean over seeds with its interval; per comparison and test set: Welch's difference.  Seeds not
    finished are left out (the tables say how many seeds each figure has)."""
    epochs = spec.train_config(spec.variants[0], spec.seeds[0], out).epochs
    variants = {}
    for v in spec.variants:
        seeds = {}
        for seed in spec.seeds:
            log = spec.run_dir(out, v, seed) / "log.csv"
            if not log.is_file() or not job_done(spec, out, v, seed):
                continue
            tests = {}
            for t in spec.tests:
                m = files.read_json(spec.eval_dir(out, v, seed, t) / "metrics.json", "an evaluation's metrics")
                tests[Path(t).name] = {k: _metric(m, k) for k in METRICS}
            seeds[seed] = {"training": training_summary(log, epochs), "tests": tests}
        best_seed = max(seeds, key=lambda s: seeds[s]["training"]["val_fitness"]) if seeds else None
        summary = {t: {k: mean_interval([s["tests"][t][k] for s in seeds.values()], RANGE[k])
                       for k in METRICS}
                   for t in (Path(t).name for t in spec.tests)} if seeds else {}
        variants[v.name] = {"seeds": seeds, "best_seed": best_seed, "summary": summary}
    comparisons = []
    for a, b in spec.compare:
        sa, sb = variants[a]["seeds"], variants[b]["seeds"]
        if not sa or not sb:
            continue
        for t in (Path(t).name for t in spec.tests):
            comparisons.append({"a": a, "b": b, "test": t, "seeds": [len(sa), len(sb)], **{
                k: welch_difference([s["tests"][t][k] for s in sa.values()], [s["tests"][t][k] for s in sb.values()],
                                    k in LOWER_IS_BETTER) for k in METRICS}})
    return {"spec": spec.to_dict(), "epochs": epochs, "variants": variants, "comparisons": comparisons}


def _metric(metrics: dict, key: str) -> float | None:
    """An evaluation's metric ("at_threshold.f1": metrics["at_threshold"]["f1"]); None where the test set cannot
    give it (NaN: AP_small of a test set without parts under 32 x 32 px) or the evaluation predates it."""
    value = metrics
    for part in key.split("."):
        value = value.get(part) if isinstance(value, dict) else None
    return None if value is None or not math.isfinite(value) else float(value)
