"""`binpick sweep`: a grid of trial runs (scenes x proposers x conditions) in one folder, paired by seed.

Every cell is an ordinary trial run (cells/SCENE/PROPOSER/CONDITION/) of the same `trials` trial seeds
(derived from `seed` and the trial index only), so any two cells compare trial by trial; the spec, its
file format and its checks are experiments/sweep_spec.py.  The sweep resumes cell by cell and trial by
trial (--resume); a changed spec is refused, naming what changed.  At the end: sweep.md (success with its
interval, centre error and jitter, proposer x condition per scene; each proposer against the first,
paired), one CSV per metric and sweep.png (success against the condition, one line per proposer).
"""

from __future__ import annotations

import itertools
from pathlib import Path

from binpick.experiments import results
from binpick.experiments.limits import MAX_WORKERS
from binpick.experiments.metrics import success_error_bars, summarize
from binpick.experiments.paired import paired_comparison
from binpick.experiments.report import markdown_table
from binpick.experiments.sweep_spec import SweepSpec, read_sweep_spec
from binpick.experiments.trials import run_trials
from binpick.experiments.workers import LOCAL, Backend
from binpick.sim import files

METRICS = {"success": "first-attempt success, % (95% CI)", "center_error_mm": "grasp-centre error, mm (mean)",
           "jitter_px": "jitter, px (median)"}


def run_sweep(spec: SweepSpec, out: Path, workers: int = 1, resume: bool = False, progress: bool = True,
              backend: Backend = LOCAL) -> dict:
    """Run every cell (resuming those begun) on the backend, then write the tables; returns the summary."""
    results.check_count(workers, "--workers", 1, MAX_WORKERS)
    backend.start(workers)
    cells = spec.cells(out)
    cell_dirs = [d for *_, d in cells]
    with files.run_lock(out), results.claimed(out, spec.to_dict(), resume, "sweep",
                                                lambda: any((d / "attempts.jsonl").exists() for d in cell_dirs)):
        bar = None
        if progress:
            from tqdm import tqdm

            done = sum(len(results.run_trial_rows(d, spec.trials)) for d in cell_dirs)
            bar = tqdm(total=len(cells) * spec.trials, initial=done,
                       desc=f"sweep {len(cells)} cells", unit="trial")
        try:
            for scene, proposer, condition, trial_spec, run_dir in cells:
                if bar:
                    bar.set_postfix_str(f"{scene} / {proposer} / {condition.name}")
                run_trials(trial_spec, spec.trials, run_dir, workers=workers, resume=(run_dir / "config.json").exists(),
                           progress=False, on_row=(lambda _row: bar.update(1)) if bar else None, backend=backend)
        finally:
            if bar:
                bar.close()
        return write_tables(spec, out)


def cell_results(spec: SweepSpec, out: Path) -> list[dict]:
    """Each cell's summary (scene, proposer, condition, trials, success and its interval, centre error,
    jitter) and its rows (trials 0..spec.trials-1, each once), from a sweep folder (as run or as shipped)."""
    cells = []
    for scene, proposer, condition, _, run_dir in spec.cells(out):
        rows = results.run_trial_rows(run_dir, spec.trials)
        s = summarize(rows)
        cells.append({"scene": scene, "proposer": proposer, "condition": condition.name, "trials": s["trials"],
                      "success": s["success_rate"], "success_ci95": s["success_ci95"],
                      "center_error_mm": s["center_error_mm"]["mean"], "jitter_px": s["jitter_px"]["median"],
                      "rows": rows})
    return cells


def write_tables(spec: SweepSpec, out: Path) -> dict:
    """sweep.json, sweep.md, tables/METRIC.csv and sweep.png from the cells' rows."""
    cells = cell_results(spec, out)
    pairs = []
    reference = spec.proposers[0]
    cell = _by_cell(cells)
    for scene, condition, proposer in itertools.product(spec.scenes, spec.conditions, spec.proposers[1:]):
        a, b = cell[scene, proposer, condition.name], cell[scene, reference, condition.name]
        if a["rows"] and b["rows"]:
            pairs.append({"scene": scene, "condition": condition.name, "a": proposer, "b": reference,
                          **paired_comparison(a["rows"], b["rows"])})
    summary = {"spec": spec.to_dict(), "cells": [{k: v for k, v in c.items() if k != "rows"} for c in cells],
               "pairs": pairs}
    files.write_json_atomic(out / "sweep.json", summary)
    files.write_text_atomic(out / "sweep.md", _markdown(spec, summary))
    (out / "tables").mkdir(exist_ok=True)
    for metric in METRICS:
        files.write_text_atomic(out / "tables" / f"{metric}.csv", _csv(spec, summary["cells"], metric))
    _plot(spec, summary["cells"], out / "sweep.png")
    return summary


