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
from fourarm.strategies.safety import INVALID_RUN, NON_FINITE, reason_name
from fourarm.strategies.state import (
    StrategyState,
    TickOutput,
    empty_output,
    empty_sensed,
    initial_state,
    record_array,
)
from fourarm.strategies.tick import hold_records, reset_records, tick_records, trip_records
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

    @staticmethod
    def _missing(obs: Observation) -> str:
        """'' unless a reading is missing (every value itself is checked by the compiled
        tick: :func:`fourarm.strategies.safety.check_inputs`)."""
        for name in _OBS_FIELDS:
            if getattr(obs, name) is None:
                return f"missing {name}"
        return ""

    @staticmethod
    def _first_non_finite(obs: Observation) -> str:
        """The name of the first reading of ``obs`` that is not finite."""
        names = ("t_s", *_OBS_FIELDS, "sample_t_s", "joint_position_rad", "joint_velocity_rad_s")
        for name in names:
            a = getattr(obs, name)
            if a is not None and not np.isfinite(np.asarray(a, dtype=float)).all():
                return name
        return "a sum of readings overflows"

    @staticmethod
    def _sensed(obs: Observation) -> np.ndarray:
        """The readings of ``obs`` as a one-element :class:`Sensed` record array (a missing
        reading as zeros; no sample times: all 'now')."""
        x = empty_sensed()
        for name in _OBS_FIELDS:
            a = getattr(obs, name)
            if a is not None:
                x[name][0] = a
        t = float(obs.t_s)
        x["t_s"][0] = t
        x["sample_t_s"][0] = t if obs.sample_t_s is None else obs.sample_t_s
        if obs.joint_position_rad is not None and obs.joint_velocity_rad_s is not None:
            x["joint_position_rad"][0] = obs.joint_position_rad
            x["joint_velocity_rad_s"][0] = obs.joint_velocity_rad_s
            x["joints_known"][0] = True
        return x

    def step(self, state: StrategyState, obs: Observation, dt_s: float):
        """One control tick. Returns (new_state, Command, Telemetry); ``state`` is not
        changed. A missing or unusable sample holds (zero desired motion, damping only) and
        says why in ``Telemetry.hold_reason``; a latched safe stop (``Telemetry.faulted``)
        lasts until :meth:`reset`. ``dt_s`` (s) must be a positive number: anything else is
        a ValueError, not a command."""
        if not isinstance(dt_s, (int, float, np.floating, np.integer)) or not dt_s > 0 \
                or not math.isfinite(dt_s):
            raise ValueError(f"dt_s = {dt_s!r}: the control period must be a finite number > 0")
        new = record_array(state)
        out = empty_output()
        reason = self._missing(obs)
        x = self._sensed(obs)
        if reason:
            hold_records(self._constants, x, out)
        else:
            if self._tick is None:
                self._tick = specialized(tick_records, self._constants, new, x, float(dt_s),
                                         out)
            self._tick(self._constants, new, x, float(dt_s), out)
            code = int(out[0]["hold_reason"])
            reason = reason_name(code)
            if code == NON_FINITE:
                reason += f" ({self._first_non_finite(obs)})"
            if int(out[0]["hold_reason"]) == INVALID_RUN or (
                    out[0]["faulted"] and int(new[0]["fault_reason"]) == INVALID_RUN):
                reason = f"{reason} ({reason_name(int(new[0]['fault_detail']))})"
        return new[0], _command(out[0]), telemetry(new[0], out[0], reason)

    @staticmethod
    def reset(state: StrategyState) -> StrategyState:
        """A copy of ``state`` with a latched safe stop cleared (the explicit reset it
        needs)."""
        new = record_array(state)
        reset_records(new)
        return new[0]

    @staticmethod
    def trip(state: StrategyState, reason: int, t_s: float) -> StrategyState:
        """A copy of ``state`` with a safe stop latched from outside the tick (``reason``: a
        stop code of :mod:`fourarm.strategies.safety`, e.g. DEADLINE_MISSES)."""
        new = record_array(state)
        trip_records(new, int(reason), float(t_s))
        return new[0]


def _command(out: TickOutput) -> Command:
    return Command(out)


def telemetry(state: StrategyState, out: TickOutput, hold_reason: str = "") -> Telemetry:
    """The tick's telemetry: a view of its output record, with the state's mode and fetched
    feet."""
    fetched = state["fetched"]
    return Telemetry(out, int(state["mode"]), (bool(fetched[0]), bool(fetched[1])),
                     hold_reason)
