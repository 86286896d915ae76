"""One 4A trial end to end, and its files (``shared/docs/interfaces.md``).

``run_trial`` runs the closed loop and returns the log and metrics; ``run_trial_to_dir`` also
writes ``trial.parquet`` (with the configuration, version, seed and base poses in its
metadata), ``metrics.json``, ``forces.png`` and, with ``video``, ``trial.mp4``. Every file is
written to a temporary name and renamed, so a killed run never leaves a half file.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fourarm import __version__
from fourarm.errors import SimulationError
from fourarm.params import STRATEGIES, Params, params_to_toml
from fourarm.progress import progress_bar
from fourarm.sim.loop import ClosedLoop
from fourarm.task.metrics import trial_metrics
from fourarm.task.monitor import current_subtask, detect_subtasks, geometry_from_params


@dataclass
class TrialResult:
    params: Params
    seed: int
    participant: str
    log: dict
    metrics: dict
    wall_s: float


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
              frame_every: int = 0, on_loop=None) -> TrialResult:
    """Run one trial; stop at ``max_time_s`` or when the 8 sub-tasks are done.
    ``on_loop(loop)`` is called once the loop is built, before the first tick
    (instrumentation: ``fourarm bench`` records the physics inputs there)."""
    op = make_operator(participant, p, seed)
    loop = ClosedLoop(p, op, seed=seed, max_time_s=max_time_s)
    if on_loop is not None:
        on_loop(loop)
    participant = getattr(op, "name", str(participant))
    show = progress_bar(f"{p.strategy:>3}") if progress else None
    t0 = time.perf_counter()
    framing = frame_callback is not None and frame_every > 0
    next_frame = 0  # a frame after ticks 0, frame_every, 2 frame_every, ... (0-based)
    while loop.tick_count < loop.n_ticks:
        stop = min(loop.n_ticks, loop.tick_count + 400)
        if framing:
            stop = min(stop, next_frame + 1)
        loop.advance(stop - loop.tick_count)
        if getattr(op, "done", False):
            break
        if framing and loop.tick_count == next_frame + 1:
            frame_callback(loop)
            next_frame += frame_every
        if show:
            show(loop.tick_count, loop.n_ticks)
    if show:
        show(loop.n_ticks, loop.n_ticks)
    wall = time.perf_counter() - t0
    log = loop.log.as_dict()
    geom = geometry_from_params(p)
    durations, falls = detect_subtasks(log, geom)
    log["subtask"] = current_subtask(durations, log["t_s"])
    m = {"strategy": p.strategy, "participant": participant, "seed": seed}
    m.update(trial_metrics(durations, falls, log))
    if hasattr(op, "workload_proxies"):
        m["workload_proxies"] = op.workload_proxies()
    m["sim_time_s"] = loop.tick_count * p.timing.control_dt_s
    m["wall_time_s"] = wall
    return TrialResult(p, seed, participant, log, m, wall)


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


PARQUET_ROW_GROUP = 16384  # rows per row group: written one at a time (bounded memory)


def _arrow_column(name: str, v: np.ndarray):
    """One log column as an Arrow array built from its buffers: ``pa.array`` would import
    pandas (~0.4 s and ~50 MB in every trial worker). ``t_s`` and integer columns keep their
    type, booleans stay booleans, strings stay strings, other signals become float32 (1e-7
    relative precision: sub-micrometre on positions)."""
    import pyarrow as pa

    n = len(v)
    if name == "mode" or v.dtype.kind in "OU":
        names, index = np.unique(np.asarray(v, dtype=str), return_inverse=True)
        encoded = [x.encode() for x in names]
        offsets = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.array([len(e) for e in encoded], dtype=np.int32)[index], out=offsets[1:])
        data = b"".join(encoded[i] for i in index)
        return pa.Array.from_buffers(pa.string(), n, [None, pa.py_buffer(offsets),
                                                       pa.py_buffer(data)])
    if v.dtype.kind == "b":
        bits = np.packbits(np.ascontiguousarray(v, dtype=bool), bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), n, [None, pa.py_buffer(bits)])
    if v.dtype.kind in "iu":
        arr = np.ascontiguousarray(v, dtype=np.int64)
        return pa.Array.from_buffers(pa.int64(), n, [None, pa.py_buffer(arr)])
    if name == "t_s":
        arr = np.ascontiguousarray(v, dtype=np.float64)
        return pa.Array.from_buffers(pa.float64(), n, [None, pa.py_buffer(arr)])
    arr = np.ascontiguousarray(v, dtype=np.float32)
    return pa.Array.from_buffers(pa.float32(), n, [None, pa.py_buffer(arr)])


def _arrow_chunk(log: dict, lo: int, hi: int):
    import pyarrow as pa

    names = list(log)
    return pa.Table.from_arrays([_arrow_column(k, np.asarray(log[k][lo:hi])) for k in names],
                                names=names)


def write_parquet(result: TrialResult, path: Path) -> None:
    """The log as ``trial.parquet``, one row group of ``PARQUET_ROW_GROUP`` rows at a time
    (a 300 s trial's columns are never all converted at once)."""
    import pyarrow.parquet as pq

    s = result.params.sim
    meta = {
        "fourarm.config_toml": params_to_toml(result.params),
        "fourarm.version": __version__,
        "fourarm.seed": str(result.seed),
        "fourarm.strategy": result.params.strategy,
        "fourarm.participant": result.participant,
        "base_pose_world_left": json.dumps(list(s.base_pose_world_left)),
        "base_pose_world_right": json.dumps(list(s.base_pose_world_right)),
    }
    n = len(result.log["t_s"])
    first = _arrow_chunk(result.log, 0, min(n, PARQUET_ROW_GROUP))
    schema = first.schema.with_metadata(meta)
    # dictionary encoding only where values repeat (the string columns): on float signals it
    # costs time and memory and falls back to plain encoding anyway
    strings = [f.name for f in schema if str(f.type) == "string"]

    def write(tmp: Path) -> None:
        with pq.ParquetWriter(tmp, schema, compression="zstd", use_dictionary=strings) as w:
            w.write_table(first.replace_schema_metadata(meta))
            for lo in range(PARQUET_ROW_GROUP, n, PARQUET_ROW_GROUP):
                chunk = _arrow_chunk(result.log, lo, min(n, lo + PARQUET_ROW_GROUP))
                w.write_table(chunk.replace_schema_metadata(meta))

    _atomic_write(path, write)


def min_max_envelope(t: np.ndarray, signals: dict, bins: int = 1200):
    """Each signal reduced to its minimum and maximum per time bin, in time order (2 points
    per bin): what a ~1000-pixel-wide line shows, peaks kept, at a fraction of the drawing
    cost of every 5 ms sample. Returns (t, {name: values}); short logs are returned as
    they are."""
    n = len(t)
    if n <= 2 * bins:
        return t, signals
    edges = np.linspace(0, n, bins + 1).astype(int)
    starts = edges[:-1]
    out = {}
    for k, y in signals.items():
        y = np.asarray(y, dtype=float)
        lo = np.minimum.reduceat(y, starts)
        hi = np.maximum.reduceat(y, starts)
        out[k] = np.column_stack((lo, hi)).ravel()
    tb = np.column_stack((t[starts], t[np.maximum(edges[1:] - 1, starts)])).ravel()
    return tb, out


def plot_forces(result: TrialResult, path: Path) -> None:
    """The paper's Figure 8 for this trial (signals drawn as min/max envelopes per 1/1200 of
    the trial, see :func:`min_max_envelope`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ["grasped", "coordinated"] + [f"force_{k}_{s}_n" for k in ("meas", "des")
                                          for s in ("left", "right")]
    t, log = min_max_envelope(result.log["t_s"], {k: result.log[k] for k in names})
    fig, axes = plt.subplots(3, 1, figsize=(9, 6), sharex=True,
                             gridspec_kw={"height_ratios": [3, 3, 1]})
    for ax, side, c in ((axes[0], "left", "tab:orange"), (axes[1], "right", "tab:blue")):
        tag = side[0].upper()
        ax.plot(t, log[f"force_meas_{side}_n"], color=c, label=f"measured ({tag})")
        ax.plot(t, log[f"force_des_{side}_n"], "--", color="k", label=f"desired ({tag})")
        ax.set_ylabel("normal force [N]")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[2].fill_between(t, 0, log["grasped"].astype(float), step="pre", alpha=0.5,
                         label="object grasped", color="tab:green")
    axes[2].plot(t, 0.5 * log["coordinated"].astype(float), color="tab:purple",
                 label="coordinated (0.5)")
    axes[2].set_yticks([0, 0.5, 1])
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"Strategy {result.params.strategy}, participant {result.participant}, "
                 f"seed {result.seed} (Figure 8 analog)")
    # fixed margins: tight_layout measures every text box, a third of the figure's cost
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.93, hspace=0.12)
    _atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)


class VideoWriter:
    """Offscreen MuJoCo frames to an MP4 (imageio-ffmpeg); raises SimulationError without GL.

    The renderer is made from the running loop's model at the first frame."""

    def __init__(self, path: Path, fps: int = 25):
        import imageio.v2 as imageio

        self.tmp = path.with_name(path.name + ".tmp.mp4")
        self.path = path
        self.renderer = None
        self.writer = imageio.get_writer(self.tmp, fps=fps, codec="libx264", quality=6)

    def __call__(self, loop) -> None:
        if self.renderer is None:
            import mujoco

            try:
                self.renderer = mujoco.Renderer(loop.twin.model, height=480, width=640)
            except Exception as exc:  # noqa: BLE001 - any GL failure means: no video here
                raise SimulationError(
                    f"--video needs an OpenGL context (try MUJOCO_GL=egl or osmesa): {exc}"
                ) from None
        self.renderer.update_scene(loop.twin.data, camera="user")
        self.writer.append_data(self.renderer.render())

    def close(self, ok: bool = True) -> None:
        """Finish the file (renamed into place only when the trial went through)."""
        self.writer.close()
        if ok and self.renderer is not None and self.tmp.exists():
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)


def run_trial_to_dir(p: Params, out: Path, seed: int = 0, participant: str = "default",
                     max_time_s: float = 300.0, video: bool = False,
                     progress: bool = False, rerun: bool = False,
                     on_loop=None) -> TrialResult:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    vw = None
    cb, every = None, 0
    if video:
        vw = VideoWriter(out / "trial.mp4")
        cb, every = vw, int(round(1.0 / (25 * p.timing.control_dt_s)))
    try:
        result = run_trial(p, seed, participant, max_time_s, progress, cb, every, on_loop)
    except BaseException:
        if vw is not None:
            vw.close(ok=False)
        raise
    if vw is not None:
        vw.close()
    write_parquet(result, out / "trial.parquet")
    _atomic_write(out / "metrics.json",
                  lambda t: t.write_text(json.dumps(result.metrics, indent=2) + "\n"))
    plot_forces(result, out / "forces.png")
    if rerun:
        from fourarm.sim.recording import write_rerun

        write_rerun(result, out / "trial.rrd")
    return result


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
