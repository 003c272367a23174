"""The fidelity table: one row per claim of a seed paper, the paper's figure beside binpick's with its 95%
interval and a verdict, each figure made from shipped rows (`binpick report DIR --table fidelity`, DIR
holding claims.toml).

A claim (claims.toml):

    [[claim]]
    seed = "S0"
    claim = "the enhancement raises AP_small over YOLOv8"
    paper = "+12.3 pts (72.6 -> 84.9%, YOLOv8s)"   # the paper's figure, as it gives it
    paper_value = 0.123                             # in the unit of the source's metric
    better = "higher"                               # or "lower" (errors, jitter)
    command = "binpick seeds s0-seeds --out runs/s0-seeds --workers 2"
    source = { study = "docs/results/s0-seeds", a = "soe-yolov8-n", b = "yolov8-n", test = "dense-test120",
               metric = "ap_small" }

Sources (paths relative to the repository root, each a shipped folder):
- `study` with `variant`: a seed study's mean over seeds (t interval); with `a` and `b`: the difference of
  their means (Welch).
- `run`: a trial run's first-attempt success (Wilson interval; `rows = "bit-pick"`: only the trials of S3's six
  pick types, its placement success); `run_a` and `run_b`: two runs on the same
  trial seeds, `metric` "success" (Newcombe's paired interval, McNemar's p) or "jitter_px" (the difference of
  median frame-to-frame jitter, paired bootstrap over trials).
- `eval`: an eval's metric with its bootstrap interval over frames where the eval has one; `per_frame = true`
  for a share of frames (S2's frames with every bag found once, Cornell accuracy): Wilson's interval over frames.
- `evals`: several evals, or the folds of a cross-validation (each `binpick train --folds` run's fold.json):
  the mean with its t interval.

Verdicts.  A difference (the paper claims a direction) is decided where its interval excludes 0 and, where the
figure has a p-value, the p-value is under 0.05 (paired trials: McNemar's exact p can disagree with Newcombe's
interval, experiments.paired).  Decided on the paper's side: "reproduced" (with ", smaller than the paper's" or
", larger" where the interval excludes the paper's figure too); decided on the other side, or undecided with the
paper's figure outside the interval (then the paper's size is ruled out): "not reproduced"; else "inconclusive",
with the trials or seeds that would settle the observed difference (80% power, two-sided 5%; "more than
SETTLE_MOST seeds" where a study's difference is tiny against its spread).
A value: "reproduced" where the interval reaches the
paper's figure (or passes it on the better side), else "not reproduced".  A bound (`bound = "below"` or
"above": the paper claims the figure is below or above paper_value, e.g. boxes smaller than the truth):
"reproduced" where the whole interval is on that side, "not reproduced" where it is all on the other,
else "inconclusive".  No interval: "no interval"; no figure (a seed study not run yet): "not measured yet".
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import stats

from binpick.experiments import results
from binpick.experiments.metrics import wilson_interval
from binpick.experiments.paired import ALPHA, p_text, paired_comparison
from binpick.experiments.report import markdown_table
from binpick.experiments.seed_study_results import mean_interval, study_results, welch_difference
from binpick.experiments.seed_study_spec import read_study_spec
from binpick.sim import files
from binpick.sim.errors import ConfigError

CLAIMS_FILE = "claims.toml"
SOURCE_KEYS = ("study", "variant", "a", "b", "run", "run_a", "run_b", "eval", "evals", "metric", "test", "rows",
               "per_frame")
CLAIM_KEYS = ("seed", "claim", "paper", "paper_value", "better", "bound", "command", "source", "scale", "unit")
BOOTSTRAP_DRAWS = 2000


def read_claims(folder: Path) -> list[dict]:
    """The claims of folder/claims.toml, each checked: its keys, `better`, and a source of a known kind."""
    path = folder / CLAIMS_FILE
    data = files.parse_toml(files.read_input(path, f"claims file {path}"), f"claims file {path}")
    claims = data.get("claim")
    if set(data) != {"claim"} or not isinstance(claims, list) or not claims:
        raise ConfigError(f"{path}: give [[claim]] tables only (keys: {', '.join(CLAIM_KEYS)})")
    for k, c in enumerate(claims, start=1):
        unknown = sorted(set(c) - set(CLAIM_KEYS))
        missing = [key for key in ("seed", "claim", "paper", "source") if key not in c]
        if unknown or missing:
            raise ConfigError(f"{path} claim {k}: " + (f"unknown key {unknown[0]!r}" if unknown else
                                                        f"missing {missing[0]!r}") + f"; keys: {', '.join(CLAIM_KEYS)}")
        if c.get("better", "higher") not in ("higher", "lower") or c.get("bound", "below") not in ("below", "above"):
            raise ConfigError(f"{path} claim {k}: better must be higher or lower and bound below or above")
        if _kind(c["source"]) is None or set(c["source"]) - set(SOURCE_KEYS):
            raise ConfigError(f"{path} claim {k}: source needs study (with variant, or a and b), run, run_a and "
                              f"run_b, eval or evals, and options among {', '.join(SOURCE_KEYS)}; "
                              f"got {sorted(c['source'])}")
    return claims


def _kind(source: dict) -> str | None:
    if not isinstance(source, dict):
        return None
    if "study" in source:
        return "study_diff" if {"a", "b"} <= set(source) else "study_value" if "variant" in source else None
    return next((kind for key, kind in (("run_a", "pair"), ("run", "run"), ("evals", "folds"), ("eval", "eval"))
                 if key in source), None)


def _folder(text: str) -> Path:
    path = Path(text)
    if not path.is_dir():
        raise ConfigError(f"claims: source folder {text} is not there; ship it first")
    return path


def _study_variants(source: dict, *names: str) -> list[dict]:
    """The named variants' records of a study (read once: finished seeds and summary over them), checked:
    the variants and the test set are the study's."""
    folder = _folder(source["study"])
    study = study_results(read_study_spec(folder), folder)
    tests = [Path(t).name for t in study["spec"]["tests"]]
    for name in names:
        if name not in study["variants"] or source.get("test") not in tests:
            raise ConfigError(f"claims: study {folder} has variants {', '.join(study['variants'])} and test sets "
                              f"{', '.join(tests)}; got {name!r} on {source.get('test')!r}")
    return [study["variants"][name] for name in names]


