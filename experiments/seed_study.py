"""`binpick seeds`: detectors trained with several training seeds, every seed's best weights evaluated on the
same held-out test sets, and each metric reported as the mean over seeds with its 95% interval.

A study folder holds config.json (the spec: experiments/seed_study_spec.py), one training run per variant and
seed (train/VARIANT/seedK/: last.pt, best.pt, log.csv, training.png; `binpick train` resumes it) and one
evaluation per run and test set (eval/VARIANT/seedK/TEST/metrics.json, as `binpick eval` writes it).  A run
is one job: its training (resumed where it stopped), then its evaluations not yet written; `--resume`
continues a killed study job by job.  At the end: seeds.json, seeds.md and seeds.png (the figures:
experiments/seed_study_results.py; the tables: experiments/seed_study_tables.py).
"""

from __future__ import annotations

from pathlib import Path

from binpick.experiments import results
from binpick.experiments.limits import MAX_WORKERS
from binpick.experiments.seed_study_results import job_done
from binpick.experiments.seed_study_spec import SeedStudySpec, Variant, read_study_spec
from binpick.experiments.seed_study_tables import write_tables
from binpick.sim import files


def run_study(spec: SeedStudySpec, out: Path, workers: int = 1, resume: bool = False, progress: bool = True,
              device: str = "cpu") -> dict:
    """Train and evaluate every variant and seed not done yet (`workers` runs side by side, one thread each;
    the networks train on `device`, cpu or cuda[:N], and are evaluated on the CPU), then write the tables;
    returns the summary."""
    from binpick.detector import dataset
    from binpick.detector.training_run import training_device

    results.check_count(workers, "--workers", 1, MAX_WORKERS)
    training_device(device)  # a bad --device is one line before any run starts
    for root in (*spec.data, *spec.tests):
        dataset.read_splits(Path(root))
    jobs = [(spec.to_dict(), str(out), v.name, seed, device) for v in spec.variants for seed in spec.seeds]
    with files.run_lock(out), results.claimed(out, spec.to_dict(), resume, "seed study",
                                                lambda: (out / "train").exists()):
        todo = [j for j in jobs if not job_done(spec, out, _variant(spec, j[2]), j[3])]
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc=f"seed study {len(jobs)} runs",
                       unit="run")
        try:
            if workers == 1:
                finished = map(_job, todo)
            else:
                from binpick.experiments.workers import one_thread_per_worker, run_parallel

                finished = run_parallel(_job, todo, workers, one_thread_per_worker, (), "training run")
            for name, seed in finished:
                if bar:
                    bar.set_postfix_str(f"{name} seed {seed}")
                    bar.update(1)
        finally:
            if bar:
                bar.close()
        return write_tables(spec, out)


def _variant(spec: SeedStudySpec, name: str) -> Variant:
    return next(v for v in spec.variants if v.name == name)


def _job(job: tuple[dict, str, str, int, str]) -> tuple[str, int]:
    """One variant and seed: its training (resumed), then its evaluations on the test sets not yet written."""
    import torch

    from binpick.detector.yolo.train import train
    from binpick.experiments.eval_run import evaluate

    torch.set_num_threads(1)
    spec_dict, out_text, name, seed, device = job
    spec, out = SeedStudySpec.from_dict(spec_dict), Path(out_text)
    variant = _variant(spec, name)
    report = train(spec.train_config(variant, seed, out), resume=True, progress=False, device=device)
    for test in spec.tests:
        where = spec.eval_dir(out, variant, seed, test)
        if not (where / "metrics.json").is_file():
            evaluate(variant.proposer_name, Path(test), "test", where, {"weights": report["weights"]})
    return name, seed


def ship_study(out: Path, dest: Path) -> Path:
    """Copy a study's record to dest/<its name>: config.json, and of each finished run (its evaluations all
    written) its train_config.json, log.csv and training.png and each evaluation's metrics.json (no weights: the
    best seeds ship in detector/weights/); then seeds.json/md/png made from what was copied.  A run still
    training is left out."""
    import shutil

    spec = read_study_spec(out)
    target = dest / out.name
    target.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "config.json", target / "config.json")
    for v in spec.variants:
        for seed in (s for s in spec.seeds if job_done(spec, out, v, s)):
            pairs = [(spec.run_dir(out, v, seed) / n, spec.run_dir(target, v, seed) / n)
                     for n in ("train_config.json", "log.csv", "training.png")]
            pairs += [(spec.eval_dir(out, v, seed, t) / "metrics.json", spec.eval_dir(target, v, seed, t) /
                       "metrics.json") for t in spec.tests]
            for src, dst in pairs:
                if src.is_file():
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src, dst)
    write_tables(spec, target)
    return target
