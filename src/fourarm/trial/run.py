"""One 4A trial end to end: the twin's closed loop, an operator and the task monitor composed
(``shared/docs/interfaces.md``).

``run_trial`` runs the closed loop and returns the log and metrics; ``run_trial_to_dir`` also
writes the trial's files (:mod:`fourarm.trial.files`).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from fourarm.jit import ensure_fresh_caches
from fourarm.params import STRATEGIES, Params
from fourarm.progress import progress_bar
from fourarm.sim.loop import ClosedLoop
from fourarm.sim.replay import REPLAY_FILE, Recording
from fourarm.task.metrics import control_energy, trial_metrics
from fourarm.task.monitor import (
    current_subtask,
    detect_subtasks,
    fall_times,
    geometry_from_params,
)
from fourarm.trial.drive import driver_for
from fourarm.trial.files import VideoWriter, atomic_write, plot_forces, write_parquet
from fourarm.trial.folder import check_out_dir, replace_dir, write_manifest
from fourarm.trial.result import TrialResult

CHUNK_S = 2.0  # ticks run between two looks from Python (progress, done, safe stop)


def make_operator(name, p: Params, seed: int = 0):
    """'scripted' (test driver), 'default' (the typical virtual participant), a TOML file of
    participant parameters, or a ParticipantParams."""
    from fourarm.operator.participant import VirtualParticipant
    from fourarm.operator.population import ParticipantParams, load_participant
    from fourarm.operator.scripted import ScriptedOperator

    if isinstance(name, ParticipantParams):
        return VirtualParticipant(name, p, seed)
    if name == "scripted":
        return ScriptedOperator(p)
    return VirtualParticipant(load_participant(name), p, seed)


def run_trial(p: Params, seed: int = 0, participant: str = "default",
              max_time_s: float = 300.0, progress: bool = False, frame_callback=None,
              frame_every: int = 0, on_loop=None, *, variant: str | None = None
              ) -> TrialResult:
    """Run one trial; stop at ``max_time_s``, when the 8 sub-tasks are done, or within 2 s
    (one chunk of ticks) of a safe stop (then ``metrics['faulted']`` and its reason).
    ``on_loop(loop)`` is called once the loop is built, before the first tick
    (instrumentation: ``fourarm bench`` records the physics inputs there). ``variant``: a
    registered strategy (:mod:`fourarm.strategies.registry`) built on ``p.strategy``."""
    op = make_operator(participant, p, seed)
    loop = ClosedLoop(p, op, seed=seed, max_time_s=max_time_s, driver=driver_for(op),
                      variant=variant)
    recording = Recording(loop) if p.sim.record_replay else None
    if on_loop is not None:
        on_loop(loop)
    show = progress_bar(f"{p.strategy:>3}") if progress else None
    t0 = time.perf_counter()
    framing = frame_callback is not None and frame_every > 0
    next_frame = 0  # a frame after ticks 0, frame_every, 2 frame_every, ... (0-based)
    chunk = max(1, int(round(CHUNK_S / p.timing.control_dt_s)))
    while loop.tick_count < loop.n_ticks:
        if recording is not None:
            recording.keyframe()
        stop = min(loop.n_ticks, loop.tick_count + chunk)
        if framing:
            stop = min(stop, next_frame + 1)
        loop.advance(stop - loop.tick_count)
        if getattr(op, "done", False) or loop.faulted:
            break
        if framing and loop.tick_count == next_frame + 1:
            frame_callback(loop)
            next_frame += frame_every
        if show:
            show(loop.tick_count, loop.n_ticks)
    if show:
        show(loop.n_ticks, loop.n_ticks)
    return trial_result(loop, op, p, seed, time.perf_counter() - t0, recording,
                        name=getattr(op, "name", str(participant)))


def trial_result(loop: ClosedLoop, op, p: Params, seed: int, wall: float,
                 recording=None, name: str | None = None) -> TrialResult:
    """The metrics of a finished loop (sub-tasks and falls from the task monitor, safety,
    workload proxies) as a :class:`TrialResult`; the same for ``run``, a study and ``play``."""
    participant = name or getattr(op, "name", "operator")
    log = loop.log.as_dict()
    geom = geometry_from_params(p)
    durations, falls = detect_subtasks(log, geom)
    log["subtask"] = current_subtask(durations, log["t_s"])
    m = {"strategy": loop.strategy.name, "participant": participant, "seed": seed}
    m.update(trial_metrics(durations, falls, log))
    m["fall_times_s"] = fall_times(log, geom)  # when each counted fall came to rest
    if hasattr(op, "workload_proxies"):
        m["workload_proxies"] = op.workload_proxies()
    m.update(safety_metrics(log, loop))
    m["control_energy_j"] = control_energy(log, p.timing.control_dt_s)
    m["sim_time_s"] = loop.tick_count * p.timing.control_dt_s
    m["wall_time_s"] = wall
    return TrialResult(p, seed, participant, log, m, wall, recording)


def safety_metrics(log: dict, loop: ClosedLoop) -> dict:
    """What the safety layer did: ticks held by reason (``holds``), whether the robots went
    to a safe stop (``faulted``), why and when."""
    reasons, counts = np.unique(np.asarray(log["hold_reason"], dtype=str), return_counts=True)
    holds = {str(r): int(c) for r, c in zip(reasons, counts, strict=True) if r}
    fault_t = float(loop.state.s[0].fault_t_s)
    return {"holds": holds, "hold_ticks": int(sum(holds.values())),
            "faulted": loop.faulted, "fault_reason": loop.fault_reason,
            "fault_t_s": fault_t if loop.faulted else None}


def run_trial_to_dir(p: Params, out: Path, seed: int = 0, participant: str = "default",
                     max_time_s: float = 300.0, video: bool = False,
                     progress: bool = False, rerun: bool = False,
                     on_loop=None, *, variant: str | None = None,
                     spec: dict | None = None, mcap: bool = False) -> TrialResult:
    """Run one trial into the folder ``out`` (:mod:`fourarm.trial.folder`): the path and the
    participant are checked before anything runs; the files are written into a temporary
    sibling, with ``spec.json`` (a study's trial spec, if given) and the manifest last, and
    the folder replaces ``out`` as a whole. ``mcap``: also ``trial.mcap`` (ROS 2 schemas,
    :mod:`fourarm.bridge.mcap_log`)."""
    from fourarm.operator.population import load_participant

    out = Path(out)
    if isinstance(participant, str) and participant not in ("default", "scripted"):
        participant = load_participant(participant)  # a bad file fails here, nothing written
    tmp = check_out_dir(out)
    vw = None
    try:
        cb, every = None, 0
        if video:
            vw = VideoWriter(tmp / "trial.mp4")
            cb, every = vw, int(round(1.0 / (25 * p.timing.control_dt_s)))
        result = run_trial(p, seed, participant, max_time_s, progress, cb, every, on_loop,
                           variant=variant)
        if vw is not None:
            vw.close()
            vw = None
        if mcap:
            from fourarm.bridge.mcap_log import write_mcap

            write_mcap(result.log, tmp / "trial.mcap")
        write_trial_files(result, tmp, spec, rerun)
        replace_dir(tmp, out)
    except BaseException:
        if vw is not None:
            vw.close(ok=False)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return result


def write_trial_files(result: TrialResult, folder: Path, spec: dict | None = None,
                      rerun: bool = False) -> None:
    """A trial's files into ``folder``: the log, the metrics, Figure 8, the replay record
    (``replay.npz``), optionally the Rerun recording and the study spec, the manifest last."""
    folder = Path(folder)
    write_parquet(result, folder / "trial.parquet")
    atomic_write(folder / "metrics.json",
                 lambda t: t.write_text(json.dumps(result.metrics, indent=2) + "\n"))
    plot_forces(result, folder / "forces.png")
    if result.recording is not None:
        result.recording.save(folder / REPLAY_FILE)
    if rerun:
        from fourarm.sim.recording import write_rerun

        write_rerun(result, folder / "trial.rrd")
    if spec is not None:
        (folder / "spec.json").write_text(json.dumps(spec) + "\n")
    write_manifest(folder, spec, len(result.log["t_s"]))


def _demo_one(args):
    from fourarm.params import load_params

    strategy, out, seed, max_time_s = args
    p = load_params(strategy=strategy)
    return run_trial_to_dir(p, Path(out) / strategy, seed=seed,
                            max_time_s=max_time_s).metrics


def run_demo(out: Path, seed: int = 0, max_time_s: float = 300.0, progress: bool = True,
             workers: int | None = None):
    """All four strategies for the default virtual participant, in parallel processes; a
    comparison table on the terminal; each trial's files under out/<strategy>/."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ensure_fresh_caches()  # here, once, before the workers load the compiled code
    workers = workers or min(len(STRATEGIES), os.cpu_count() or 1)
    jobs = [(s, str(out), seed, max_time_s) for s in STRATEGIES]
    rows: dict[str, dict] = {}
    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(_demo_one, j): j[0] for j in jobs}
        for f in as_completed(futures):
            rows[futures[f]] = f.result()
            if progress:
                sys.stderr.write(f"  {futures[f]:>3} done ({len(rows)}/{len(jobs)}, "
                                 f"{time.monotonic() - t0:.0f} s)\n")
    ordered = [rows[s] for s in STRATEGIES]
    print(format_table(ordered))
    return ordered


