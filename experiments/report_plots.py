"""The figures `binpick report` draws, and how they name a run: where an attempt's time goes (phases.png) and
S0 Fig. 7a, small-object AP against latency (pareto.png)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from binpick.controllers.executor import PHASES
from binpick.detector.plots import plt
from binpick.experiments.results import run_rows


def _name(run: dict) -> str:
    return run.get("proposer_label", run["proposer"])


def _latency(e: dict) -> float:
    return e["network"]["latency_ms_median"] if "network" in e else e["latency_ms"]


def phases_plot(trials: list[dict], path: Path) -> bool:
    """Mean simulated seconds per phase of each run's successful attempts, one stacked bar per run (a run is
    named by its setting, and by the last folders of its path where settings repeat).  False where no run
    has a successful attempt with phase times."""
    bars = []
    for s in trials:
        timed = [r["phase_s"] for r in run_rows(Path(s["dir"])) if r.get("success") and r.get("phase_s")]
        if timed:
            bars.append((s, {ph.value: float(np.mean([t.get(ph.value, 0.0) for t in timed])) for ph in PHASES}))
    if not bars:
        return False
    settings = [s["setting"] for s, _ in bars]
    labels = [f"{_name(s)} {s['setting']}" + (f" ({'/'.join(Path(s['dir']).parts[-3:-1])})"
                                               if settings.count(s["setting"]) > 1 else "") for s, _ in bars]
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(bars) + 2.0), dpi=120)
    left = np.zeros(len(bars))
    for k, ph in enumerate(PHASES):
        widths = np.array([means[ph.value] for _, means in bars])
        if widths.any():
            ax.barh(labels, widths, left=left, color=plt.cm.tab10(k), label=ph.value.lower())
            left += widths
    ax.invert_yaxis()
    ax.set(xlabel="simulated seconds (mean over the successful attempts)", title="where an attempt's time goes")
    ax.legend(ncol=4, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), frameon=False)
    ax.grid(axis="x", alpha=0.3)
    fig.savefig(path, bbox_inches="tight")  # the figure grown to hold long run names and the legend below
    plt.close(fig)
    return True


def pareto_plot(evals: list[dict], path: Path) -> None:
    """S0 Fig. 7a: AP_small against latency, one panel per dataset (ablation variants left out)."""
    datasets = sorted({f"{Path(e['data']).name}/{e['split']}" for e in evals})
    fig, axes = plt.subplots(1, max(1, len(datasets)), figsize=(4.2 * max(1, len(datasets)), 3.8), dpi=120,
                             squeeze=False)
    for ax, data in zip(axes[0], datasets, strict=False):
        for e in (e for e in evals if f"{Path(e['data']).name}/{e['split']}" == data):
            if e["ap_small"] is None:
                continue
            ax.scatter(_latency(e), e["ap_small"], s=40)
            ax.annotate(_name(e), (_latency(e), e["ap_small"]), textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.set(xlabel="latency, ms (network median where learned)", ylabel="AP_small", title=data)
        ax.grid(alpha=0.3)
    fig.suptitle("small-object AP vs latency")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
