"""A seed study's tables and plot (seeds.json, seeds.md, seeds.png) and the README's view of a study folder,
from the figures of experiments/seed_study_results.py."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.report import markdown_table
from binpick.experiments.seed_study_results import LATE_EPOCHS, METRICS, study_results
from binpick.experiments.seed_study_spec import SeedStudySpec, read_study_spec
from binpick.sim import files

README_METRICS = ("map50", "map50_95", "ap_small", "center_error_px")  # the README's comparison columns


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
