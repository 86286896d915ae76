"""``fourarm play``: a person in the loop. The closed loop runs at the wall clock's pace (200 Hz
control, 1 ms physics), sleeping to each deadline; an input device acts as the feet
(:mod:`fourarm.play.devices`) and MuJoCo's viewer shows the scene with the strategy's state.
A session is a trial: it writes the files of ``fourarm run`` (participant ``human:<device>``)
and its replay record.

The pace comes from a clock: :class:`WallClock` for a person, :class:`FastClock` (virtual
time: sleeping returns at once) for tests and scripted demonstrations, through the same loop.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fourarm.deadlines import DeadlineMonitor
from fourarm.errors import ConfigError
from fourarm.operator.legs import initial_leg_state, leg_constants, legs
from fourarm.operator.population import ParticipantParams
from fourarm.params import Params
from fourarm.play import devices as dv
from fourarm.strategies import safety

FRAME_RATE_HZ = 33.0  # viewer frames per second (>= 30)
MISSES_TO_STOP = 20  # deadline misses in a row that stop the robots (0.1 s at 200 Hz)


class WallClock:
    """Monotonic wall time; sleeps (no busy spin) until a deadline."""

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        dt = t - time.monotonic()
        if dt > 0:
            time.sleep(dt)


@dataclass
class FastClock:
    """Virtual time: ``sleep_until`` jumps to the deadline (a session faster than real
    time, bit-for-bit the same loop)."""

    t: float = 0.0

    def now(self) -> float:
        return self.t

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, t)


class HumanFeet:
    """The loop's operator: an input source sets each foot's equilibrium, a person's leg
    impedances (the default participant's, without motor noise: the device is exact, the
    person's own tremor is in their hand) push the platforms. ``other`` (a virtual
    participant) may drive the foot the person does not: ``human_foot`` 0, 1, or None
    (both)."""

    def __init__(self, p: Params, source, other=None, human_foot: int | None = None):
        self.p = p
        self.source = source
        self.other = other
        self.human_foot = human_foot
        self.limit = np.array(p.platform.joint_limit, dtype=float)
        self.dt = p.timing.control_dt_s
        pp = ParticipantParams()
        self.legs_c = leg_constants(pp, self.dt)
        self.legs_s = initial_leg_state()
        self.eq = np.zeros((2, 5))
        self.noise = np.zeros((2, 2, 5))
        self.name = f"human:{source.kind}"
        if other is not None:
            self.name += f"+virtual:{'left' if human_foot == 1 else 'right'}"
        self._foot = np.zeros((2, 5))

    @property
    def done(self) -> bool:
        return bool(getattr(self.source, "quit", False))

    def act(self, percept, rng=None) -> np.ndarray:
        self.eq = dv.clip_equilibrium(self.source.equilibrium(percept.t_s, self.dt, self.eq),
                                      self.limit)
        legs(self.legs_c[0], self.legs_s[0], percept.xi, percept.xi_dot, self.eq, self.noise,
             self._foot)
        foot = self._foot.copy()
        if self.other is not None:
            theirs = self.other.act(percept, rng)
            foot[1 - self.human_foot] = theirs[1 - self.human_foot]
        return foot

    def workload_proxies(self) -> dict:
        s = self.legs_s[0]
        return {"foot_effort_integral_s": float(s.effort_integral_s),
                "peak_fatigue": float(s.peak_fatigue), "mode_switches_seen": None,
                "screws_done": 0}


class KeyboardSource:
    """Held keys (a pygame window or a :class:`~fourarm.play.devices.ScriptedKeys` file)
    move the equilibria at ``KEY_RATE``; space re-centres both feet."""

    kind = "keyboard"

    def __init__(self, held, window=None):
        self.held = held  # t_s -> set of held keys
        self.window = window

    @property
    def quit(self) -> bool:
        return bool(self.window is not None and self.window.quit)

    def equilibrium(self, t_s: float, dt: float, eq: np.ndarray) -> np.ndarray:
        keys = self.held(t_s)
        centre = dv.CENTRE_KEY in keys
        if self.window is not None and self.window.centre:
            centre, self.window.centre = True, False
        if centre:
            return np.zeros_like(eq)
        return eq + dv.keyboard_rates(keys) * dt


class GamepadSource:
    kind = "gamepad"

    def __init__(self, window, limit):
        self.window, self.limit = window, limit

    @property
    def quit(self) -> bool:
        return self.window.quit

    def equilibrium(self, t_s, dt, eq):
        w = self.window
        if len(w.pads) >= 2:
            eq = dv.gamepad_equilibrium(w.pad_axes(0), 0, eq, self.limit)
            return dv.gamepad_equilibrium(w.pad_axes(1), 1, eq, self.limit)
        return dv.gamepad_equilibrium(w.pad_axes(0), w.foot, eq, self.limit)


class SpaceMouseSource:
    kind = "spacemouse"

    def __init__(self, mouse, window, limit):
        self.mouse, self.window, self.limit = mouse, window, limit

    @property
    def quit(self) -> bool:
        return self.window is not None and self.window.quit

    def equilibrium(self, t_s, dt, eq):
        self.mouse.poll()
        return dv.spacemouse_equilibrium(self.mouse.motion, self.mouse.foot, eq, self.limit)


BOTTOM_LEFT = 2  # mujoco.mjtGridPos.mjGRID_BOTTOMLEFT (the scene stays clear above)


def open_viewer(model, data, key_callback=None):
    """MuJoCo's passive viewer on the scene's ``user`` camera (the workspace from the
    person's side), without the side panels."""
    import mujoco
    import mujoco.viewer

    handle = mujoco.viewer.launch_passive(model, data, key_callback=key_callback,
                                          show_left_ui=False, show_right_ui=False)
    with handle.lock():
        handle.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        handle.cam.fixedcamid = model.camera("user").id
    return handle


def check_display() -> None:
    """One line when no display is available for a window."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError("play needs a display for its windows and none is set (DISPLAY); "
                          "on a headless machine run it under `xvfb-run -a fourarm play ...`, "
                          "or use --keys FILE --no-viewer; the 3D view uses GLFW, not "
                          "MUJOCO_GL (which only selects the offscreen renderer of --video)")


def status_text(loop, subtask: int, t_s: float) -> tuple[str, str]:
    """(left column, right column) of the overlay: mode, grasp, forces, sub-task, clock, the
    torques rendered to each platform."""
    tel = loop.telemetry
    f_m, f_d = tel.force_normal_meas_n, tel.force_normal_des_n
    tau = loop.last_tau_m
    left = "\n".join(("mode", "grasped", "F left (meas / des)", "F right (meas / des)",
                      "sub-task", "time", "tau left (N, Nm)", "tau right", "help"))
    right = "\n".join((
        tel.mode + (" (SAFE STOP)" if loop.faulted else ""), str(tel.grasped),
        f"{f_m[0]:6.1f} / {f_d[0]:6.1f} N", f"{f_m[1]:6.1f} / {f_d[1]:6.1f} N",
        f"{subtask} of 8", f"{t_s:6.1f} s",
        " ".join(f"{v:+5.1f}" for v in tau[0]), " ".join(f"{v:+5.1f}" for v in tau[1]),
        "tab (controls window)"))
    return left, right


def run_session(p: Params, loop, clock, recording=None, viewer=None, window=None,
                progress=None) -> dict:
    """Tick the loop at the clock's pace until the time limit or the person ends it, storing
    the replay keyframes in ``recording`` (:class:`fourarm.sim.replay.Recording`); the viewer
    at ``FRAME_RATE_HZ``. Returns the timing summary (``DeadlineMonitor.summary`` and the
    share of the period the loop used)."""
    from fourarm.strategies.tick import trip_records
    from fourarm.task.monitor import detect_subtasks, geometry_from_params

    dt = loop.dt
    monitor = DeadlineMonitor(dt, MISSES_TO_STOP)
    frame_every = max(1, int(1.0 / (FRAME_RATE_HZ * dt)))
    geom = geometry_from_params(p)
    subtask, busy = 1, []
    start = clock.now()
    while loop.tick_count < loop.n_ticks:
        clock.sleep_until(start + loop.tick_count * dt)
        t0 = clock.now()
        monitor.tick(t0)
        if monitor.tripped and not loop.faulted:
            trip_records(loop.state.s, safety.DEADLINE_MISSES, float(loop.tick_count * dt))
        if window is not None:
            window.poll()
        if not loop.advance(1) or loop.operator.done:
            break
        if recording is not None:
            recording.keyframe()
        k = loop.tick_count
        if k % frame_every == 0:
            if k % (frame_every * 33) == 0:  # the live sub-task, once a second
                durations, _ = detect_subtasks(loop.log.as_dict(), geom)
                subtask = min(8, 1 + sum(d is not None for d in durations))
            texts = status_text(loop, subtask, k * dt)
            if viewer is not None:
                if not viewer.is_running():
                    break
                viewer.set_texts((None, BOTTOM_LEFT, texts[0], texts[1]))
                viewer.sync()
            if window is not None:
                window.show("\n".join(f"{a:22s} {b}" for a, b in zip(
                    texts[0].splitlines(), texts[1].splitlines(), strict=True)))
                window.rumble(float(np.abs(loop.last_tau_m).max()) / 7.0)
        if progress is not None and k % 200 == 0:
            progress(k, loop.n_ticks)
        busy.append(clock.now() - t0)
    summary = monitor.summary()
    b = np.asarray(busy) / dt if busy else np.zeros(1)
    summary.update(budget_used_p50=float(np.median(b)), budget_used_p99=float(
        np.percentile(b, 99)), late_frames=int(monitor.overruns))
    return summary


def play(p: Params, out: Path, device: str = "keyboard", max_time_s: float = 300.0,
         keys: Path | None = None, viewer: bool = True, other_foot: str | None = None,
         human_foot: str = "right", fast: bool = False, seed: int = 0,
         variant: str | None = None):
    """One session into the folder ``out``. ``device`` keyboard | gamepad | spacemouse;
    ``keys`` a scripted key file instead of a live keyboard; ``other_foot='virtual'``: a
    virtual participant drives the foot the person does not (``human_foot``). Returns
    (TrialResult, timing summary)."""
    import shutil

    from fourarm.operator.participant import VirtualParticipant
    from fourarm.sim.loop import ClosedLoop
    from fourarm.sim.replay import Recording
    from fourarm.trial.folder import check_out_dir, replace_dir
    from fourarm.trial.run import trial_result, write_trial_files

    if device not in ("keyboard", "gamepad", "spacemouse"):
        raise ConfigError(f"--device {device!r}: expected keyboard, gamepad or spacemouse")
    live = keys is None
    if live or viewer:
        check_display()
    scripted = dv.ScriptedKeys.from_file(keys) if keys is not None else None
    tmp = check_out_dir(out)
    window = mouse = handle = None
    limit = np.array(p.platform.joint_limit, dtype=float)
    try:
        if live:
            window = dv.PygameInput(want_gamepad=device == "gamepad")
        if device == "spacemouse" and live:
            mouse = dv.SpaceMouse()
            source = SpaceMouseSource(mouse, window, limit)
        elif device == "gamepad" and live:
            source = GamepadSource(window, limit)
        else:
            source = KeyboardSource(scripted.held_at if scripted else
                                    (lambda _t: set(window.held)), window)
        other = None
        foot = None
        if other_foot == "virtual":
            foot = 0 if human_foot == "left" else 1
            other = VirtualParticipant(ParticipantParams(), p, seed)
        op = HumanFeet(p, source, other, foot)
        loop = ClosedLoop(p, op, seed=seed, max_time_s=max_time_s, variant=variant)
        recording = Recording(loop)
        recording.keyframe()
        if viewer:

            handle = open_viewer(loop.twin.model, loop.twin.data)
        clock = FastClock() if fast or not live and not viewer else WallClock()
        t0 = time.perf_counter()
        timing = run_session(p, loop, clock, recording, handle, window)
        wall = time.perf_counter() - t0
        result = trial_result(loop, op, p, seed, wall, recording)
        result.metrics["play_timing"] = timing
        write_trial_files(result, tmp)
        replace_dir(tmp, Path(out))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if handle is not None:
            handle.close()
            time.sleep(0.2)
        if window is not None:
            window.close()
        if mouse is not None:
            mouse.close()
    return result, timing


def timing_lines(t: dict) -> str:
    """The timing summary for the terminal."""
    return (f"ticks {t['ticks']}, overruns {t['overruns']} (longest run {t['longest_miss_run']}"
            f"), tick period p50 {t['period_p50_ms']:.2f} ms, p99 {t['period_p99_ms']:.2f} ms,"
            f" max {t['period_max_ms']:.2f} ms; the loop used {100 * t['budget_used_p50']:.0f}"
            f" % (p50) / {100 * t['budget_used_p99']:.0f} % (p99) of each period")