def format_table(rows: list[dict]) -> str:
    def fmt(v):
        return "-" if v is None else f"{v:.1f}"

    head = (f"{'strategy':>8} {'sub-tasks':>9} {'falls':>5} {'success':>7} {'time s':>7} "
            f"{'F_L mean':>8} {'F_L std':>7} {'F_R mean':>8} {'F_R std':>7} "
            f"{'effort*':>7} {'fatigue*':>8}")
    lines = [head, "-" * len(head)]
    for m in rows:
        w = m.get("workload_proxies", {})
        lines.append(
            f"{m['strategy']:>8} {m['subtasks_completed']:>9d} {m['falls']:>5d} "
            f"{m['success']:>7.3f} {m['total_time_s']:>7.1f} "
            f"{fmt(m['force_mean_n']['left']):>8} {fmt(m['force_std_n']['left']):>7} "
            f"{fmt(m['force_mean_n']['right']):>8} {fmt(m['force_std_n']['right']):>7} "
            f"{w.get('foot_effort_integral_s', float('nan')):>7.1f} "
            f"{w.get('peak_fatigue', float('nan')):>8.2f}")
    who = rows[0]["participant"] if rows else "?"
    lines.append(f"Participant: {who} (a virtual participant: a model of a person, not data). "
                 "* workload proxies: integrated foot activation (s), peak fatigue (fraction of "
                 "capacity lost).")
    return "\n".join(lines)
