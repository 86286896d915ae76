"""A person in the loop (``fourarm play``) and exact replay (``fourarm replay``), issue 14."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

from fourarm.errors import ConfigError
from fourarm.params import load_params
from fourarm.play import devices as dv
from fourarm.play.session import play
from fourarm.sim.replay import Replay

KEYS = Path(__file__).parent / "data" / "uf_grasp_lift.keys"
LIMIT = np.array(load_params().platform.joint_limit)

# ------------------------------------------------------------------ device mappings


def test_keyboard_rates_per_foot_and_dof():
    r = dv.keyboard_rates({"w", "l", "e"})
    assert r[0, 1] == pytest.approx(0.1) and r[1, 0] == pytest.approx(0.1)
    assert r[0, 3] == pytest.approx(math.radians(30))
    assert np.count_nonzero(r) == 3
    assert not dv.keyboard_rates({"w", "s"}).any()  # opposite keys cancel
    assert not dv.keyboard_rates({"escape", "x"}).any()
    # every DoF of both feet has a key pair
    pairs = {(f, d) for f, d, _ in dv.KEYMAP.values()}
    assert pairs == {(f, d) for f in range(2) for d in range(5)}


def test_gamepad_axes_to_one_foot():
    axes = [0.5, -1.0, -1.0, 0.25, 0.5, 1.0]  # left stick right+up, right stick, RT full
    eq = dv.gamepad_equilibrium(axes, 1, np.full((2, 5), 0.01), LIMIT)
    np.testing.assert_allclose(eq[1], np.array((0.5, 1.0, -0.5, 0.25, 1.0)) * LIMIT)
    np.testing.assert_array_equal(eq[0], 0.01)  # the other foot keeps its command
    rest = dv.gamepad_equilibrium([0.03, -0.02, -1.0, 0.0, 0.05, -1.0], 0, np.zeros((2, 5)),
                                  LIMIT)
    assert not rest.any()  # dead zone, triggers at rest


def test_spacemouse_axes_to_one_foot():
    eq = dv.spacemouse_equilibrium([350, -175, 300, 35, 0, -700], 0, np.zeros((2, 5)), LIMIT)
    np.testing.assert_allclose(eq[0], np.array((1.0, -0.5, 0.1, 0.0, -1.0)) * LIMIT)
    assert not eq[1].any()


def test_scripted_keys(tmp_path):
    f = tmp_path / "k.keys"
    f.write_text("# a comment\n0.0 w down\n0.5 D down\n1.0 w up\n")
    s = dv.ScriptedKeys.from_file(f)
    assert s.held_at(0.2) == {"w"} and s.held_at(0.7) == {"w", "d"} and s.held_at(2) == {"d"}
    f.write_text("0.0 w sideways\n")
    with pytest.raises(ConfigError, match="line 1"):
        dv.ScriptedKeys.from_file(f)


# ------------------------------------------------------------------ the play loop


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    out = tmp_path_factory.mktemp("play") / "session"
    result, timing = play(load_params(strategy="U+F"), out, keys=KEYS, viewer=False,
                          fast=True, max_time_s=20.0)
    return out, result, timing


def test_a_key_stream_grasps_and_lifts_in_uf(played):
    out, result, timing = played
    m = json.loads((out / "metrics.json").read_text())
    assert m["participant"] == "human:keyboard"
    grasp, lift = m["subtask_times_s"][:2]  # sub-tasks 1 (grasp) and 2 (lift, in front)
    assert grasp is not None and lift is not None and 0 < grasp + lift < 20.0
    assert m["falls"] == 0 and not m["faulted"]
    assert timing["ticks"] == 4000 and timing["overruns"] == 0
    for f in ("trial.parquet", "metrics.json", "forces.png", "replay.npz", "manifest.json"):
        assert (out / f).is_file()


def _physics(model, data):
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    s = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, s, spec)
    return s


def test_replay_reconstructs_the_recorded_states_exactly(played):
    out, result, _ = played
    rp = Replay(out)
    rec = result.recording
    model, ref = rp.twin.model, mujoco.MjData(rp.twin.model)
    rp.seek(0)
    assert len(rec.key_ticks) >= 10
    for k, state in zip(rec.key_ticks, rec.key_states, strict=True):
        rp.advance(k - rp.tick)
        mujoco.mj_setState(model, ref, state, int(mujoco.mjtState.mjSTATE_INTEGRATION))
        assert np.max(np.abs(_physics(model, rp.twin.data) - _physics(model, ref))) == 0.0
    # and the object where the log saw it: a row is logged before its tick's physics, with
    # the poses of the last substep's forward pass (1 ms earlier): within 1 mm
    rp.advance(rp.n_ticks - 1 - rp.tick)
    obj = rp.twin.model.body("object").id
    logged = np.array([result.log[f"object_{a}"][-1] for a in "xyz"])
    assert np.max(np.abs(rp.twin.data.xpos[obj] - logged)) < 1e-3
    # seeking backwards and forwards lands on the same state
    rp.seek(1234)
    a = _physics(model, rp.twin.data)
    rp.seek(3000)
    rp.seek(1234)
    assert np.array_equal(a, _physics(model, rp.twin.data))


def test_replay_of_a_trial_without_states_is_one_line(played, tmp_path):
    out, _, _ = played
    old = tmp_path / "old"
    shutil.copytree(out, old)
    (old / "replay.npz").unlink()
    r = subprocess.run([sys.executable, "-m", "fourarm", "replay", str(old), "--video",
                        str(tmp_path / "v.mp4")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "without stored states" in r.stderr
    assert "Traceback" not in r.stderr


def test_replay_to_mp4_has_the_expected_frames(played, tmp_path):
    out, result, _ = played
    try:
        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8).close()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"no offscreen OpenGL here ({exc})")
    import imageio.v3 as iio

    from fourarm.play.replay import video

    rp = Replay(out)
    n = video(rp, tmp_path / "t.mp4")
    assert n == rp.n_ticks // 8 + 1  # 25 fps: a frame every 8 ticks, first and last
    frames = sum(1 for _ in iio.imiter(tmp_path / "t.mp4"))
    assert frames == n


# ------------------------------------------------------------------ displays and devices


def test_play_without_a_display_is_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "fourarm", "play", "--strategy", "U",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       timeout=120, env=env)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "xvfb-run" in r.stderr and "MUJOCO_GL" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def _xvfb(tmp_path):
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (.ci/run installs it where it can)")
    fb = tmp_path / "fb"
    fb.mkdir()
    for n in range(90, 120):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            break
    proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1024x768x24", "-fbdir",
                             str(fb), "-nolisten", "tcp"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    return proc, f":{n}", fb / "Xvfb_screen0"


def _xwd_rgb(path: Path) -> np.ndarray:
    """The RGB image of an XWD file (Xvfb's -fbdir frame buffer, 32 bits per pixel)."""
    b = path.read_bytes()
    h = np.frombuffer(b[:100], dtype=">u4")
    size, ncolors, width, height, bpl = int(h[0]), int(h[19]), int(h[4]), int(h[5]), int(h[12])
    off = size + 12 * ncolors
    px = np.frombuffer(b[off:off + bpl * height], dtype=np.uint8).reshape(height, bpl)
    img = px[:, :width * 4].reshape(height, width, 4)
    return img[:, :, [2, 1, 0]] if int(h[7]) == 0 else img[:, :, [1, 2, 3]]


def test_the_viewer_under_xvfb_shows_the_scene(tmp_path):
    proc, display, screen = _xvfb(tmp_path)
    try:
        env = {**os.environ, "DISPLAY": display}
        env.pop("MUJOCO_GL", None)
        cmd = [sys.executable, "-m", "fourarm", "play", "--strategy", "U+F", "--keys",
               str(KEYS), "--max-time-s", "4", "--out", str(tmp_path / "o")]
        run = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
        time.sleep(3.0)
        img = _xwd_rgb(screen)
        out, err = run.communicate(timeout=120)
        assert run.returncode == 0, err[-2000:]
        r, g, b = (img[:, :, c].astype(int) for c in range(3))
        yellow = (r > 170) & (g > 140) & (b < 90)  # the object
        blue = (b > 170) & (r < 110) & (g > 90)  # the palms
        assert yellow.sum() > 100 and blue.sum() > 20, (yellow.sum(), blue.sum())
        assert "tick period p50" in out
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_an_absent_device_is_named_with_what_was_found(tmp_path):
    proc, display, _ = _xvfb(tmp_path)
    try:
        env = {**os.environ, "DISPLAY": display, "SDL_VIDEODRIVER": "x11"}
        for device in ("gamepad", "spacemouse"):
            r = subprocess.run([sys.executable, "-m", "fourarm", "play", "--strategy", "C",
                                "--device", device, "--out", str(tmp_path / device)],
                               capture_output=True, text=True, timeout=120, env=env)
            assert r.returncode == 2 and f"--device {device}: no" in r.stderr, r.stderr
            assert "found:" in r.stderr and "Traceback" not in r.stderr
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_the_other_foot_can_be_a_virtual_participants(tmp_path):
    result, _ = play(load_params(strategy="C+F"), tmp_path / "o", keys=KEYS, viewer=False,
                     fast=True, max_time_s=3.0, other_foot="virtual", human_foot="right")
    assert result.metrics["participant"] == "human:keyboard+virtual:left"
    left = np.abs(np.array([result.log[f"foot_left_{k}"] for k in range(1, 6)]))
    assert left.max() > 1.0  # the virtual participant's leg pushes the left platform


def test_replay_writes_a_rerun_recording(played, tmp_path):
    out, _, _ = played
    r = subprocess.run([sys.executable, "-m", "fourarm", "replay", str(out), "--rerun",
                        str(tmp_path / "t.rrd")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-1500:]
    assert (tmp_path / "t.rrd").stat().st_size > 10_000


def test_the_replay_viewer_under_xvfb_shows_the_scene(played, tmp_path):
    out, _, _ = played
    proc, display, screen = _xvfb(tmp_path)
    try:
        env = {**os.environ, "DISPLAY": display}
        env.pop("MUJOCO_GL", None)
        run = subprocess.Popen([sys.executable, "-m", "fourarm", "replay", str(out),
                                "--viewer"], env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
        time.sleep(4.0)
        img = _xwd_rgb(screen)
        assert run.poll() is None, run.stderr.read()[-1500:]
        run.terminate()
        run.wait(timeout=30)
        r, g, b = (img[:, :, c].astype(int) for c in range(3))
        assert ((r > 170) & (g > 140) & (b < 90)).sum() > 100  # the object
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_missed_deadlines_in_a_row_stop_the_robots(tmp_path):
    """A clock that always wakes 10 ms late: every tick misses its deadline; 20 in a row trip
    the safe stop, and the session is a faulted trial."""
    from fourarm.play.session import FastClock, HumanFeet, KeyboardSource, run_session
    from fourarm.sim.loop import ClosedLoop
    from fourarm.sim.replay import Recording

    class LateClock(FastClock):
        def sleep_until(self, t):
            self.t = max(self.t, t) + 0.010

    p = load_params(strategy="U")
    scripted = dv.ScriptedKeys.from_file(KEYS)
    loop = ClosedLoop(p, HumanFeet(p, KeyboardSource(scripted.held_at)), max_time_s=1.0)
    timing = run_session(p, loop, LateClock(), Recording(loop))
    assert timing["tripped"] and timing["overruns"] >= 20
    assert loop.faulted and loop.fault_reason == "control deadlines missed in a row"