def _rows(text: str) -> list[dict]:
    return results.unique_trials(results.run_rows(_folder(text)))


SETTLE_MOST = 1000  # seeds a side past which a study's difference is called beyond settling


def _seeds_to_settle(effect: float, most: int = SETTLE_MOST) -> int | None:
    """Seeds a side at which a two-sample t test (two-sided 5%) finds a difference of `effect` standard deviations
    with 80% power (the noncentral t, not the normal approximation, which promises too few at a handful of seeds);
    None past `most`."""
    for n in range(2, most + 1):
        df, ncp = 2 * n - 2, effect * math.sqrt(n / 2)
        crit = stats.t.ppf(0.975, df)
        if stats.nct.sf(crit, df, ncp) + stats.nct.cdf(-crit, df, ncp) >= 0.80:
            return n
    return None


def measure(source: dict) -> dict:
    """binpick's figure of one source: value, ci95 ([low, high] or None), and for a difference `difference`:
    True, `n` (trials or seeds a side) and what an inconclusive one would need (`settle`)."""
    kind, metric = _kind(source), source.get("metric", "success")
    if kind == "study_value":
        (variant,) = _study_variants(source, source["variant"])
        s = variant["summary"].get(source["test"], {}).get(metric)  # no seed finished: no summary
        if s is None:
            return {"value": None, "ci95": None, "n": 0}
        return {"value": s["mean"], "ci95": s["ci95"], "n": s["n"], "unit_n": "seeds"}
    if kind == "study_diff":
        values = [[s["tests"][source["test"]][metric] for s in variant["seeds"].values()]
                  for variant in _study_variants(source, source["a"], source["b"])]
        d = welch_difference(*values)
        if d is None:
            return {"value": None, "ci95": None, "n": 0, "difference": True}
        a, b = (np.asarray([x for x in v if x is not None], float) for v in values)
        sd = math.sqrt((a.var(ddof=1) + b.var(ddof=1)) / 2) if len(a) > 1 and len(b) > 1 else None
        settle = beyond = None
        if sd and d["diff"]:  # a spread to measure the difference against
            settle = _seeds_to_settle(abs(d["diff"]) / sd)
            beyond = None if settle else SETTLE_MOST
        return {"value": d["diff"], "ci95": d["ci95"], "n": min(len(a), len(b)), "unit_n": "seeds",
                "difference": True, "settle": settle, "settle_beyond": beyond, "p": d["p"]}
    if kind == "run":
        rows = _rows(source["run"])
        if source.get("rows") == "bit-pick":
            from binpick.sim.classes import BIT_PICK

            rows = [r for r in rows if len(r.get("visible_classes", [])) == 1
                    and r["visible_classes"][0].removeprefix("bit_") in BIT_PICK]
        if not rows:
            raise ConfigError(f"claims: run {source['run']} has no trial rows" + (f" of {source['rows']}" if
                                                                               source.get("rows") else ""))
        k = sum(r["success"] for r in rows)
        return {"value": k / len(rows), "ci95": list(wilson_interval(k, len(rows))), "n": len(rows),
                "unit_n": "trials"}
    if kind == "pair":
        a, b = _rows(source["run_a"]), _rows(source["run_b"])
        if metric == "success":
            c = paired_comparison(a, b)
            return {"value": c["diff"], "ci95": c["ci95"], "n": c["n"], "unit_n": "trials", "difference": True,
                    "p": c["mcnemar_p"], "settle": _mcnemar_trials(c)}
        if metric == "jitter_px":
            return _jitter_difference(a, b)
        raise ConfigError(f"claims: a pair of runs compares success or jitter_px, not {metric!r}")
    if kind == "eval":
        m = files.read_json(_folder(source["eval"]) / "metrics.json", "an eval's metrics")
        value = _path_value(m, metric)
        head, _, tail = metric.rpartition(".")  # at_threshold.f1: its interval is at_threshold_ci95's f1
        ci = (m.get(f"{head}_ci95" if head else "ci95") or {}).get(tail)
        if source.get("per_frame") and value is not None:
            ci = list(wilson_interval(round(value * m["frames"]), m["frames"]))
        return {"value": value, "ci95": ci, "n": m.get("frames"), "unit_n": "frames"}
    values = [_path_value(_eval_or_fold(_folder(d)), metric) for d in source["evals"]]
    s = mean_interval(values)
    return {"value": s and s["mean"], "ci95": s and s["ci95"], "n": len(values), "unit_n": "folds"}


