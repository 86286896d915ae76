"""Run a study: every trial of the design, in parallel, atomically, resumable.

- **Whole trials.** Each trial is written into a temporary sibling ``trials/.<key>.tmp-<pid>/``
  with a manifest of its files' digests last, then renamed over ``trials/<key>/`` as a whole
  (:mod:`fourarm.trial.folder`): a study killed at any moment leaves complete trials and
  temporary folders that ``--resume`` discards. A trial that raises is recorded as
  ``trials/<key>/failed.json`` (error and traceback) the same way and does not stop the study.
- **Nothing unverified is trusted.** ``--resume`` (and ``metrics.csv``) use a trial only when
  its manifest matches its spec and every file's digest; any other trial is run again, with
  one line saying why.
- **One writer.** A study holds ``.lock`` (an advisory ``flock``, released by the kernel when
  its holder dies, so a stale lock is recognised by construction); a second process on the same
  folder stops with one line.
- **Interruption.** The workers ignore SIGINT and die with their parent (``PR_SET_PDEATHSIG``
  on Linux, a watch on the parent elsewhere); on Ctrl-C the study kills them, cancels what is
  queued, removes the temporary folders and stops (:class:`StudyInterrupted`), resumable.
- ``metrics.csv`` holds only deterministic fields (no wall times), so a resumed study ends with
  exactly the files of an uninterrupted one.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import sys
import threading
import time
import traceback
from dataclasses import asdict
from pathlib import Path

from fourarm.errors import ConfigError, FourArmError
from fourarm.progress import progress_bar
from fourarm.study.design import (
    BASELINE,
    METRIC_COLUMNS,
    Conditions,
    TrialSpec,
    make_design,
    write_design,
)
from fourarm.trial.folder import (
    read_json,
    replace_dir,
    stale_siblings,
    verify_trial,
)

RAY_CONNECT_TIMEOUT_S = 5.0  # a cluster that does not answer within this is unreachable


class StudyInterrupted(FourArmError):
    """The study was stopped (Ctrl-C): finished trials are kept, ``--resume`` continues."""



def trial_complete(trial_dir: Path, spec: TrialSpec | None = None) -> bool:
    """The folder holds a verified, complete trial (of ``spec``, if given)."""
    return verify_trial(trial_dir, None if spec is None else asdict(spec)) == ""


def _peak_rss_mb() -> float:
    """This process's peak resident memory so far (MB)."""
    import resource
    import sys

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KB on Linux, bytes on macOS
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def run_one(spec_dict: dict, out_dir: str, max_time_s: float, population: dict) -> dict:
    """Worker: one trial into its folder (atomic, with its manifest). Returns a small status
    dict (with the worker's peak resident memory so far)."""
    from fourarm.operator.population import draw_population
    from fourarm.params import load_params
    from fourarm.trial.run import run_trial_to_dir

    spec = TrialSpec(**spec_dict)
    final = Path(out_dir) / "trials" / spec.key
    try:
        pp = draw_population(population["n"], population["seed"])[spec.participant_index]
        p = with_condition(load_params(strategy=spec.strategy), spec)
        r = run_trial_to_dir(p, final, seed=spec.seed, participant=pp, max_time_s=max_time_s,
                             spec=asdict(spec))
        return {"key": spec.key, "status": "ok", "wall_s": r.wall_s,
                "faulted": bool(r.metrics.get("faulted")), "peak_rss_mb": _peak_rss_mb()}
    except Exception as exc:  # noqa: BLE001 - a crashed trial is data, not the end of a study
        tmp = final.parent / f".{final.name}.failed-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        (tmp / "failed.json").write_text(json.dumps({
            "key": spec.key, "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc()}, indent=2) + "\n")
        replace_dir(tmp, final)
        return {"key": spec.key, "status": "failed", "error": str(exc),
                "peak_rss_mb": _peak_rss_mb()}


