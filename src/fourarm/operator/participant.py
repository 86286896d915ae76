"""A virtual participant: a model of a person's legs, feet, eyes and hands doing the 4A task.

It is a *model*, assembled from the human motor-control pieces of :mod:`fourarm.operator.motor`
(sources there and in ``docs/virtual-participant.md``). What it can use:

- eyes: the palms, the object and the scale display, seen ``visual_delay_s`` late with
  millimetre noise; the set-up's status display (the mode: individual/coordinated/...);
- feet: the platform pose and velocity it feels (proprioception, ``proprio_delay_s`` late) and
  the rendered torques, which act on it mechanically through the platform;
- what it learned of the mapping in training: the pose maps of eqs. 8 and 21 (which foot moves
  what, the dead zones and gains) and whether the robots coordinate after a grasp. It is never
  told whether force assistance is on: how hard it squeezes is regulated by what it sees (the
  object slipping between the palms) and what it can sustain (force capacity and fatigue).

Two layers, each written once and compiled (plain Python under ``NUMBA_DISABLE_JIT=1``): the
planning layer every ``planning_period_s`` (:func:`fourarm.operator.planner.plan`: senses, the
task plan over the eight sub-tasks, minimum-jerk moves with Fitts durations, visual correction,
the neural equilibrium command of both feet and the hands' wrench) and the legs every control
tick (:func:`fourarm.operator.legs.legs`: impedances, fatigue, noise). :func:`participant_tick`
runs one tick of both; :meth:`VirtualParticipant.act` calls it from Python, and a trial runs
the same function inside the compiled loop (``fourarm.trial.drive``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fourarm.jit import ensure_fresh_caches, jit
from fourarm.operator import planner
from fourarm.operator.legs import (
    initial_leg_state,
    leg_constants,
    legs,
)
from fourarm.operator.planner import PlanState, new_plan_state
from fourarm.operator.population import ParticipantParams
from fourarm.params.model import Params
from fourarm.percept import P_XI, P_XID, Percept, percept_buffer

MAX_TRIAL_S = 600.0  # room in the step list for a trial this long


class ParticipantModel(NamedTuple):
    """All of one participant the compiled tick needs."""

    plan: PlanState  # the planning layer's state (``fourarm.operator.planner``)
    legs_c: np.ndarray  # (1,) LegConstants record
    legs_s: np.ndarray  # (1,) LegState record
    plan_every: int  # control ticks per planning update


@jit
def participant_tick(vp: ParticipantModel, percept: np.ndarray, rng: np.random.Generator,
                     leg_rng: np.random.Generator, foot_out: np.ndarray) -> None:
    """One control tick of the participant on the percept buffer ``percept``: a planning update
    every ``plan_every`` ticks (it draws the legs' noise for the period), then the legs, which
    act on the platform pose felt now (mechanics, no delay). Writes ``foot_out`` (2, 5)."""
    plan = vp.plan
    st = plan.m[0]
    k = st.tick % vp.plan_every
    if k == 0:
        planner.plan(plan, percept, rng, leg_rng)
    xi = percept[P_XI:P_XID].reshape((2, 5))
    xi_dot = percept[P_XID:P_XID + 10].reshape((2, 5))
    legs(vp.legs_c[0], vp.legs_s[0], xi, xi_dot, st.xi_eq, plan.leg_noise[k], foot_out)
    st.tick += 1


class VirtualParticipant:
    """Acts only through foot forces on the platforms and a hand wrench on the object. Its
    attributes are views of :attr:`model`, the one state the compiled tick updates."""

    def __init__(self, pp: ParticipantParams, trained: Params, rng_seed: int = 0):
        ensure_fresh_caches()
        self.pp = pp
        self.name = pp.name
        self.p = trained
        dt_legs = trained.timing.control_dt_s
        plan_every = max(1, int(round(pp.planning_period_s / dt_legs)))
        self.plan_every = plan_every
        self.dt = plan_every * dt_legs  # planning period (s)
        legs_c = leg_constants(pp, dt_legs)
        max_plans = int(MAX_TRIAL_S / self.dt) + 2
        self.model = ParticipantModel(new_plan_state(pp, trained, plan_every, max_plans),
                                      legs_c, initial_leg_state(), plan_every)
        self.rng = np.random.default_rng([rng_seed, 17])
        # motor noise has its own stream, drawn a planning period at a time: (ticks, foot,
        # [multiplicative, floor], joint)
        self.leg_rng = np.random.default_rng([rng_seed, 18])
        self._foot = np.zeros((2, 5))

    # ------------------------------------------------------------ acting

    def act(self, percept: Percept, rng=None) -> np.ndarray:
        """Foot forces (2, 5) for this control tick (:func:`participant_tick`)."""
        participant_tick(self.model, percept_buffer(percept), self.rng, self.leg_rng,
                         self._foot)
        return self._foot.copy()

    def hands(self):
        """(force N, torque N·m) the hands apply on the object, world frame, at its centre."""
        h = self.model.plan.memory.hand
        return h[:3].copy(), h[3:].copy()

    # ------------------------------------------------------------ views

    @property
    def done(self) -> bool:
        return bool(self.model.plan.memory.done)

    @property
    def screws_done(self) -> int:
        return int(self.model.plan.memory.screws_done)

    @property
    def step(self) -> int:
        """Index of the current step of the task plan."""
        return int(self.model.plan.memory.step)

    @property
    def xi_eq(self) -> np.ndarray:
        """The neural equilibrium command of both feet (2, 5), held between updates."""
        return self.model.plan.memory.xi_eq

    @property
    def effort_integral(self) -> float:
        return float(self.model.legs_s[0].effort_integral_s)

    @property
    def peak_fatigue(self) -> float:
        return float(self.model.legs_s[0].peak_fatigue)

    def workload_proxies(self) -> dict:
        return {"foot_effort_integral_s": self.effort_integral,
                "peak_fatigue": self.peak_fatigue,
                "mode_switches_seen": int(self.model.plan.memory.mode_switches),
                "screws_done": self.screws_done}
