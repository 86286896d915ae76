"""A trial's files: ``trial.parquet`` (columns and units from :mod:`fourarm.sim.log_schema`),
``metrics.json``, ``forces.png`` (the paper's Figure 8) and ``trial.mp4``. Every file is
written to a temporary name and renamed, so a killed run never leaves a half file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from fourarm import __version__
from fourarm.errors import SimulationError
from fourarm.params import params_to_toml
from fourarm.sim import log_schema
from fourarm.trial.result import TrialResult


def atomic_write(path: Path, write) -> None:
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
    arrays = [_arrow_column(k, np.asarray(log[k][lo:hi])) for k in names]
    return pa.Table.from_arrays(arrays, schema=_schema(names, arrays))


def _schema(names, arrays):
    """The Arrow schema of the log: each field's unit and meaning from
    :mod:`fourarm.sim.log_schema` as field metadata."""
    import pyarrow as pa

    fields = []
    for name, arr in zip(names, arrays, strict=True):
        col = log_schema.column(name)
        fields.append(pa.field(name, arr.type, metadata={"unit": col.unit,
                                                         "meaning": col.meaning}))
    return pa.schema(fields)


def write_parquet(result: TrialResult, path: Path) -> None:
    """The log as ``trial.parquet``, one row group of ``PARQUET_ROW_GROUP`` rows at a time
    (a 300 s trial's columns are never all converted at once)."""
    import pyarrow.parquet as pq

    s = result.params.sim
    meta = {
        "fourarm.config_toml": params_to_toml(result.params),
        "fourarm.version": __version__,
        "fourarm.seed": str(result.seed),
        "fourarm.strategy": result.metrics["strategy"],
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

    atomic_write(path, write)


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
    the trial, see :func:`min_max_envelope`), its falls marked."""
    m = result.metrics
    plot_forces_log(result.log, path, f"Strategy {m['strategy']}, participant "
                    f"{result.participant}, seed {result.seed} (Figure 8 analog)",
                    m.get("fall_times_s", []))


def plot_forces_log(log: dict, path: Path, title: str, fall_times_s=()) -> None:
    """Figure 8 from a trial log (the columns of :mod:`fourarm.sim.log_schema`): each arm's
    measured and desired normal force, the grasp and coordination flags; each fall a red
    line (at the time the object came to rest)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ["grasped", "coordinated"] + [f"force_{k}_{s}_n" for k in ("meas", "des")
                                          for s in ("left", "right")]
    t, log = min_max_envelope(np.asarray(log["t_s"]), {k: np.asarray(log[k]) for k in names})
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
    for k, tf in enumerate(fall_times_s):
        for ax in axes:
            ax.axvline(tf, color="tab:red", lw=1.2, alpha=0.8,
                       label="fall" if (k == 0 and ax is axes[2]) else None)
    axes[2].set_yticks([0, 0.5, 1])
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="upper right", fontsize=8)
    fig.suptitle(title.replace("$", r"\$"))  # literal text, never maths
    # fixed margins: tight_layout measures every text box, a third of the figure's cost
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.93, hspace=0.12)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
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




def read_trial_params(trial_dir: Path):
    """(Params, seed) of a recorded trial, from its ``trial.parquet`` metadata (the full
    effective configuration as TOML); ConfigError when the folder holds no readable trial."""
    import tomllib

    import pyarrow.parquet as pq

    from fourarm.errors import ConfigError
    from fourarm.params import params_from_dict

    path = Path(trial_dir) / "trial.parquet"
    try:
        meta = pq.read_schema(path).metadata or {}
        config = tomllib.loads(meta[b"fourarm.config_toml"].decode())
        seed = int(meta[b"fourarm.seed"])
    except (OSError, KeyError, ValueError) as exc:
        raise ConfigError(f"{trial_dir}: no readable trial.parquet ({type(exc).__name__})") \
            from None
    return params_from_dict(config), seed
