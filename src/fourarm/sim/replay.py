"""Exact replay of a trial from what its physics received, without the controllers.

MuJoCo is deterministic: from the same integration state, the same ``ctrl`` and applied
forces give the same next state bit for bit. So a trial is fully reconstructed by

- its **initial integration state** (``mj_getState`` with ``mjSTATE_INTEGRATION``, after the
  F/T calibration: trial time 0),
- every tick's **inputs**: the ``ctrl`` vector and the object's applied wrench (the hands' and
  any injected disturbance), as the loop logs them just before stepping (``LoopState.inputs``),
- **keyframes**: the integration state every ``KEYFRAME_S`` of trial time, so that a viewer
  can seek without replaying from the start, and a test can check the replay against them.

``replay.npz`` beside ``trial.parquet`` holds them with the model's digest (the model is
rebuilt from the configuration stored in the Parquet file; a different build is refused).
robosuite stores its simulator states the same way for its demonstrations.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import mujoco
import numpy as np

from fourarm.errors import ConfigError
from fourarm.jit import jit
from fourarm.sim import devices
from fourarm.sim.devices import TwinArrays

REPLAY_FILE = "replay.npz"
REPLAY_FORMAT = 1
KEYFRAME_S = 2.0  # trial time between stored states (the trial's Python chunk, 2 s)
STATE_SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION)


def model_digest(model: mujoco.MjModel) -> str:
    """SHA-256 of the compiled model's binary form (``mj_saveModel``)."""
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return hashlib.sha256(buf.tobytes()).hexdigest()


def get_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The integration state of ``data`` (float64 vector)."""
    state = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, data, state, STATE_SPEC)
    return state


def set_state(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray) -> None:
    """Load an integration state into ``data`` and recompute the derived quantities (poses
    for a viewer). ``mj_forward`` overwrites the solver's warm start with its own solution, so
    the state is loaded again after it: the next ``mj_step`` then starts exactly as in the
    recorded trial."""
    state = np.asarray(state, dtype=np.float64)
    mujoco.mj_setState(model, data, state, STATE_SPEC)
    mujoco.mj_forward(model, data)
    mujoco.mj_setState(model, data, state, STATE_SPEC)


@jit
def step_inputs(tw: TwinArrays, inputs: np.ndarray, first: int, n_ticks: int) -> None:
    """Ticks ``first`` .. ``first + n_ticks - 1`` of recorded inputs: each tick's ``ctrl`` and
    object wrench, then one control period of ``mj_step`` calls (``devices.step_physics``),
    nothing else. Also the physics floor ``fourarm bench`` compares a trial against."""
    nu = tw.ctrl.shape[0]
    obj = tw.dev[0].object_body
    for k in range(first, first + n_ticks):
        for r in range(nu):
            tw.ctrl[r] = inputs[k, r]
        if obj >= 0:
            for r in range(6):
                tw.xfrc_applied[obj, r] = inputs[k, nu + r]
        devices.step_physics(tw)


class Recording:
    """What a running loop adds for its replay: call :meth:`keyframe` between ticks (at
    tick 0 and every ``KEYFRAME_S``), then :meth:`save`."""

    def __init__(self, loop):
        self.loop = loop
        self.inputs = loop.record_inputs()
        self.key_ticks: list[int] = []
        self.key_states: list[np.ndarray] = []
        self.every = max(1, int(round(KEYFRAME_S / loop.dt)))

    def keyframe(self) -> None:
        """Store the state now, if a keyframe is due (tick 0 and every ``every`` ticks)."""
        k = self.loop.tick_count
        if k % self.every == 0 and (not self.key_ticks or self.key_ticks[-1] != k):
            tw = self.loop.twin
            self.key_ticks.append(k)
            self.key_states.append(get_state(tw.model, tw.data))

    def save(self, path: Path) -> None:
        tw = self.loop.twin
        n = self.loop.log.n
        tmp = Path(path).with_name(Path(path).name + ".tmp.npz")
        np.savez(  # uncompressed: float64 controls barely compress (15 %) and zlib costs
            # 7 % of a trial's wall time
            tmp, format=np.int64(REPLAY_FORMAT), inputs=self.inputs[:n],
            key_ticks=np.array(self.key_ticks, dtype=np.int64),
            key_states=np.array(self.key_states), state_spec=np.int64(STATE_SPEC),
            substeps=np.int64(tw.substeps), control_dt_s=np.float64(self.loop.dt),
            model_sha256=np.array(model_digest(tw.model)))
        tmp.replace(path)


class Replay:
    """A recorded trial's physics, replayed exactly on a twin built from its configuration.
    ``seek(tick)`` puts the twin's data at the start of that tick (from the nearest keyframe
    before it)."""

    def __init__(self, trial_dir: Path):
        from fourarm.sim.twin import DigitalTwin
        from fourarm.trial.files import read_trial_params

        d = Path(trial_dir)
        path = d / REPLAY_FILE
        if not path.is_file():
            raise ConfigError(f"{d}: recorded without stored states (no {REPLAY_FILE}); run "
                              "the trial again with this version to replay it")
        try:
            z = np.load(path, allow_pickle=False)
            if int(z["format"]) != REPLAY_FORMAT:
                raise ValueError("format")
            self.inputs, self.key_ticks = z["inputs"], z["key_ticks"]
            self.key_states, digest = z["key_states"], str(z["model_sha256"])
        except (OSError, ValueError, KeyError) as exc:
            raise ConfigError(f"{path}: unreadable ({type(exc).__name__})") from None
        self.params, seed = read_trial_params(d)
        self.twin = DigitalTwin(self.params, seed)
        if model_digest(self.twin.model) != digest:
            raise ConfigError(f"{path}: recorded with another model build; replay it with the "
                              "fourarm version that recorded it")
        self.n_ticks = len(self.inputs)
        self.dt = self.params.timing.control_dt_s
        self.tick = 0
        self.seek(0)

    def seek(self, tick: int) -> None:
        """The state at the start of ``tick`` (0 .. n_ticks)."""
        tick = int(min(max(tick, 0), self.n_ticks))
        i = int(np.searchsorted(self.key_ticks, tick, side="right")) - 1
        tw = self.twin
        set_state(tw.model, tw.data, self.key_states[i])
        self.tick = int(self.key_ticks[i])
        self.advance(tick - self.tick)

    def advance(self, n: int) -> int:
        """Up to ``n`` ticks forward (fewer at the end); returns how many."""
        n = int(min(n, self.n_ticks - self.tick))
        if n > 0:
            tw = self.twin
            step_inputs(tw.arrays, self.inputs, self.tick, n)
            self.tick += n
            set_state(tw.model, tw.data, get_state(tw.model, tw.data))  # poses, same state
        return max(n, 0)

    def state(self) -> np.ndarray:
        return get_state(self.twin.model, self.twin.data)
