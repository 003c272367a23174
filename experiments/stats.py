"""`binpick stats DIR`: dataset statistics as in S0 Figure 3, as PNG and JSON.

Object pixel area (visible mask pixels) histogram, a heat map of object-centre
density over the image, and the occlusion ratio (1 - visibility) by class.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from binpick.detector import dataset
from binpick.detector.plots import plt
from binpick.sim.catalog import CLASS_NAMES
from binpick.sim.files import write_json_atomic
from binpick.sim.labels import SMALL_AREA_RATIO


def collect(root: Path) -> dict:
    splits = dataset.read_splits(root)
    areas, centres, occlusion, classes, rhos = [], [], [], [], []
    size = None
    for ids in splits.values():
        for fid in ids:
            rec = dataset.read_record(root, fid)
            size = (rec["width"], rec["height"])
            for lab in rec["labels"]:
                if lab["labeled"]:
                    areas.append(lab["visible_px"])
                    centres.append(lab["center_uv"])
                    occlusion.append(1.0 - lab["visibility"])
                    classes.append(lab["class_name"])
                    rhos.append(lab["area_ratio"])
    if not areas:
        raise dataset.DatasetError(f"{root} holds no labeled parts")
    return {"areas": np.array(areas), "centres": np.array(centres), "occlusion": np.array(occlusion),
            "classes": np.array(classes), "rho": np.array(rhos), "size": size,
            "frames": sum(len(v) for v in splits.values())}


def write_stats(root: Path, out: Path) -> dict:
    data = collect(root)
    out.mkdir(parents=True, exist_ok=True)
    W, H = data["size"]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), dpi=110)
    ax = axes[0]
    ax.hist(data["areas"], bins=40, color="#4a7ab5")
    ax.axvline(32**2, color="k", ls="--", lw=1, label="COCO small (32^2 px)")
    ax.set(xlabel="object pixel area (visible px)", ylabel="objects", title="(a) object area")
    ax.legend()
    ax = axes[1]
    heat, _, _ = np.histogram2d(data["centres"][:, 0], data["centres"][:, 1], bins=(32, 24), range=[[0, W], [0, H]])
    im = ax.imshow(heat.T, extent=(0, W, H, 0), cmap="magma", aspect="equal")
    fig.colorbar(im, ax=ax, label="objects per cell")
    ax.set(xlabel="u (px)", ylabel="v (px)", title="(b) object-centre density")
    ax = axes[2]
    present = [c for c in CLASS_NAMES if (data["classes"] == c).any()]
    groups = [data["occlusion"][data["classes"] == c] for c in present]
    parts = ax.violinplot(groups, showmedians=True)
    for body in parts["bodies"]:
        body.set_alpha(0.6)
    ax.set_xticks(range(1, len(present) + 1), present)
    ax.set(ylabel="occlusion ratio (1 - visibility)", ylim=(-0.05, 1.0), title="(c) occlusion by class")
    fig.suptitle(f"{root.name}: {data['frames']} frames, {len(data['areas'])} labeled parts")
    fig.tight_layout()
    fig.savefig(out / "dataset_stats.png")
    plt.close(fig)
    summary = {
        "frames": data["frames"], "objects": int(len(data["areas"])),
        "objects_per_class": {c: int((data["classes"] == c).sum()) for c in present},
        "area_px": {"mean": float(data["areas"].mean()), "median": float(np.median(data["areas"])),
                    "min": int(data["areas"].min()), "max": int(data["areas"].max())},
        "small_fraction_rho": float((data["rho"] < SMALL_AREA_RATIO).mean()),
        "small_fraction_coco": float((data["areas"] < 32**2).mean()),
        "occlusion_by_class": {c: {"mean": float(g.mean()), "median": float(np.median(g))}
                               for c, g in zip(present, groups, strict=True)},
    }
    write_json_atomic(out / "dataset_stats.json", summary)
    return summary
