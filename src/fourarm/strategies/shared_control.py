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
from fourarm.strategies.state import (
    StrategyState,
    TickOutput,
    empty_output,
    empty_sensed,
    initial_state,
    record_array,
)
from fourarm.strategies.tick import hold_records, tick_records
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
        self._constants = as_record(constants_for(params, variant))  # (1,) record array
        self.constants = self._constants[0]  # the record (fields by attribute)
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
    def _sensed(obs: Observation) -> np.ndarray:
        """The readings of ``obs`` as a one-element :class:`Sensed` record array (a missing
        reading as zeros)."""
        x = empty_sensed()
        for name in _OBS_FIELDS:
            a = getattr(obs, name)
            if a is not None:
                x[name][0] = a
        return x

    def step(self, state: StrategyState, obs: Observation, dt_s: float):
        """One control tick. Returns (new_state, Command, Telemetry); ``state`` is not
        changed. A missing, non-finite or stale sample holds (zero desired motion, damping
        only) and says why in ``Telemetry.hold_reason``."""
        new = record_array(state)
        out = empty_output()
        reason = self._missing_or_stale(obs)
        x = self._sensed(obs)
        if reason:
            hold_records(self._constants, x, out)
        else:
            if self._tick is None:
                self._tick = specialized(tick_records, self._constants, new, x, float(dt_s),
                                         out)
            self._tick(self._constants, new, x, float(dt_s), out)
            if not out[0]["input_valid"]:
                reason = self._invalid_reason(obs)
        return new[0], _command(out[0]), telemetry(new[0], out[0], reason)


def _command(out: TickOutput) -> Command:
    return Command(out)


def telemetry(state: StrategyState, out: TickOutput, hold_reason: str = "") -> Telemetry:
    """The tick's telemetry: a view of its output record, with the state's mode and fetched
    feet."""
    fetched = state["fetched"]
    return Telemetry(out, int(state["mode"]), (bool(fetched[0]), bool(fetched[1])),
                     hold_reason)
