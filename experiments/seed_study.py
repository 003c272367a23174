"""`binpick seeds`: detectors trained with several training seeds, every seed's best weights evaluated on the
same held-out test sets, and each metric reported as the mean over seeds with its 95% interval.

A study folder holds config.json (the spec: experiments/seed_study_spec.py), one training run per variant and
seed (train/VARIANT/seedK/: last.pt, best.pt, log.csv, training.png; `binpick train` resumes it) and one
evaluation per run and test set (eval/VARIANT/seedK/TEST/metrics.json, as `binpick eval` writes it).  A run
is one job: its training (resumed where it stopped), then its evaluations not yet written; `--resume`
continues a killed study job by job.  At the end: seeds.json, seeds.md and seeds.png.

Intervals: over seeds, mean +- t(0.975, n - 1) s / sqrt(n) (the seeds are a sample of training runs; with
three seeds t is 4.30, so the intervals are wide by design).  A comparison of two variants is the difference
of their means with Welch's interval; "inconclusive" where it holds 0.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import stats

from binpick.experiments import results
from binpick.experiments.limits import MAX_WORKERS
from binpick.experiments.report import markdown_table
from binpick.experiments.seed_study_spec import SeedStudySpec, Variant, read_study_spec
from binpick.sim import files

METRICS = {"map50": "mAP50", "map50_95": "mAP50-95", "ap_small": "AP_small", "center_error_px": "centre error, px",
           "at_threshold.precision": "precision", "at_threshold.recall": "recall", "at_threshold.f1": "F1"}
README_METRICS = ("map50", "map50_95", "ap_small", "center_error_px")  # the README's comparison columns
LOWER_IS_BETTER = {"center_error_px"}  # of the proposals matched to a part (IoU >= 0.5), mean over the test set
FITNESS = {"map50": 0.1, "map50_95": 0.9}  # train.py's: which epoch's weights are best.pt
LATE_EPOCHS = 5


def run_study(spec: SeedStudySpec, out: Path, workers: int = 1, resume: bool = False, progress: bool = True,
              device: str = "cpu") -> dict:
    """Train and evaluate every variant and seed not done yet (`workers` runs side by side, one thread each;
    the networks train on `device`, cpu or cuda[:N], and are evaluated on the CPU), then write the tables;
    returns the summary."""
    from binpick.detector import dataset
    from binpick.detector.training_run import training_device

    results.check_count(workers, "--workers", 1, MAX_WORKERS)
    training_device(device)  # a bad --device is one line before any run starts
    for root in (*spec.data, *spec.tests):
        dataset.read_splits(Path(root))
    jobs = [(spec.to_dict(), str(out), v.name, seed, device) for v in spec.variants for seed in spec.seeds]
    with files.run_lock(out), results.claimed(out, spec.to_dict(), resume, "seed study",
                                                lambda: (out / "train").exists()):
        todo = [j for j in jobs if not _job_done(spec, out, _variant(spec, j[2]), j[3])]
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc=f"seed study {len(jobs)} runs",
                       unit="run")
        try:
            if workers == 1:
                finished = map(_job, todo)
            else:
                from binpick.experiments.workers import one_thread_per_worker, run_parallel

                finished = run_parallel(_job, todo, workers, one_thread_per_worker, (), "training run")
            for name, seed in finished:
                if bar:
                    bar.set_postfix_str(f"{name} seed {seed}")
                    bar.update(1)
        finally:
            if bar:
                bar.close()
        return write_tables(spec, out)


def _variant(spec: SeedStudySpec, name: str) -> Variant:
    return next(v for v in spec.variants if v.name == name)


def _job_done(spec: SeedStudySpec, out: Path, variant: Variant, seed: int) -> bool:
    return all((spec.eval_dir(out, variant, seed, t) / "metrics.json").is_file() for t in spec.tests)


def _job(job: tuple[dict, str, str, int, str]) -> tuple[str, int]:
    """One variant and seed: its training (resumed), then its evaluations on the test sets not yet written."""
    import torch

    from binpick.detector.yolo.train import train
    from binpick.experiments.eval_run import evaluate

    torch.set_num_threads(1)
    spec_dict, out_text, name, seed, device = job
    spec, out = SeedStudySpec.from_dict(spec_dict), Path(out_text)
    variant = _variant(spec, name)
    report = train(spec.train_config(variant, seed, out), resume=True, progress=False, device=device)
    for test in spec.tests:
        where = spec.eval_dir(out, variant, seed, test)
        if not (where / "metrics.json").is_file():
            evaluate(variant.proposer_name, Path(test), "test", where, {"weights": report["weights"]})
    return name, seed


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


def mean_interval(values: list[float | None]) -> dict | None:
    """Mean of per-seed values and its 95% t interval (None for one value); None values (a metric a test set
    cannot give, such as AP_small without small parts) are left out, and with them all, the result is None."""
    x = np.asarray([v for v in values if v is not None], float)
    if not len(x):
        return None
    n, mean = len(x), float(x.mean())
    if n < 2:
        return {"n": n, "mean": mean, "sd": None, "ci95": None}
    sd = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return {"n": n, "mean": mean, "sd": sd, "ci95": [mean - half, mean + half]}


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
            if not log.is_file() or not _job_done(spec, out, v, seed):
                continue
            tests = {}
            for t in spec.tests:
                m = files.read_json(spec.eval_dir(out, v, seed, t) / "metrics.json", "an evaluation's metrics")
                tests[Path(t).name] = {k: _metric(m, k) for k in METRICS}
            seeds[seed] = {"training": training_summary(log, epochs), "tests": tests}
        best_seed = max(seeds, key=lambda s: seeds[s]["training"]["val_fitness"]) if seeds else None
        summary = {t: {k: mean_interval([s["tests"][t][k] for s in seeds.values()]) for k in METRICS}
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


def measured_metrics(summary: dict) -> tuple[str, ...]:
    """The METRICS some variant has a figure of (not AP_small where no test set has a part under 32 x 32 px)."""
    return tuple(k for k in METRICS if any(s[k] is not None for v in summary["variants"].values()
                                           for s in v["summary"].values()))


def headline_metric(summary: dict) -> str:
    """The metric a study's plot and README view lead with: AP_small, or mAP50 where no test set has a part
    small enough for AP_small (S3's bits at 1080p)."""
    return "ap_small" if "ap_small" in measured_metrics(summary) else "map50"


def _number(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def _mean_text(s: dict | None) -> str:
    if s is None:
        return "-"
    if s["ci95"] is None:
        return f"{s['mean']:.3f} (1 seed)"
    return f"{s['mean']:.3f} ({s['ci95'][0]:.3f}-{s['ci95'][1]:.3f})"


def _diff_text(d: dict | None) -> str:
    if d is None:
        return "-"
    if d["ci95"] is None:
        return f"{d['diff']:+.3f}"
    return f"{d['diff']:+.3f} ({d['ci95'][0]:+.3f} to {d['ci95'][1]:+.3f}), {d['verdict']}"


def metric_table(summary: dict, metric: str) -> str:
    """Variant x test set: the metric's mean over seeds (95% interval), with the seeds it has."""
    tests = [Path(t).name for t in summary["spec"]["tests"]]
    rows = []
    for name, v in summary["variants"].items():
        if v["summary"]:
            rows.append([name, str(len(v["seeds"])), *(_mean_text(v["summary"][t][metric]) for t in tests)])
    return markdown_table(["variant", "seeds", *tests], rows)


def seeds_table(summary: dict) -> str:
    """Every finished run: best epoch on validation (of the epochs run), validation fitness (0.1 mAP50 + 0.9
    mAP50-95, as training keeps best.pt) and how much of it came in the last epochs, the test sets' headline
    metric; the variant's best seed (highest validation fitness, the one to ship) marked."""
    tests = [Path(t).name for t in summary["spec"]["tests"]]
    metric = headline_metric(summary)
    rows = []
    for name, v in summary["variants"].items():
        for seed, s in v["seeds"].items():
            t = s["training"]
            rows.append([name, f"{seed}{' (best)' if seed == v['best_seed'] else ''}",
                         f"{t['best_epoch']} of {t['epochs_run']}{' (stopped early)' if t['stopped_early'] else ''}",
                         f"{t['val_fitness']:.3f}", "-" if t.get("late_gain") is None else f"{t['late_gain']:+.3f}",
                         *(_number(s["tests"][x][metric]) for x in tests)])
    return markdown_table(["variant", "seed", "best epoch", "val fitness", f"its gain in the last {LATE_EPOCHS} epochs",
                           *(f"{x} {METRICS[metric]}" for x in tests)], rows)


def comparison_table(summary: dict, metrics: tuple[str, ...] = tuple(METRICS)) -> str:
    """Each compared pair on each test set: the difference of means per metric, Welch's 95% interval, verdict."""
    rows = [[c["a"], c["b"], c["test"], f"{c['seeds'][0]} / {c['seeds'][1]}", *(_diff_text(c[k]) for k in metrics)]
            for c in summary["comparisons"]]
    return markdown_table(["A", "B", "test set", "seeds", *(f"{METRICS[k]} A - B (95% CI)" for k in metrics)], rows)


def _markdown(summary: dict) -> str:
    spec = summary["spec"]
    options = " ".join(f"--{key.replace('_', '-')} {value}" for key, value in spec["recipe"].items())
    parts = [f"# Seed study: {len(spec['variants'])} detectors x seeds {', '.join(map(str, spec['seeds']))}",
             "", f"Trained on {', '.join(spec['data'])} (`binpick train` with {options}); "
             "each seed's best epoch on validation is its weights, evaluated on the test split of each test set. "
             "Mean over seeds (95% t interval).", ""]
    metrics = measured_metrics(summary)
    for metric in metrics:
        parts += [f"## {METRICS[metric]}", "", metric_table(summary, metric), ""]
    parts += ["## Runs", "", seeds_table(summary), ""]
    if summary["comparisons"]:
        parts += ["## Comparisons (difference of means, Welch's 95% interval)", "",
                  comparison_table(summary, metrics), ""]
    return "\n".join(parts)


def seeds_readme_table(out: Path) -> str:
    """The README's view of a study folder (as run or as shipped): its headline metric, and the comparisons in
    README_METRICS (precision, recall and F1 as well where the test sets have no AP_small)."""
    summary = study_results(read_study_spec(out), out)
    metric = headline_metric(summary)
    text = (f"**{METRICS[metric]}, mean over training seeds (95% t interval)**\n\n"
            f"{metric_table(summary, metric)}")
    if summary["comparisons"]:
        columns = README_METRICS if metric == "ap_small" else measured_metrics(summary)
        text += (f"\n**Comparisons, difference of means (Welch's 95% interval)**\n\n"
                 f"{comparison_table(summary, columns)}")
    return text


def write_tables(spec: SeedStudySpec, out: Path) -> dict:
    """seeds.json, seeds.md and seeds.png of a study folder (as run or as shipped); returns the summary."""
    summary = study_results(spec, out)
    files.write_json_atomic(out / "seeds.json", summary)
    files.write_text_atomic(out / "seeds.md", _markdown(summary))
    if any(v["seeds"] for v in summary["variants"].values()):
        _plot(summary, out / "seeds.png")
    return summary


def _plot(summary: dict, path: Path) -> None:
    """The headline metric per test set: every seed a dot, the mean with its 95% interval a bar, one colour per
    variant."""
    from binpick.detector.plots import plt

    metric = headline_metric(summary)
    tests = [Path(t).name for t in summary["spec"]["tests"]]
    names = [n for n, v in summary["variants"].items() if v["seeds"]]
    fig, axes = plt.subplots(1, len(tests), figsize=(3.2 * len(tests) + 1, 4.4), squeeze=False)
    for ax, test in zip(axes[0], tests, strict=True):
        for k, name in enumerate(names):
            v = summary["variants"][name]
            s = v["summary"][test][metric]
            if s is None:
                continue
            colour = f"C{k}"
            values = [x for x in (seed["tests"][test][metric] for seed in v["seeds"].values()) if x is not None]
            ax.plot([k] * len(values), values, "o", color=colour, alpha=0.5, ms=4)
            err = None if s["ci95"] is None else [[s["mean"] - s["ci95"][0]], [s["ci95"][1] - s["mean"]]]
            ax.errorbar([k + 0.15], [s["mean"]], yerr=err, fmt="s", color=colour, capsize=4)
        ax.set_xticks(range(len(names)), names, rotation=35, ha="right", fontsize=7)
        ax.set_xlim(-0.5, len(names) - 0.5)
        ax.set_title(test, fontsize=9)
        ax.set_ylabel(f"{METRICS[metric]} (seeds; mean, 95% CI)")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def ship_study(out: Path, dest: Path) -> Path:
    """Copy a study's record to dest/<its name>: config.json, and of each finished run (its evaluations all
    written) its train_config.json, log.csv and training.png and each evaluation's metrics.json (no weights: the
    best seeds ship in detector/weights/); then seeds.json/md/png made from what was copied.  A run still
    training is left out."""
    import shutil

    spec = read_study_spec(out)
    target = dest / out.name
    target.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "config.json", target / "config.json")
    for v in spec.variants:
        for seed in (s for s in spec.seeds if _job_done(spec, out, v, s)):
            pairs = [(spec.run_dir(out, v, seed) / n, spec.run_dir(target, v, seed) / n)
                     for n in ("train_config.json", "log.csv", "training.png")]
            pairs += [(spec.eval_dir(out, v, seed, t) / "metrics.json", spec.eval_dir(target, v, seed, t) /
                       "metrics.json") for t in spec.tests]
            for src, dst in pairs:
                if src.is_file():
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src, dst)
    write_tables(spec, target)
    return target