def _eval_or_fold(folder: Path) -> dict:
    """An eval's metrics.json, or a cross-validation fold's fold.json (`binpick train --folds`)."""
    if (folder / "metrics.json").is_file() or not (folder / "fold.json").is_file():
        return files.read_json(folder / "metrics.json", "an eval's metrics")
    return files.read_json(folder / "fold.json", "a cross-validation fold's result")


def _path_value(metrics: dict, dotted: str):
    """metrics["a"]["b"] for "a.b"."""
    value = metrics
    for key in dotted.split("."):
        if not isinstance(value, dict) or key not in value:
            raise ConfigError(f"claims: the eval has no {dotted!r}")
        value = value[key]
    return value


def _mcnemar_trials(c: dict) -> int | None:
    """Trials a paired run needs to show the observed difference (Connor's formula for McNemar's test)."""
    psi, d = (c["a_only"] + c["b_only"]) / c["n"], c["diff"]
    if d == 0 or psi <= d * d:
        return None
    return math.ceil((stats.norm.ppf(0.975) * math.sqrt(psi) + stats.norm.ppf(0.80) * math.sqrt(psi - d * d)) ** 2
                     / d ** 2)


def _jitter_difference(rows_a: list[dict], rows_b: list[dict]) -> dict:
    """Median frame-to-frame jitter of A minus B over the trials both ran with jitter, px, and its paired
    percentile-bootstrap interval (trials drawn again, seeded)."""
    b_by = {(r["trial"], r["seed"]): r.get("jitter_px") or [] for r in rows_b}
    pairs = [(r.get("jitter_px") or [], b_by[(r["trial"], r["seed"])]) for r in rows_a
             if (r["trial"], r["seed"]) in b_by and r.get("jitter_px") and b_by[(r["trial"], r["seed"])]]
    if len(pairs) < 2:
        return {"value": None, "ci95": None, "n": len(pairs), "difference": True}

    def diff(idx) -> float:
        a, b = ([x for k in idx for x in pairs[k][side]] for side in (0, 1))
        return float(np.median(a) - np.median(b))

    rng = np.random.default_rng([0, 0x717])
    draws = [diff(rng.integers(0, len(pairs), len(pairs))) for _ in range(BOOTSTRAP_DRAWS)]
    return {"value": diff(range(len(pairs))), "ci95": [float(np.percentile(draws, 2.5)),
                                                        float(np.percentile(draws, 97.5))],
            "n": len(pairs), "unit_n": "trials", "difference": True}


