"""The README's tables, made from shipped run folders: `binpick report DIRS --table NAME`.

Each README table stands under a comment naming the command that makes it
(`<!-- binpick report docs/results/... --table scenes -->`); a test makes every one of them again from the
rows under docs/results/ and compares.  Tables:

- scenes: one row per run: scene (and its options), sensor, success with its 95% Wilson interval,
  failures by reason, seconds per trial; `--before CSV` adds the success and seconds per trial a report's
  closed_loop.csv gave for the same setting (an earlier run).
- proposers: proposer x scene: successes / trials (95% CI), mean centre error, jitter median on a belt.
- pairs: per scene, every two proposers on the same trial seeds: difference of success with Newcombe's
  paired interval, McNemar's exact p and the verdict (experiments.paired).
- light: success by the light level each trial drew (`--by light`).
- runs: one row per run: proposer, scene, success, failures, mean centre error.
- bits: S3 Table 4 on bits-v0 runs: detection, skipping and placement apart.
- detection: eval folders: model x test split, mAP50 / mAP50-95 / AP_small, and the counts at the
  proposer's own threshold (precision / recall).
- threshold: eval folders: the counts at the proposer's own threshold (S1 Table II, S2 Table I, S3 Table 3).
- sweep: one sweep folder: per scene, first-attempt success (95% CI) of every proposer under every condition.
- seeds: one seed study folder (`binpick seeds`): AP_small per detector and test set, mean over training seeds
  with its 95% t interval, and the study's comparisons (Welch).
- fidelity: one folder holding claims.toml: one row per seed-paper claim, the paper's figure beside binpick's
  with its interval and a verdict (experiments.fidelity).
- tiers: trial runs and clutter-removal rounds runs: per proposer and scene (tier), first-attempt success from
  the trial run; GSR, DR and picks per hour from the rounds run of the same proposer and scene where one is
  given, else picks per hour of the trial run's attempts.
"""

from __future__ import annotations

import csv
import itertools
from pathlib import Path

import numpy as np

from binpick.experiments.metrics import wilson_interval
from binpick.experiments.paired import p_text, paired_comparison
from binpick.experiments.report import _name, at_threshold_rows, markdown_table, sorting_rows, trial_run
from binpick.experiments.results import run_rows
from binpick.sim.errors import ConfigError
from binpick.sim.files import read_json

TABLES = ("scenes", "runs", "proposers", "pairs", "light", "bits", "detection", "threshold", "sweep", "tiers", "seeds",
          "fidelity")


def _rate(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} ({100 * lo:.0f}-{100 * hi:.0f}%)" if k == n else \
        f"{100 * k / n:.1f}% ({100 * lo:.1f}-{100 * hi:.1f}%)"


def _before(path: Path | None) -> dict[tuple[str, str], str]:
    if path is None:
        return {}
    columns = ("proposer", "scene", "success %", "95% CI")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        return {(r["proposer"], r["scene"]): (f"{float(r['success %']):.1f}% ({r['95% CI']}%)",
                                              f"{float(r['s/trial']):.1f}" if r.get("s/trial", "-") != "-" else "-")
                for r in rows}
    except (KeyError, ValueError, TypeError, csv.Error, UnicodeDecodeError):
        raise ConfigError(f"--before {path} is not a report's closed_loop.csv (columns {', '.join(columns)})") from None


def scenes(runs: list[dict], before: Path | None = None) -> str:
    old = _before(before)
    head = ["scene", "sensor", "success (95% CI)", "failures", "s/trial (2 workers)"]
    head += ["before: success (95% CI)", "before: s/trial"] if old else []
    rows = []
    for s in runs:
        row = [f"`{s['setting']}`", s["sensor"], _rate(s["successes"], s["trials"]), _failures(s),
               f"{s['seconds_per_trial']:.1f}"]
        rows.append(row + (list(old.get((s["proposer"], s["setting"]), ("-", "-"))) if old else []))
    return markdown_table(head, rows)


def run_list(runs: list[dict]) -> str:
    head = ["proposer", "scene", "sensor", "success (95% CI)", "failures", "centre error px (mean)"]
    rows = [[_name(s), f"`{s['setting']}`", s["sensor"], _rate(s["successes"], s["trials"]), _failures(s),
             f"{s['center_error_px']['mean']:.2f}" if s["center_error_px"]["mean"] is not None else "-"] for s in runs]
    return markdown_table(head, rows)


def _failures(s: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(s["failures"].items(), key=lambda kv: -kv[1])) or "none"


