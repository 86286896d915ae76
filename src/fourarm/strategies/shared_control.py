"""The four shared-control strategies U, U+F, C, C+F (§2.4-2.7, Figure 4), behind the
hardware-facing call.

One tick serves all four (:func:`fourarm.strategies.tick.tick`): two flags, force assistance
(U+F, C+F) and coordination assistance (C, C+F), as in the authors' code. A
:class:`SharedControl` holds only constants; every tick is ``step(state, observation, dt_s)``
-> ``(new_state, command, telemetry)`` with the state passed in and out explicitly (the tick
runs on a copy), so the same inputs give the same outputs bit for bit, on the digital twin or
on hardware. The closed loop calls the same tick on its own state in place.
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.jit import as_record, ensure_fresh_caches, specialized
from fourarm.params.model import Params
from fourarm.strategies import arm
from fourarm.strategies.state import (
    COORDINATED,
    MODE_NAMES,
    RELEASED,
    StrategyState,
    TickOutput,
    copy_record,
    empty_output,
    empty_sensed,
    initial_state,
)
from fourarm.strategies.tick import tick
from fourarm.strategies.types import Command, Observation, Telemetry

_OBS_FIELDS = ("palm_position_m", "palm_velocity_m_s", "palm_quat_wxyz", "palm_angvel_rad_s",
               "palm_force_n", "xi", "xi_dot")


class SharedControl:
    """Constants of one strategy; ``step`` is a pure function of (state, observation, dt)."""

    def __init__(self, params: Params, variant: str | None = None):
        """``variant``: a registered strategy name (:mod:`fourarm.strategies.registry`);
        default ``params.strategy``."""
        from fourarm.strategies.registry import constants_for

        ensure_fresh_caches()
        self.params = params
        self.name = variant or params.strategy
        self.constants = as_record(constants_for(params, variant))[0]  # one record
        self._tick = None  # the tick specialized to this strategy's argument types

    def initial_state(self) -> StrategyState:
        """State before the first tick: individual control, empty grasp window."""
        return initial_state(self.constants)

    def _missing_or_stale(self, obs: Observation) -> str:
        """'' unless a reading is missing or stale, or the time is not finite (the compiled
        tick checks every value itself: finite, unit quaternions)."""
        for name in _OBS_FIELDS:
            if getattr(obs, name) is None:
                return f"missing {name}"
        if not math.isfinite(obs.t_s):
            return "non-finite t_s"
        if obs.sample_t_s is not None:
            age = obs.t_s - np.asarray(obs.sample_t_s, dtype=float)
            if not np.isfinite(age).all() or (age > self.params.timing.sensor_max_age_s).any():
                return "stale sample"
        return ""

    @staticmethod
    def _invalid_reason(obs: Observation) -> str:
        """Why the compiled tick held: the first non-finite reading, or a non-unit
        quaternion."""
        for name in _OBS_FIELDS:
            if not np.isfinite(getattr(obs, name)).all():
                return f"non-finite {name}"
        return "non-unit palm_quat_wxyz"

    @staticmethod
    def _sensed(obs: Observation) -> np.record:
        """The readings of ``obs`` as a :class:`Sensed` record (a missing one as zeros)."""
        x = empty_sensed()
        for name in _OBS_FIELDS:
            a = getattr(obs, name)
            if a is not None:
                x[name] = a
        return x

    def step(self, state: StrategyState, obs: Observation, dt_s: float):
        """One control tick. Returns (new_state, Command, Telemetry); ``state`` is not
        changed. A missing, non-finite or stale sample holds (zero desired motion, damping
        only) and says why in ``Telemetry.hold_reason``."""
        new = copy_record(state)
        out = empty_output()
        reason = self._missing_or_stale(obs)
        x = self._sensed(obs)
        if reason:
            arm.hold(self.constants, x, out)
        else:
            if self._tick is None:
                self._tick = specialized(tick, self.constants, new, x, float(dt_s), out)
            self._tick(self.constants, new, x, float(dt_s), out)
            if not out.input_valid:
                reason = self._invalid_reason(obs)
        return new, _command(out), telemetry(new, out, reason)


def _command(out: TickOutput) -> Command:
    return Command(out.palm_velocity_desired_m_s, out.palm_angvel_desired_rad_s,
                   out.force_control_n, out.torque_control_nm, out.platform_torque_reflected,
                   out.platform_torque_command)


def telemetry(state: StrategyState, out: TickOutput, hold_reason: str = "") -> Telemetry:
    """The tick's telemetry as a Python record (names for the mode, booleans)."""
    mode = int(state.mode)
    return Telemetry(
        mode=MODE_NAMES[mode], grasped=bool(out.grasped),
        coordinated=mode in (COORDINATED, RELEASED), input_valid=bool(out.input_valid),
        hold_reason=hold_reason, force_normal_meas_n=out.force_normal_meas_n,
        force_normal_des_n=out.force_normal_des_n, force_window_mean_n=out.force_window_mean_n,
        attractor_m=out.attractor_m, palm_normal_desired=out.palm_normal_desired,
        squeeze_rate_m_s=float(out.squeeze_rate_m_s),
        self_rotation_rad_s=out.self_rotation_rad_s,
        distance_norm_m=float(out.distance_norm_m),
        release_distance_m=float(out.release_distance_m),
        fetched=(bool(state.fetched[0]), bool(state.fetched[1])))