def _by_cell(cells: list[dict]) -> dict[tuple[str, str, str], dict]:
    """The cells by (scene, proposer, condition name)."""
    return {(c["scene"], c["proposer"], c["condition"]): c for c in cells}


def _value(cell: dict, metric: str) -> str:
    v = cell[metric]
    if v is None or v != v:  # no trials, or no value (no matched centre, no jitter measured)
        return "-"
    if metric == "success":
        lo, hi = cell["success_ci95"]
        return f"{100 * v:.1f} ({100 * lo:.0f}-{100 * hi:.0f})"
    return f"{v:.2f}"


def _markdown(spec: SweepSpec, summary: dict) -> str:
    lines = [f"# binpick sweep: {len(summary['cells'])} cells, {spec.trials} trials each (seed {spec.seed}, the same "
             "trial seeds in every cell)", ""]
    for scene in spec.scenes:
        for metric, title in METRICS.items():
            lines += [f"## {scene}: {title}", "", metric_table(spec, summary["cells"], scene, metric)]
        own = [p for p in summary["pairs"] if p["scene"] == scene]
        if own:
            lines += [f"## {scene}: each proposer against {spec.proposers[0]}, paired on the same trials", "",
                      markdown_table(["proposer", "condition", "difference, points (95% CI)", "McNemar p", "verdict"],
                                     [[p["a"], p["condition"], f"{100 * p['diff']:+.1f} ({100 * p['ci95'][0]:+.1f} to "
                                       f"{100 * p['ci95'][1]:+.1f})", f"{p['mcnemar_p']:.3g}",
                                       p["verdict"].replace("A", p["a"]).replace("B", p["b"])] for p in own])]
    return "\n".join(lines)


def metric_table(spec: SweepSpec, cells: list[dict], scene: str, metric: str) -> str:
    """One scene's proposer x condition table of a metric (METRICS), Markdown."""
    cell = _by_cell(cells)
    names = [c.name for c in spec.conditions]
    return markdown_table(["proposer", *names],
                          [[p, *(_value(cell[scene, p, n], metric) for n in names)] for p in spec.proposers])


def ship_sweep(out: Path, dest: Path) -> Path:
    """Copy a sweep folder's record to dest/<its name>: config.json, sweep.json, sweep.md, sweep.png,
    tables/ and every cell as results.ship_run ships a run (rows gzip-compressed)."""
    import shutil

    spec = read_sweep_spec(out)
    target = dest / out.name
    (target / "tables").mkdir(parents=True, exist_ok=True)
    for name in ("config.json", "sweep.json", "sweep.md", "sweep.png"):
        if (out / name).is_file():
            shutil.copyfile(out / name, target / name)
    for csv in (out / "tables").glob("*.csv"):
        shutil.copyfile(csv, target / "tables" / csv.name)
    for *_, run_dir in spec.cells(out):
        if (run_dir / "config.json").is_file():
            results.ship_run(run_dir, target / run_dir.parent.relative_to(out))
    return target


def _csv(spec: SweepSpec, cells: list[dict], metric: str) -> str:
    names = [c.name for c in spec.conditions]
    out = ["scene,proposer," + ",".join(f'"{n}"' for n in names)]
    cell = _by_cell(cells)
    for scene, proposer in itertools.product(spec.scenes, spec.proposers):
        values = []
        for n in names:
            v = cell[scene, proposer, n][metric]
            values.append("" if v is None or v != v else f"{v:.6g}")
        out.append(f"{scene},{proposer}," + ",".join(values))
    return "\n".join(out) + "\n"


def _plot(spec: SweepSpec, cells: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [c.name for c in spec.conditions]
    fig, axes = plt.subplots(1, len(spec.scenes), figsize=(max(5.0, 1.1 * len(names) + 3) * len(spec.scenes), 4.2),
                             squeeze=False)
    cell = _by_cell(cells)
    for ax, scene in zip(axes[0], spec.scenes, strict=True):
        for k, proposer in enumerate(spec.proposers):
            own = [cell[scene, proposer, n] for n in names]
            dodge = 0.08 * (k - (len(spec.proposers) - 1) / 2)  # side by side, so no line hides another
            y = [100 * c["success"] for c in own]
            err = success_error_bars(own)
            ax.errorbar([i + dodge for i in range(len(names))], y, yerr=err, marker="o", capsize=3, label=proposer)
        ax.set_xticks(range(len(names)), names, rotation=30, ha="right")
        ax.set_ylim(-2, 102)
        ax.set_ylabel("first-attempt success, % (95% CI)")
        ax.set_title(f"{scene}, {spec.trials} trials per point")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