def with_condition(p, spec: TrialSpec):
    """``p`` with the trial's network delay (each way) and passivity layer."""
    import dataclasses

    return dataclasses.replace(
        p, delay=dataclasses.replace(p.delay, platform_to_robot_s=spec.delay_s,
                                     robot_to_platform_s=spec.delay_s),
        passivity=dataclasses.replace(p.passivity, energy_tanks=spec.tanks))


def _worker_init(parent_pid: int) -> None:
    """A study worker: Ctrl-C is the parent's to handle, and the worker dies with its parent
    (no orphan keeps writing into a study)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before the death signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


class StudyLock:
    """``out/.lock`` held with ``flock`` for the life of the study. The kernel releases it
    when its process dies: a lock file left by a killed study is stale and taken over."""

    def __init__(self, out: Path):
        self.path = Path(out) / ".lock"
        self.fd: int | None = None

    def __enter__(self) -> StudyLock:
        import fcntl

        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(self.fd, 200).decode("utf-8", "replace").strip() or "?"
            os.close(self.fd)
            self.fd = None
            raise ConfigError(f"--out {self.path.parent}: another fourarm study is writing it "
                              f"({holder}); wait for it to finish or stop it") from None
        os.ftruncate(self.fd, 0)
        os.write(self.fd, f"pid {os.getpid()} on {socket.gethostname()} since "
                          f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode())
        return self

    def __exit__(self, *exc) -> None:
        if self.fd is not None:
            os.close(self.fd)  # releases the flock
            self.fd = None


def check_ray_address(address: str) -> None:
    """Before anything is written: 'local', 'auto', or HOST:PORT (optionally ray://) that
    answers a TCP connection within RAY_CONNECT_TIMEOUT_S; else ConfigError (one line)."""
    if address in ("local", "auto"):
        return
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError(f"--ray {address!r}: expected 'local' or HOST:PORT of a Ray cluster")
    try:
        socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise ConfigError(f"--ray {address}: no Ray cluster answers there "
                          f"({exc.strerror or exc}); nothing was written") from None


def run_study(out: Path, n_participants: int = 12, strategies: list[str] | None = None,
              seed: int = 0, workers: int | None = None, ray_address: str | None = None,
              resume: bool = False, training: bool = False, max_time_s: float = 300.0,
              progress: bool = True, analyse: bool = True,
              conditions: Conditions = BASELINE) -> dict:
    """Run (or with ``resume`` continue) the study in ``out``; see the module docstring.
    Raises ConfigError before writing anything for a bad folder, an unreachable Ray cluster
    or another study's lock, and StudyInterrupted on Ctrl-C."""
    from fourarm.params import STRATEGIES

    strategies = strategies or list(STRATEGIES)
    out = Path(out)
    config = {"participants": n_participants, "strategies": strategies, "seed": seed,
              "training": training, "max_time_s": max_time_s,
              "delays": [float(d) for d in conditions.delays],
              "tanks": [bool(t) for t in conditions.tanks]}
    if ray_address is not None:
        check_ray_address(ray_address)
    for parent in [out, *out.parents]:
        if parent.exists() and not parent.is_dir():
            raise ConfigError(f"--out {out}: {'is' if parent == out else 'lies under'} a "
                              "file; give a folder")
    cfg_path = out / "study.json"
    if not cfg_path.exists() and resume and out.exists() and any(out.iterdir()):
        raise ConfigError(f"--resume: {out} holds no study.json")
    try:
        (out / "trials").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    with StudyLock(out):
        _check_config(cfg_path, config, resume, out)
        return _run_locked(out, config, cfg_path, workers, ray_address, progress, analyse)


def _check_config(cfg_path: Path, config: dict, resume: bool, out: Path) -> None:
    """A study already in ``out`` must be resumed, with the same configuration."""
    if not cfg_path.exists():
        return
    old, why = read_json(cfg_path)
    if why or not isinstance(old, dict):
        raise ConfigError(f"--out {out}: study.json is damaged ({why or 'not an object'}); "
                          "move it away to start a new study there")
    if not resume:
        raise ConfigError(f"--out {out}: a study is already there; use --resume to continue "
                          "it or choose another folder")
    defaults = {"delays": [0.0], "tanks": [False]}  # studies from before these existed
    if {k: old.get(k, defaults.get(k)) for k in config} != config:
        raise ConfigError(f"--resume: the study in {out} was started with {old}, "
                          f"not {config}")


def _run_locked(out: Path, config: dict, cfg_path: Path, workers: int | None,
                ray_address: str | None, progress: bool, analyse: bool) -> dict:
    from fourarm.jit import ensure_fresh_caches
    from fourarm.operator.population import MODEL_NAME, MODEL_VERSION

    if not cfg_path.exists():
        tmp = cfg_path.with_name("study.json.tmp")
        tmp.write_text(json.dumps({**config, "participant_model": MODEL_NAME,
                                   "participant_model_version": MODEL_VERSION},
                                  indent=2) + "\n")
        os.replace(tmp, cfg_path)
    ensure_fresh_caches()  # here, once, before the workers load the compiled code
    specs = make_design(config["participants"], config["strategies"], config["seed"],
                        config["training"], Conditions(config["delays"], config["tanks"]))
    write_design(specs, out / "design.csv")
    trials = out / "trials"
    for tmp in stale_siblings(trials):
        shutil.rmtree(tmp, ignore_errors=True)
    todo = []
    for s in specs:
        why = verify_trial(trials / s.key, asdict(s))
        if why:
            todo.append(s)
            if why != "not run":
                print(f"trial {s.key}: run again ({why})", file=sys.stderr)
    population = {"n": config["participants"], "seed": config["seed"]}
    t0 = time.monotonic()
    bar = progress_bar("trials")
    done = len(specs) - len(todo)
    failed = 0
    worker_rss = 0.0
    if progress:
        bar(done, len(specs), f"{done}/{len(specs)} failed {failed}")
    args = [(asdict(s), str(out), config["max_time_s"], population) for s in todo]

    def finished(r: dict) -> None:
        """One trial's result: counts, the workers' memory, the progress bar."""
        nonlocal done, failed, worker_rss
        failed += r["status"] != "ok"
        worker_rss = max(worker_rss, r.get("peak_rss_mb", 0.0))
        done += 1
        if progress:
            bar(done, len(specs), f"{done}/{len(specs)} failed {failed}")

    try:
        if ray_address is not None:
            _run_ray(args, ray_address, workers, finished)
        else:
            _run_pool(args, workers, finished)
    except KeyboardInterrupt:
        for tmp in stale_siblings(trials):
            shutil.rmtree(tmp, ignore_errors=True)
        raise StudyInterrupted(
            f"interrupted: {done} of {len(specs)} trials done and kept; continue with "
            f"--resume") from None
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


def _run_pool(args: list, workers: int | None, tick) -> None:
    """The trials in local worker processes; on Ctrl-C the workers are killed at once and
    nothing queued starts."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1,
                               initializer=_worker_init, initargs=(os.getpid(),))
    try:
        futures = [pool.submit(run_one, *a) for a in args]
        for f in as_completed(futures):
            tick(f.result())
    except BaseException:
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.kill()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


def _run_ray(args: list, address: str, workers: int | None, tick) -> list[dict]:
    import ray

    started_here = False
    if not ray.is_initialized():
        if address == "local":
            # no dashboard; Ray's token authentication is on by default (Ray cannot be bound
            # to loopback only: docs/reliability.md, "Ray and the network")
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
    row["faulted"] = bool(m.get("faulted", False))  # the robots went to a safe stop
    row["delay_s"], row["tanks"] = spec.delay_s, spec.tanks
    e = m.get("control_energy_j", {})
    for port in ("robots", "platforms"):
        for way in ("out", "in"):
            row[f"energy_{port}_{way}_j"] = e.get(f"{port}_{way}_j")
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
        if trial_complete(d, s):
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
