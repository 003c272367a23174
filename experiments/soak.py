"""`binpick bench --soak N`: N oracle trials across every scene with faults injected, to show that nothing
crashes, no row is lost or counted twice, and worker memory stays flat.

Faults: each trial's settling blows up with probability `fault_rate` (FaultConfig.settle_blowup, drawn from
the trial seed, so which trials blow up is known in advance: each must be SIM_INVALID), and after each row
a worker process is killed from outside (SIGKILL) with probability `kill_rate`; the run ends with
WorkerDied and the soak resumes it, as a user would with --resume.  Anything else that stops a run is a
crash.  Worker memory: the resident set (VmRSS of /proc/PID/status) of every worker process, sampled by the
parent as rows arrive.  Everything is appended to soak/events.jsonl, so a killed soak resumes (`--resume`).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np

from binpick.controllers.judge import Outcome
from binpick.experiments import results
from binpick.experiments.limits import MAX_SOAK_TRIALS, MAX_WORKERS
from binpick.experiments.report import markdown_table
from binpick.experiments.trials import TrialSpec, run_trials
from binpick.experiments.workers import IN_FLIGHT_PER_WORKER
from binpick.sim import files
from binpick.sim.config import SCENES, FaultConfig, scene_config
from binpick.sim.errors import ConfigError, WorkerDied

MONITOR_PERIOD_S = 0.5


def soak_specs(trials: int, seed: int, fault_rate: float, scene_ids=tuple(SCENES)) -> list[tuple[TrialSpec, int]]:
    """(spec, trials) per scene: the oracle on each scene (default: every registered one) with the fault,
    `trials` shared out (the first scenes get one more where it does not divide)."""
    share, extra = divmod(trials, len(scene_ids))
    out = []
    for k, scene_id in enumerate(scene_ids):
        config = dataclasses.replace(scene_config(scene_id), fault=FaultConfig(settle_blowup=fault_rate))
        n = share + (k < extra)
        if n:
            out.append((TrialSpec(scene=scene_id, scene_config=config, proposer="oracle", seed=seed), n))
    return out


def worker_pids(parent: int) -> list[int]:
    """Pids of the spawned worker processes of `parent` (not multiprocessing's resource tracker)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:  # ended meanwhile
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == parent and b"spawn_main" in cmdline:
            pids.append(int(entry.name))
    return sorted(pids)


def rss_mb(pid: int) -> float | None:
    """Resident set of a process, MB (None once it has ended)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


class _Monitor(threading.Thread):
    """While one run goes: samples worker memory as rows arrive and kills a worker at the drawn row counts."""

    def __init__(self, rows_path: Path, rng: np.random.Generator, kill_rate: float, trials: int,
                 workers: int) -> None:
        """trials, workers: the run's; a worker is killed only while trials remain that were not yet handed
        to the pool (near the end the pool shuts down, and a kill there would test the soak, not binpick)."""
        super().__init__(daemon=True)
        self.rows_path, self.rng, self.kill_rate = rows_path, rng, kill_rate
        self.last_kill_row = trials - IN_FLIGHT_PER_WORKER * workers
        self.stop_event = threading.Event()
        self.memory: dict[int, dict] = {}  # pid -> first/last/max sample, rows seen
        self.kills: list[dict] = []
        self.start_rows = self.rows()
        self.next_kill = self._draw_kill(self.start_rows)

    def rows(self) -> int:
        """Rows in the run's attempts.jsonl now."""
        try:
            with open(self.rows_path, "rb") as f:
                return f.read().count(b"\n")
        except FileNotFoundError:
            return 0

    def _draw_kill(self, rows: int) -> float:
        return rows + self.rng.geometric(self.kill_rate) if self.kill_rate > 0 else float("inf")

    def run(self) -> None:
        parent, seen = os.getpid(), self.start_rows
        while not self.stop_event.wait(MONITOR_PERIOD_S):
            rows = self.rows()
            if rows == seen:
                continue
            pids = worker_pids(parent)
            for pid in pids:
                mb = rss_mb(pid)
                if mb is None:
                    continue
                m = self.memory.setdefault(pid, {"pid": pid, "first_mb": mb, "first_rows": rows, "max_mb": mb})
                m.update(last_mb=mb, last_rows=rows, max_mb=max(m["max_mb"], mb))
            seen = rows
            if self.next_kill <= rows < self.last_kill_row:
                if pids:
                    pid = int(self.rng.choice(pids))
                    os.kill(pid, signal.SIGKILL)
                    self.kills.append({"pid": pid, "rows": rows})
                self.next_kill = self._draw_kill(rows)

    def stop(self) -> None:
        self.stop_event.set()
        self.join()


def _commit() -> str:
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_soak(out: Path, trials: int, seed: int = 0, fault_rate: float = 0.01, kill_rate: float = 0.002,
             workers: int = 2, resume: bool = False, progress: bool = True, scene_ids=tuple(SCENES)) -> dict:
    """Run the soak into `out` (runs/SCENE/ per scene, events.jsonl), then write soak.json and soak.md."""
    results.check_count(trials, "--soak", 1, MAX_SOAK_TRIALS)
    results.check_count(workers, "--workers", 2, MAX_WORKERS)  # kills need worker processes
    results.check_seed(seed)
    for name, rate in (("--fault-rate", fault_rate), ("--kill-rate", kill_rate)):
        if not 0.0 <= rate <= 0.5:  # NaN fails too
            raise ConfigError(f"{name} must be a probability in [0, 0.5], got {rate}")
    config = {"soak_trials": trials, "seed": seed, "fault_rate": fault_rate, "kill_rate": kill_rate,
              "scenes": list(scene_ids)}
    events = out / "events.jsonl"
    with files.run_lock(out), results.claimed(out, config, resume, "soak", events.exists):
        specs = soak_specs(trials, seed, fault_rate, tuple(scene_ids))
        segment = sum(1 for e in files.read_rows(events) if e.get("kind") == "segment")
        for spec, n in specs:
            run_dir = out / "runs" / spec.scene
            while True:
                rng = np.random.default_rng([seed, segment, 0x50A])  # kill draws: their own stream per segment
                monitor = _Monitor(run_dir / "attempts.jsonl", rng, kill_rate, n, workers)
                t0 = time.time()
                monitor.start()
                error = None
                try:
                    run_trials(spec, n, run_dir, workers=workers, resume=True, progress=progress)
                except Exception as e:  # an injected kill (WorkerDied), else a crash: recorded, on to the next scene
                    error = e
                finally:
                    monitor.stop()
                killed = bool(monitor.kills)
                crash = None if error is None or (isinstance(error, WorkerDied) and killed) else \
                    f"{type(error).__name__}: {error}"
                files.append_row(events, {"kind": "segment", "segment": segment, "scene": spec.scene,
                                          "commit": _commit(), "wall_s": time.time() - t0,
                                          "rows_before": monitor.start_rows, "rows_after": monitor.rows(),
                                          "kills": monitor.kills, "crash": crash,
                                          "memory": sorted(monitor.memory.values(), key=lambda m: m["pid"])})
                segment += 1
                if error is None or crash is not None:
                    break
        return write_soak_report(out, specs, kill_rate, workers)


def write_soak_report(out: Path, specs: list[tuple[TrialSpec, int]], kill_rate: float, workers: int) -> dict:
    """soak.json / soak.md from the run folders' rows and events.jsonl."""
    events = [e for e in files.read_rows(out / "events.jsonl") if e.get("kind") == "segment"]
    table, totals = [], dict(trials=0, rows=0, lost=0, duplicated=0, injected=0, sim_invalid=0,
                             uninjected_invalid=0, missed_faults=0, kills=0, crashes=0)
    memory_rows = []
    for spec, n in specs:
        rows = [r for r in results.trial_rows(out / "runs" / spec.scene / "attempts.jsonl") if r["trial"] < n]
        unique = results.unique_trials(rows)
        injected = {i for i in range(n) if spec.scene_config.fault.settle_blows_up(spec.trial_seed(i))}
        invalid = {r["trial"] for r in unique if r["outcome"] == Outcome.SIM_INVALID.value}
        own = [e for e in events if e["scene"] == spec.scene]
        fair = [r for r in unique if r["trial"] not in injected]
        row = dict(scene=spec.scene, trials=n, rows=len(rows), lost=n - len(unique), duplicated=len(rows) - len(unique),
                   injected=len(injected), sim_invalid=len(invalid), uninjected_invalid=len(invalid - injected),
                   missed_faults=len(injected - invalid), kills=sum(len(e["kills"]) for e in own),
                   crashes=sum(e["crash"] is not None for e in own),
                   success=float(np.mean([r["success"] for r in fair])) if fair else float("nan"),
                   seconds_per_trial=float(np.mean([r["wall_s"] for r in unique])) if unique else float("nan"))
        table.append(row)
        for k in totals:
            totals[k] += row[k]
        for e in own:
            for m in e["memory"]:
                if "last_mb" in m:
                    memory_rows.append(dict(scene=spec.scene, segment=e["segment"],
                                            rows=m["last_rows"] - m["first_rows"],
                                            **{k: m[k] for k in ("first_mb", "last_mb", "max_mb")}))
    longest = max(memory_rows, key=lambda m: m["rows"], default=None)
    summary = dict(totals, workers=workers, kill_rate=kill_rate, scenes=table,
                   crash_messages=[e["crash"] for e in events if e["crash"]],
                   commits=sorted({e["commit"] for e in events}),
                   memory_growth_mb_max=max((m["last_mb"] - m["first_mb"] for m in memory_rows), default=float("nan")),
                   longest_worker=longest, memory=memory_rows)
    files.write_json_atomic(out / "soak.json", summary)
    cols = ["scene", "trials", "rows", "lost", "duplicated", "injected", "sim_invalid", "uninjected_invalid",
            "missed_faults", "kills", "crashes", "success", "seconds_per_trial"]
    body = [[r[c] if not isinstance(r[c], float) else f"{r[c]:.3f}" for c in cols] for r in table]
    body.append(["all", *[totals[c] for c in cols[1:11]], "", ""])
    lines = ["# binpick soak", "", markdown_table(cols, body), ""]
    if longest is not None:
        lines.append(f"Worker memory (VmRSS): largest growth over one worker's life "
                     f"{summary['memory_growth_mb_max']:+.1f} MB; the longest-lived worker ({longest['scene']}, "
                     f"{longest['rows']} rows) went {longest['first_mb']:.0f} -> {longest['last_mb']:.0f} MB "
                     f"(max {longest['max_mb']:.0f} MB).")
    lines.append(f"Crashes: {totals['crashes']}" + "".join(f"\n- {m}" for m in summary["crash_messages"]))
    summary["markdown"] = "\n".join(lines) + "\n"
    files.write_text_atomic(out / "soak.md", summary["markdown"])
    return summary
