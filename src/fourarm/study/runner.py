"""Run a study: every trial of the design, in parallel, atomically, resumable.

Each trial runs into ``trials/<key>.tmp-<pid>/`` and is renamed to ``trials/<key>/`` only once
all its files are written, so a study killed at any moment leaves either a complete trial or a
temporary folder that ``--resume`` discards. A trial that raises is recorded as
``trials/<key>/failed.json`` (error and traceback) and does not stop the study; ``--resume``
runs it again. ``metrics.csv`` holds only deterministic fields (no wall times), so a resumed
study ends with exactly the files of an uninterrupted one.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import time
import traceback
from dataclasses import asdict
from pathlib import Path

from fourarm.errors import ConfigError
from fourarm.progress import progress_bar
from fourarm.study.design import TrialSpec, make_design, write_design

METRIC_COLUMNS = (
    ["participant", "strategy", "order", "seed", "subtasks_completed"]
    + [f"efficiency_{k}" for k in range(1, 9)]
    + [f"subtask_time_{k}_s" for k in range(1, 9)]
    + ["falls", "total_time_s", "success", "force_mean_left_n", "force_mean_right_n",
       "force_std_left_n", "force_std_right_n", "foot_effort_integral_s", "peak_fatigue",
       "mode_switches_seen"]
)


def trial_complete(trial_dir: Path) -> bool:
    return (trial_dir / "metrics.json").exists() and not (trial_dir / "failed.json").exists()


def _peak_rss_mb() -> float:
    """This process's peak resident memory so far (MB)."""
    import resource
    import sys

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KB on Linux, bytes on macOS
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def run_one(spec_dict: dict, out_dir: str, max_time_s: float, population: dict) -> dict:
    """Worker: one trial into its folder (atomic). Returns a small status dict (with the
    worker's peak resident memory so far)."""
    from fourarm.operator.population import draw_population
    from fourarm.params import load_params
    from fourarm.trial.run import run_trial_to_dir

    spec = TrialSpec(**spec_dict)
    trials = Path(out_dir) / "trials"
    final = trials / spec.key
    tmp = trials / f"{spec.key}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        pp = draw_population(population["n"], population["seed"])[spec.participant_index]
        p = load_params(strategy=spec.strategy)
        r = run_trial_to_dir(p, tmp, seed=spec.seed, participant=pp, max_time_s=max_time_s)
        (tmp / "spec.json").write_text(json.dumps(asdict(spec)) + "\n")
        shutil.rmtree(final, ignore_errors=True)
        os.replace(tmp, final)
        return {"key": spec.key, "status": "ok", "wall_s": r.wall_s,
                "peak_rss_mb": _peak_rss_mb()}
    except Exception as exc:  # noqa: BLE001 - a crashed trial is data, not the end of a study
        shutil.rmtree(tmp, ignore_errors=True)
        final.mkdir(parents=True, exist_ok=True)
        (final / "failed.json").write_text(json.dumps({
            "key": spec.key, "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc()}, indent=2) + "\n")
        return {"key": spec.key, "status": "failed", "error": str(exc),
                "peak_rss_mb": _peak_rss_mb()}


def run_study(out: Path, n_participants: int = 12, strategies: list[str] | None = None,
              seed: int = 0, workers: int | None = None, ray_address: str | None = None,
              resume: bool = False, training: bool = False, max_time_s: float = 300.0,
              progress: bool = True, analyse: bool = True) -> dict:
    from fourarm.params import STRATEGIES

    strategies = strategies or list(STRATEGIES)
    out = Path(out)
    config = {"participants": n_participants, "strategies": strategies, "seed": seed,
              "training": training, "max_time_s": max_time_s}
    cfg_path = out / "study.json"
    if cfg_path.exists():
        old = json.loads(cfg_path.read_text())
        if not resume:
            raise ConfigError(f"--out {out}: a study is already there; use --resume to continue "
                              "it or choose another folder")
        if {k: old.get(k) for k in config} != config:
            raise ConfigError(f"--resume: the study in {out} was started with {old}, "
                              f"not {config}")
    elif resume and out.exists() and any(out.iterdir()):
        raise ConfigError(f"--resume: {out} holds no study.json")
    (out / "trials").mkdir(parents=True, exist_ok=True)
    from fourarm.operator.population import MODEL_NAME, MODEL_VERSION

    if not cfg_path.exists():
        cfg_path.write_text(json.dumps({**config, "participant_model": MODEL_NAME,
                                        "participant_model_version": MODEL_VERSION},
                                       indent=2) + "\n")
    from fourarm.jit import ensure_fresh_caches

    ensure_fresh_caches()  # here, once, before the workers load the compiled code
    specs = make_design(n_participants, strategies, seed, training)
    write_design(specs, out / "design.csv")
    for tmp in (out / "trials").glob("*.tmp-*"):
        shutil.rmtree(tmp, ignore_errors=True)
    todo = [s for s in specs if not trial_complete(out / "trials" / s.key)]
    population = {"n": n_participants, "seed": seed}
    t0 = time.monotonic()
    bar = progress_bar("trials")
    done = len(specs) - len(todo)
    failed = 0
    worker_rss = 0.0
    if progress:
        bar(done, len(specs), f"{done}/{len(specs)} failed {failed}")
    args = [(asdict(s), str(out), max_time_s, population) for s in todo]

    def finished(r: dict) -> None:
        """One trial's result: counts, the workers' memory, the progress bar."""
        nonlocal done, failed, worker_rss
        failed += r["status"] != "ok"
        worker_rss = max(worker_rss, r.get("peak_rss_mb", 0.0))
        done += 1
        if progress:
            bar(done, len(specs), f"{done}/{len(specs)} failed {failed}")

    if ray_address is not None:
        _run_ray(args, ray_address, workers, finished)
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
            futures = [pool.submit(run_one, *a) for a in args]
            for f in as_completed(futures):
                finished(f.result())
    rows = collect_metrics(out, specs)
    summary = {"trials": len(specs), "run": len(todo), "failed": failed, "rows": len(rows),
               "wall_s": time.monotonic() - t0, "worker_peak_rss_mb": worker_rss,
               "workers": workers or (None if ray_address else os.cpu_count())}
    # how the last run went (not part of the study's results: wall times vary)
    (out / "run_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if analyse:
        from fourarm.study.report import build_report

        build_report(out)
    return summary


def _run_ray(args: list, address: str, workers: int | None, tick) -> list[dict]:
    import ray

    started_here = False
    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False,
                     log_to_driver=False)
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        started_here = True
    try:
        remote = ray.remote(run_one)
        pending = [remote.remote(*a) for a in args]
        results = []
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for r in ray.get(ready):
                results.append(r)
                tick(r)
        return results
    finally:
        if started_here:
            ray.shutdown()


def _flat(m: dict, spec: TrialSpec) -> dict:
    w = m.get("workload_proxies", {})
    row = {"participant": spec.participant, "strategy": spec.strategy, "order": spec.order,
           "seed": spec.seed, "subtasks_completed": m["subtasks_completed"],
           "falls": m["falls"], "total_time_s": m["total_time_s"], "success": m["success"]}
    for k in range(8):
        row[f"efficiency_{k + 1}"] = m["efficiency"][k]
        row[f"subtask_time_{k + 1}_s"] = m["subtask_times_s"][k]
    for stat in ("mean", "std"):
        for side in ("left", "right"):
            row[f"force_{stat}_{side}_n"] = m[f"force_{stat}_n"][side]
    for k in ("foot_effort_integral_s", "peak_fatigue", "mode_switches_seen"):
        row[k] = w.get(k)
    return row


def collect_metrics(out: Path, specs: list[TrialSpec] | None = None) -> list[dict]:
    """Write metrics.csv and metrics.parquet (one row per scored trial, design order)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    if specs is None:
        from fourarm.study.design import TrialSpec as TS

        specs = [TS(**json.loads(p.read_text()))
                 for p in sorted((out / "trials").glob("*/spec.json"))]
    rows = []
    for s in sorted((s for s in specs if not s.training), key=lambda s: (s.participant,
                                                                        s.order)):
        d = out / "trials" / s.key
        if trial_complete(d):
            rows.append(_flat(json.loads((d / "metrics.json").read_text()), s))
    tmp = out / "metrics.csv.tmp"
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=METRIC_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r[k] is None else (f"{r[k]:.10g}" if isinstance(r[k], float)
                                                     else r[k])) for k in METRIC_COLUMNS})
    tmp.replace(out / "metrics.csv")
    table = pa.table({k: [r[k] for r in rows] for k in METRIC_COLUMNS})
    pq.write_table(table, out / "metrics.parquet.tmp")
    (out / "metrics.parquet.tmp").replace(out / "metrics.parquet")
    return rows
