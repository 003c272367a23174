"""Run folders: one run at a time (a lock), append-only result rows (JSON Lines, a killed run loses at most the
row in flight; the file helpers are sim/files.py), and run records shipped under docs/results/."""

from __future__ import annotations

import contextlib
import gzip
import json
import shutil
from pathlib import Path

from binpick.experiments.limits import MAX_SEED
from binpick.sim.config import without_fault_events
from binpick.sim.errors import ConfigError, RunFolderError
from binpick.sim.files import read_json, read_rows, write_bytes_atomic, write_json_atomic


def check_seed(seed: int, what: str = "--seed") -> None:
    if not 0 <= seed <= MAX_SEED:
        raise RunFolderError(f"{what} must be 0-{MAX_SEED}, got {seed}")


def check_count(value: int, name: str, low: int, high: int) -> None:
    """A count option within its documented bounds, checked before any work starts."""
    if not low <= value <= high:
        raise RunFolderError(f"{name} must be {low}-{high:,}, got {value:,}")


def spec_file(text: str, shipped_in: Path, what: str) -> Path:
    """A spec argument: a file, or the name of a spec shipped in `shipped_in` (NAME.toml); `what` names the
    kind in the error, which lists the shipped ones."""
    path = Path(text)
    if path.suffix or path.exists():
        return path
    shipped = shipped_in / f"{text}.toml"
    if not shipped.is_file():
        names = sorted(p.stem for p in shipped_in.glob("*.toml"))
        raise ConfigError(f"{what} {text!r}: no such file and no shipped spec of that name; shipped: "
                          f"{', '.join(names)} (or give a path to a .toml file)")
    return shipped


def trial_rows(path: Path) -> list[dict]:
    """The rows of a trial run, each checked to be one (an int "trial" and an "outcome")."""
    rows = read_rows(path)
    for k, r in enumerate(rows, start=1):
        if not (isinstance(r, dict) and isinstance(r.get("trial"), int) and "outcome" in r):
            raise RunFolderError(f"{path} line {k} is not a trial row (it lacks 'trial' or 'outcome'); move the "
                                 "damaged file away or use a new --out folder")
    return rows


def unique_trials(rows: list[dict]) -> list[dict]:
    """The first row of every trial index, sorted by it (a row written twice counts once)."""
    seen: dict[int, dict] = {}
    for r in rows:
        seen.setdefault(r["trial"], r)
    return [seen[k] for k in sorted(seen)]


def run_trial_rows(run_dir: Path, trials: int) -> list[dict]:
    """The rows of trials 0..trials-1 of a trial run folder (as run or as shipped: run_rows), each trial once,
    by index (what a summary counts)."""
    return [r for r in unique_trials(run_rows(run_dir)) if r["trial"] < trials]


@contextlib.contextmanager
def claimed(out: Path, config: dict, resume: bool, what: str, wrote=lambda: False):
    """claim_run_folder for the duration of a run: where this run made the claim and fails before writing
    a row (a worker that cannot start, a pose the robot cannot reach), the claim is withdrawn, so that the
    corrected command is not refused as "another config" (the folder was empty: what the run left in it, such
    as a frame's images without its record, goes too).  wrote(): whether the run has written any result."""
    fresh = not (out / "config.json").exists()
    claim_run_folder(out, config, resume, what)
    try:
        yield
    except BaseException:
        if fresh and not wrote():  # the folder was empty before this run: all in it is this run's
            for sub in sorted(out.rglob("*"), key=lambda p: -len(p.parts)):
                if sub.is_dir():
                    sub.rmdir()
                elif sub.name != "run.lock":
                    sub.unlink()
        raise


def claim_run_folder(out: Path, config: dict, resume: bool, what: str) -> None:
    """Create `out` for a run of `config`, or check it holds that very run (then `resume` is
    required), and write config.json.  A folder with other files and no config is refused."""
    out.mkdir(parents=True, exist_ok=True)
    current = json.loads(json.dumps(config))  # as it reads back from config.json
    path = out / "config.json"
    if path.exists():
        old = read_json(path, f"a {what}'s config", hint="; move it away or use a new --out folder")
        if without_fault_events(old) != current:
            changed = sorted(k for k in current if old.get(k) != current[k])
            raise RunFolderError(f"{out} holds a {what} made with another config (differs in: {', '.join(changed)}); "
                                 "use a new --out folder")
        if not resume:
            raise RunFolderError(f"{out} already holds a {what}; pass --resume to continue it or use a new --out "
                                 "folder")
    elif any(p.name != "run.lock" for p in out.iterdir()):
        raise RunFolderError(f"{out} is not empty and holds no {what}; use an empty or new --out folder")
    write_json_atomic(path, current)


PROPOSER_RECORD = "proposer.json"  # in a run folder: the proposer that wrote its rows (detector.proposer.describe)


def keep_one_proposer(out: Path, description: dict, has_rows: bool) -> None:
    """A run's rows come from one proposer: out/proposer.json records the description (label, backend, training
    recipe, weights' SHA-256) of the run that wrote the first rows, and a run resumed with a proposer described
    otherwise, the same name and options with another weights file behind them, is refused.  Rows without a record
    (a folder from before it, or rebuilt from shipped rows) are checked against their summary.json where one is."""
    path, summary = out / PROPOSER_RECORD, out / "summary.json"
    if has_rows:
        recorded = read_json(path, "a run's proposer record", hint="; move it away") if path.is_file() else \
            read_json(summary, "a run's summary") if summary.is_file() else {}
        changed = [k for k in description if k in recorded and recorded[k] != description[k]]
        if changed:
            raise RunFolderError(f"{out} holds rows of another {changed[0].removeprefix('proposer_')} of this "
                                 f"proposer ({recorded[changed[0]]!r}, now {description[changed[0]]!r}: its weights "
                                 "file changed since?); use a new --out folder")
    write_json_atomic(path, description)


def packed_rows(path: Path) -> list[dict]:
    """The rows of a gzip-compressed JSON-lines file, as ship_run writes them."""
    return [json.loads(line) for line in gzip.decompress(path.read_bytes()).decode("utf-8").splitlines()
            if line.strip()]


def run_rows(run_dir: Path) -> list[dict]:
    """The rows of a trial run folder: attempts.jsonl, or attempts.jsonl.gz as shipped under docs/results/."""
    packed = run_dir / "attempts.jsonl.gz"
    if packed.is_file():
        return packed_rows(packed)
    return trial_rows(run_dir / "attempts.jsonl")


def ship_run(run_dir: Path, dest: Path) -> Path:
    """Copy a run folder's record (config.json, summary.json or metrics.json, the rows gzip-compressed with no
    timestamp, so the same rows give the same bytes; a cross-validation fold's training: fold.json, its
    train_config.json and log.csv, no weights) to dest/<its name>; returns that folder."""
    out = dest / run_dir.name
    out.mkdir(parents=True, exist_ok=True)
    for name in ("config.json", "summary.json", "metrics.json", "fold.json", "train_config.json", "log.csv"):
        if (run_dir / name).is_file():
            shutil.copyfile(run_dir / name, out / name)
    rows = run_rows(run_dir)
    if rows:
        rows = sorted(rows, key=lambda r: r["trial"])
        data = "".join(json.dumps(r, sort_keys=True) + "\n" for r in rows).encode("utf-8")
        write_bytes_atomic(out / "attempts.jsonl.gz", gzip.compress(data, compresslevel=9, mtime=0))
    return out
