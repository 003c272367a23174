"""Matplotlib figures written by the CLI (PNG, Agg backend, no display)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def pr_curves(pr: dict, path: Path, title: str) -> None:
    """Precision-recall curve per class at IoU 0.5."""
    fig, ax = plt.subplots(figsize=(5, 4), dpi=120)
    for name, c in pr.items():
        ax.plot(c["recall"], c["precision"], label=name)
    ax.set(xlabel="recall", ylabel="precision", xlim=(0, 1), ylim=(0, 1.02), title=title)
    ax.grid(alpha=0.3)
    if pr:
        ax.legend(loc="lower left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def ap_by_size(by_size: dict, path: Path, title: str) -> None:
    """Bar chart of AP50 per object-size bin (sqrt of mask area, px), with counts."""
    names = sorted(by_size, key=lambda b: float(b.lstrip(">").split("-")[0]))  # numeric order (JSON sorts as text)
    ap = [by_size[n]["ap50"] if by_size[n]["count"] else 0.0 for n in names]
    fig, ax = plt.subplots(figsize=(5, 4), dpi=120)
    bars = ax.bar(names, ap, color="#4a7ab5")
    for bar, n in zip(bars, names, strict=True):
        ax.annotate(f"n={by_size[n]['count']}", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                    ha="center", va="bottom", fontsize=8)
    ax.set(xlabel="truth size, px: sqrt(visible mask area)\n(COCO's area; ignore regions left out)",
           ylabel="AP50 over the parts in the bin", ylim=(0, 1.1), title=title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
