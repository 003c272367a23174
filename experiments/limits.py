"""The documented bounds of binpick's count options, in one place: the command line checks them while
parsing and the run functions again before any work (docs/DESIGN.md, "Bounds")."""

from __future__ import annotations

MAX_SEED = 2**32 - 1  # run seeds: 0 .. MAX_SEED (numpy's SeedSequence takes any non-negative int; one range, named)
MAX_TRIALS = 1_000_000  # trials --trials, --video
MAX_WORKERS = 64  # --workers (and at most 4 per CPU core on the command line)
MAX_FRAMES = 1_000_000  # datagen --frames
MAX_SEQUENCE_LENGTH = 300  # datagen --sequence-length: 10 s at 30 Hz
MAX_SOAK_TRIALS = 1_000_000  # bench --soak
MAX_MEASURE = 10_000  # measure --repeats, --frames
MAX_BENCH_RUNS = 10_000  # bench --trials, --scene-trials, --runs