def verdict(claim: dict, m: dict) -> str:
    """The verdict of a claim given binpick's figure (the module docstring's rules)."""
    if m["value"] is None:
        return "not measured yet"
    if m["ci95"] is None:
        return "no interval"
    lo, hi = m["ci95"]
    paper, sign = claim.get("paper_value"), 1 if claim.get("better", "higher") == "higher" else -1
    if m.get("difference"):
        claimed_side = sign if paper is None else (1 if paper > 0 else -1)
        decided = m.get("p") is None or m["p"] < ALPHA  # paired trials: McNemar's p agrees (experiments.paired)
        if decided and ((lo > 0 and claimed_side > 0) or (hi < 0 and claimed_side < 0)):
            if paper is not None and not lo <= paper <= hi:  # the direction holds, the paper's size does not
                return f"reproduced, {'smaller' if abs(paper) > max(abs(lo), abs(hi)) else 'larger'} than the " \
                       "paper's (its size is outside the interval)"
            return "reproduced"
        if decided and (lo > 0 or hi < 0):
            return "not reproduced (the other way)"
        if paper is not None and not lo <= paper <= hi:
            return "not reproduced (the paper's size is outside the interval)"
        if m.get("settle"):
            return f"inconclusive (about {m['settle']} {m['unit_n']} would settle it)"
        if m.get("settle_beyond"):  # a difference this small against its spread
            return f"inconclusive (more than {m['settle_beyond']} {m['unit_n']} a side would be needed)"
        return "inconclusive"
    if paper is None:
        return "no paper figure"
    if "bound" in claim:
        below = claim["bound"] == "below"
        if (hi < paper) if below else (lo > paper):
            return "reproduced"
        return "not reproduced" if ((lo > paper) if below else (hi < paper)) else "inconclusive"
    return "reproduced" if (hi >= paper if sign > 0 else lo <= paper) else "not reproduced"


def _figure(claim: dict, m: dict) -> str:
    scale, unit = claim.get("scale", 1.0), claim.get("unit", "")
    if m["value"] is None:
        return "not measured yet"
    form = ("+" if m.get("difference") else "") + (".1f" if scale == 100 else ".3g")  # points and % to 0.1
    text = f"{scale * m['value']:{form}}{unit}"
    if m["ci95"] is not None:
        lo, hi = (scale * x for x in m["ci95"])
        text += f" ({lo:{form}} to {hi:{form}}{unit})"
    if m.get("n"):
        unit_n = m.get("unit_n", "")
        text += f", {m['n']} {unit_n.removesuffix('s') if m['n'] == 1 else unit_n}".rstrip()
    if m.get("p") is not None:
        text += f", {p_text(m['p'], named=True)}"
    return text


def fidelity_table(folder: Path) -> str:
    """The fidelity table of folder/claims.toml, its figures measured from the shipped sources."""
    rows = []
    for c in read_claims(folder):
        m = measure(c["source"])
        rows.append([c["seed"], c["claim"], c["paper"], _figure(c, m), verdict(c, m), f"`{c.get('command', '-')}`"])
    return markdown_table(["seed", "claim", "the paper", "binpick (95% CI)", "verdict", "made by"], rows)
