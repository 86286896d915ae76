"""``fourarm replay DIR``: a recorded trial (``fourarm run``, ``play`` or a study's) shown
again from its stored states (:class:`fourarm.sim.replay.Replay`, exact), in MuJoCo's viewer
at real time with pause and seek, as an MP4 (offscreen rendering), or as a Rerun recording.
"""

from __future__ import annotations

import time
from pathlib import Path
from types import SimpleNamespace

from fourarm.sim.replay import Replay

SEEK_S = 5.0
# GLFW key codes of the viewer's key callback
KEY_SPACE, KEY_RIGHT, KEY_LEFT, KEY_HOME = 32, 262, 263, 268


def video(rp: Replay, path: Path, fps: int = 25) -> int:
    """The whole trial as an MP4 at ``fps`` (one frame every 1 / fps of trial time). Returns
    the number of frames."""
    from fourarm.trial.files import VideoWriter

    every = max(1, int(round(1.0 / (fps * rp.dt))))
    vw = VideoWriter(Path(path), fps=fps)
    frames = 0
    try:
        rp.seek(0)
        while True:
            vw(rp)
            frames += 1
            if rp.advance(every) < every:
                break
    except BaseException:
        vw.close(ok=False)
        raise
    vw.close()
    return frames


def viewer(rp: Replay) -> None:
    """Real-time replay in MuJoCo's viewer: space pauses, the arrows seek by SEEK_S, Home
    restarts; closing the window ends it."""
    from fourarm.play.session import BOTTOM_LEFT, open_viewer

    state = {"paused": False, "seek": 0}

    def key(code: int) -> None:
        if code == KEY_SPACE:
            state["paused"] = not state["paused"]
        elif code in (KEY_RIGHT, KEY_LEFT):
            state["seek"] += int(SEEK_S / rp.dt) * (1 if code == KEY_RIGHT else -1)
        elif code == KEY_HOME:
            state["seek"] = -rp.tick

    frame_ticks = max(1, int(1.0 / (30.0 * rp.dt)))
    with open_viewer(rp.twin.model, rp.twin.data, key) as v:
        next_t = time.monotonic()
        while v.is_running():
            if state["seek"]:
                with v.lock():
                    rp.seek(rp.tick + state["seek"])
                state["seek"] = 0
            if not state["paused"] and rp.tick < rp.n_ticks:
                with v.lock():
                    rp.advance(frame_ticks)
            v.set_texts((None, BOTTOM_LEFT, "time\nstate\nkeys", f"{rp.tick * rp.dt:7.2f} s\n"
                         + ("paused" if state["paused"] else "playing")
                         + "\nspace pause, arrows seek 5 s, Home restart"))
            v.sync()
            next_t += frame_ticks * rp.dt
            time.sleep(max(0.0, next_t - time.monotonic()))


def rerun_file(trial_dir: Path, path: Path) -> None:
    """The trial's Rerun recording (3D scene and signals) from its log."""
    import pyarrow.parquet as pq

    from fourarm.sim.recording import write_rerun
    from fourarm.trial.files import read_trial_params

    params, seed = read_trial_params(trial_dir)
    table = pq.read_table(Path(trial_dir) / "trial.parquet")
    log = {name: table.column(name).to_numpy(zero_copy_only=False)
           for name in table.column_names}
    write_rerun(SimpleNamespace(log=log, params=params, seed=seed), Path(path))