def proposers(runs: list[dict]) -> str:
    settings = list(dict.fromkeys(s["setting"] for s in runs))
    names = list(dict.fromkeys(_name(s) for s in runs))
    cell = {}
    for s in runs:
        text = _rate(s["successes"], s["trials"])
        if s["center_error_px"]["mean"] is not None and s["proposer"] != "oracle":
            text += f", {s['center_error_px']['mean']:.2f} px"
        if s["setting"].startswith(("conveyor", "bits")) and s["jitter_px"]["median"] is not None:
            text += f", jitter {s['jitter_px']['median']:.2f} px"
        cell[(_name(s), s["setting"])] = text
    return markdown_table(["proposer", *settings], [[n, *(cell.get((n, st), "-") for st in settings)] for n in names])


def _differing(a: str, b: str) -> tuple[str, str]:
    """The comma-separated parts of two recipes that differ ("seed 0", "seed 2"), each side's in order."""
    pa, pb = a.split(", "), b.split(", ")
    return ", ".join(x for x in pa if x not in pb) or a, ", ".join(x for x in pb if x not in pa) or b


def pairs(runs: list[dict]) -> str:
    """Per scene, every two runs on the same trial seeds; a side is named by its proposer and, where the two
    settings differ, its setting (and where the two are one proposer's runs with two weights files, what differs in
    their training recipes)."""
    head = ["scene", "A", "B", "trials", "success A - B", "95% CI (Newcombe, paired)", "McNemar exact p", "verdict"]
    rows = []
    for scene in dict.fromkeys(s["scene"] for s in runs):
        here = sorted((s for s in runs if s["scene"] == scene), key=lambda s: -s["success_rate"])
        for a, b in itertools.combinations(here, 2):
            c = paired_comparison(run_rows(Path(a["dir"])), run_rows(Path(b["dir"])))
            lo, hi = c["ci95"]
            same = a["setting"] == b["setting"]
            name_a, name_b = (_name(a), _name(b)) if same else \
                (f"{_name(a)} `{a['setting']}`", f"{_name(b)} `{b['setting']}`")
            # one proposer's two weights files: each side named by where their recipes differ
            recipes = a.get("proposer_recipe", "-"), b.get("proposer_recipe", "-")
            if name_a == name_b and recipes[0] != recipes[1]:
                name_a, name_b = (f"{name_a} ({part})" for part in _differing(*recipes))
            verdict = {"A better": f"{name_a} better", "B better": f"{name_b} better"}.get(c["verdict"],
                                                                                            "inconclusive")
            rows.append([f"`{a['setting'] if same else scene}`", name_a, name_b, c["n"], f"{100 * c['diff']:+.1f} pts",
                         f"{100 * lo:+.1f} to {100 * hi:+.1f}", p_text(c['mcnemar_p']), verdict])
    return markdown_table(head, rows)


def by_draw(runs: list[dict], draw: str = "light") -> str:
    """Success by the value each trial drew (`light`: the key light's level)."""
    key = {"light": "light_level"}[draw]
    head = ["proposer", "scene", draw, "success (95% CI)"]
    rows = []
    for s in runs:
        groups: dict[float, list[bool]] = {}
        for r in run_rows(Path(s["dir"])):
            if key in (r.get("draws") or {}):
                groups.setdefault(r["draws"][key], []).append(r["success"])
        rows += [[_name(s), f"`{s['setting']}`", f"{level:g}", _rate(sum(v), len(v))]
                 for level, v in sorted(groups.items(), reverse=True)]
    if not rows:
        raise ConfigError(f"no row of these runs records a {draw} draw (runs made before rows held their draws)")
    return markdown_table(head, rows)


def detection(evals: list[dict]) -> str:
    datas = list(dict.fromkeys(f"{Path(e['data']).name} ({e['frames']})" for e in evals))
    cell = {}
    for e in evals:
        t = e.get("at_threshold") or {}
        text = " / ".join(f"{e[k]:.3f}" if e[k] is not None and e[k] == e[k] else "-"  # e[k] != e[k]: NaN
                          for k in ("map50", "map50_95", "ap_small"))
        if t:
            text += f"; at threshold P {t['precision']:.2f} R {t['recall']:.2f}"
        cell[(_name(e), f"{Path(e['data']).name} ({e['frames']})")] = text
    names = list(dict.fromkeys(_name(e) for e in evals))
    return markdown_table(["model", *datas], [[n, *(cell.get((n, d), "-") for d in datas)] for n in names])


def sweep_table(dirs: list[Path]) -> str:
    """Success, proposer x condition, per scene of one sweep folder (from its cells' rows)."""
    from binpick.experiments.sweep import cell_results, metric_table
    from binpick.experiments.sweep_spec import read_sweep_spec

    if len(dirs) != 1 or not (dirs[0] / "sweep.json").is_file():
        raise ConfigError("--table sweep takes one sweep folder (one holding sweep.json)")
    spec = read_sweep_spec(dirs[0])
    cells = cell_results(spec, dirs[0])
    return "\n".join(f"**{scene}**, first-attempt success, % (95% CI), {spec.trials} trials per cell:\n\n"
                      f"{metric_table(spec, cells, scene, 'success')}" for scene in spec.scenes)


