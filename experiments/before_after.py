"""A change measured before and after on one machine: a snippet that prints its figures as one JSON line, run in
a process of its own against the commit before and against this tree, in turn, for a number of rounds (the
machine's speed wanders between runs; alternating spreads that over both).  The commit before is a worktree that
`import binpick` finds through BEFORE_PATH:

    git worktree add /tmp/before COMMIT_BEFORE
    mkdir -p /tmp/bp_before && ln -sfn /tmp/before /tmp/bp_before/binpick

The scripts beside the shipped measurements (docs/results/bench-*/*_ab.py) are built on it; a check that compares
one module's outputs call by call loads the commit before's copy with before_module."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

BEFORE_PATH = "/tmp/bp_before"


def environment(before: bool) -> dict:
    """The environment a measuring process runs in: offscreen EGL, and `import binpick` finding the commit before
    where `before`, else this tree."""
    return dict(os.environ, MUJOCO_GL="egl", **({"PYTHONPATH": BEFORE_PATH} if before else {}))


def before_module(relative: str) -> ModuleType:
    """One module of the commit before, loaded from its worktree's file `relative` to the package (e.g.
    "detector/footprint.py"), beside this tree's own (its imports of binpick are this tree's)."""
    spec = importlib.util.spec_from_file_location("before", Path(BEFORE_PATH) / "binpick" / relative)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def measure(code: str, before: bool):
    """The figures `code` prints (its last line of output, JSON), run on the commit before or on this tree."""
    text = subprocess.run([sys.executable, "-c", code], env=environment(before), capture_output=True, text=True,
                          check=True).stdout
    return json.loads(text.strip().splitlines()[-1])


def alternate(code: str, rounds: int, brief: Callable = lambda figures: figures) -> dict:
    """Each round: the commit before, then this tree.  Returns {"before1": figures, "after1": ..., ...}; prints
    brief(figures) of each run as it ends."""
    runs = {}
    for r in range(1, rounds + 1):
        for which in ("before", "after"):
            runs[f"{which}{r}"] = measure(code, which == "before")
            print(which, r, brief(runs[f"{which}{r}"]), flush=True)
    return runs


def main(code: str, name: str, table: Callable[[dict, int], str], brief: Callable, argv: list[str]) -> None:
    """`python SCRIPT OUT_DIR [ROUNDS]` (2 rounds by default): OUT_DIR/NAME.json (every run's figures) and
    NAME.md (table(runs, rounds)), the table printed too."""
    out, rounds = Path(argv[1]), int(argv[2]) if len(argv) > 2 else 2
    out.mkdir(parents=True, exist_ok=True)
    runs = alternate(code, rounds, brief)
    (out / f"{name}.json").write_text(json.dumps(runs, indent=1))
    (out / f"{name}.md").write_text(table(runs, rounds))
    print(table(runs, rounds))