def _trial_picks_per_hour(rows: list[dict], draws: int = 2000, seed: int = 0) -> tuple[float, list[float]] | None:
    """Successes per hour of the attempts' simulated motion (their phases summed; a trial ends at the place, so
    no return home is counted), with a bootstrap 95% interval over trials."""
    timed = [(float(r["success"]), sum(r["phase_s"].values())) for r in rows if r.get("phase_s")]
    if not timed:
        return None
    success, seconds = np.array(timed).T
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, len(timed), size=(draws, len(timed)))
    rates = 3600.0 * success[pick].sum(axis=1) / seconds[pick].sum(axis=1)
    return 3600.0 * success.sum() / seconds.sum(), [float(np.percentile(rates, 2.5)), float(np.percentile(rates, 97.5))]


def tiers(dirs: list[Path]) -> str:
    """Per proposer (in the order first given) and scene: first-attempt success of its trial run, and GSR, DR
    and picks per hour of its rounds run on that scene (or the trial run's picks per hour)."""
    from binpick.experiments.rounds import percent, read_rounds, summarize_rounds

    cells: dict[tuple[str, str], dict] = {}
    for d in dirs:
        if (d / "rounds.jsonl").is_file() or (d / "rounds.jsonl.gz").is_file():
            named = read_json(d / "summary.json", "a rounds summary", hint="; rerun the rounds with --resume")
            key = (named.get("proposer_label", named["proposer"]), named["scene"])
            cells.setdefault(key, {})["rounds"] = summarize_rounds(read_rounds(d))
        elif (d / "summary.json").is_file():
            run = trial_run(d)
            cells.setdefault((_name(run), run["scene"]), {})["trials"] = run
    if not cells:
        raise ConfigError("none of these folders holds a trial run or a rounds run (summary.json)")

    head = ["proposer", "tier", "first-attempt success (95% CI)", "GSR (95% CI)", "DR (95% CI over rounds)",
            "picks per hour, simulated motion (95% CI)"]
    body = []
    proposers, scenes_ = list(dict.fromkeys(p for p, _ in cells)), list(dict.fromkeys(s for _, s in cells))
    for proposer, scene in sorted(cells, key=lambda k: (proposers.index(k[0]), scenes_.index(k[1]))):
        cell = cells[(proposer, scene)]
        trials, rounds = cell.get("trials"), cell.get("rounds")
        first = (percent(trials["success_rate"], trials["success_ci95"]) + f", {trials['trials']} trials"
                 if trials else "-")
        if rounds:
            gsr, dr = percent(rounds["gsr"], rounds["gsr_ci"]), percent(rounds["dr"], rounds["dr_ci"])
            pph = (rounds["picks_per_hour"], rounds["picks_per_hour_ci"]) if rounds["picks_per_hour"] else None
            gsr += f", {rounds['rounds']} rounds"
        else:
            gsr = dr = "-"
            pph = _trial_picks_per_hour(run_rows(Path(trials["dir"])))  # only a flat tier needs the rows again
        per_hour = "-" if pph is None else f"{pph[0]:.0f}" + (f" ({pph[1][0]:.0f}-{pph[1][1]:.0f})" if pph[1] else "")
        body.append([proposer, f"`{scene}`", first, gsr, dr, per_hour])
    return markdown_table(head, body)


def readme_table(dirs: list[Path], table: str, before: Path | None = None) -> str:
    """One README table from run folders (in the order given)."""
    if table not in TABLES:
        raise ConfigError(f"unknown table {table!r}; valid: {', '.join(TABLES)}")
    if table == "sweep":
        return sweep_table(dirs)
    if table == "tiers":
        return tiers(dirs)
    if table in ("seeds", "fidelity"):
        if len(dirs) != 1:
            raise ConfigError(f"--table {table} reads one folder, got {len(dirs)}")
        if table == "fidelity":
            from binpick.experiments.fidelity import fidelity_table

            return fidelity_table(dirs[0])
        from binpick.experiments.seed_study_tables import seeds_readme_table

        return seeds_readme_table(dirs[0])
    if table in ("detection", "threshold"):
        evals = [read_json(d / "metrics.json", "an eval's metrics") for d in dirs if (d / "metrics.json").is_file()]
        if not evals:
            raise ConfigError("none of these folders holds an eval run (metrics.json)")
        return detection(evals) if table == "detection" else markdown_table(*at_threshold_rows(evals))
    runs = [trial_run(d) for d in dirs if (d / "summary.json").is_file()]
    if not runs:
        raise ConfigError("none of these folders holds a trial run (summary.json)")
    if table == "scenes":
        return scenes(runs, before)
    if table == "light":
        return by_draw(runs, "light")
    if table == "bits":
        return markdown_table(*sorting_rows(runs))
    return {"runs": run_list, "proposers": proposers, "pairs": pairs}[table](runs)
