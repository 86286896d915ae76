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

What it does: a task plan over the eight sub-tasks; minimum-jerk moves with Fitts durations;
visual correction of the palms (or the object, when coordinated) with a skill gain; legs as
impedances around a neural equilibrium command, stiffer with activation, with passive
stiffening at the ends of the foot's own range (the small internal rotation range); forces
bounded by a three-compartment fatigue model per joint group; signal-dependent noise; the
dominant leg leading side-by-side transport; after the switch to one-foot control the
non-dominant foot keeps moving for a while. The hands screw the four screws (a disturbance
wrench on the held object) and read the scale.

This file is the readable model. Trials run compiled copies of its two layers:
``fourarm.operator.fastplan.plan`` (the planning layer, :meth:`VirtualParticipant.plan`) and
``fourarm.sim.fastloop.legs_tick`` (:meth:`VirtualParticipant._legs`). A change to the model
here must be made there too: ``tests/test_fastplan.py`` and ``tests/test_fastloop.py`` compare
the copies with this code, trial by trial, and fail until both agree (a subclass or a method
replaced on an instance runs this Python code instead, see ``fastplan.can_compile``).
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.control.telefunction import pose_map_coordinated, pose_map_uncoordinated
from fourarm.operator.motor import (
    DelayLine,
    FatigueBank,
    fitts_time,
    minimum_jerk,
    signal_dependent_noise,
)
from fourarm.operator.population import ParticipantParams
from fourarm.params.geometry import SCALE_HALF_M, SCREW_ANGLES_DEG
from fourarm.params.model import Params

LEFT, RIGHT = 0, 1
VISUAL_NOISE_M = 0.001
_DAMPING_TIME_S = np.array((0.03, 0.03, 0.01, 0.01, 0.01))  # leg damping D = c K (s)
SLIP_FILTER_S = 0.0975  # time constant of the seen-slip low-pass (0.05 per 5 ms step)
GRASP_ABOVE_CENTRE_M = 0.015  # palms a little above the object's centre: edges clear supports


class _Plan:
    """A minimum-jerk move of a 3-vector from ``x0`` to ``xf`` starting at ``t0``."""

    def __init__(self, x0, xf, t0: float, duration: float):
        self.x0, self.xf = np.asarray(x0, float).copy(), np.asarray(xf, float).copy()
        self.t0, self.duration = t0, duration
        self._delta = self.xf - self.x0

    def at(self, t: float) -> np.ndarray:
        """``minimum_jerk(x0, xf, t - t0, duration)``, the same arithmetic inlined."""
        if self.duration <= 0:
            return self.xf.copy()
        tau = min(max((t - self.t0) / self.duration, 0.0), 1.0)
        return self.x0 + self._delta * (tau**3 * (10 - 15 * tau + 6 * tau * tau))

    def done(self, t: float) -> bool:
        return t >= self.t0 + self.duration


class VirtualParticipant:
    """Acts only through foot forces on the platforms and a hand wrench on the object."""

    def __init__(self, pp: ParticipantParams, trained: Params, rng_seed: int = 0):
        self.pp = pp
        self.name = pp.name
        self.p = trained
        # two rates: the planning layer (senses, task plan, equilibrium command) every
        # ``plan_every`` control ticks, the legs (impedance, noise, fatigue) every tick
        self.dt_legs = trained.timing.control_dt_s
        self.plan_every = max(1, int(round(pp.planning_period_s / self.dt_legs)))
        self.dt = self.plan_every * self.dt_legs  # planning period (s)
        self._tick = 0
        self.xi_eq = np.zeros((2, 5))
        m = trained.mapping
        self.Yu = pose_map_uncoordinated(m)
        self.Yc = pose_map_coordinated(m)
        self.coordinates_after_grasp = trained.coordination_assistance  # learned mapping
        self.j = RIGHT if trained.coordination.dominant_foot == "right" else LEFT
        self.dom = RIGHT if pp.dominant_leg == "right" else LEFT
        self.roll_dz = math.radians(m.roll_deadzone_deg)
        self.yaw_dz = math.radians(m.yaw_deadzone_deg)
        s = trained.sim
        self.h = np.array(s.object_half_size_m)
        self.front = np.array(s.front_position_m)
        self.scale_xy = np.array(s.scale_xy_m)
        self.final_xy = np.array(s.final_xy_m)
        self.table_z = s.table_height_m
        self.scale_top = s.table_height_m + 2 * SCALE_HALF_M[2]
        xo = np.array(trained.arm.attractor_offset_m)
        self._xo = xo
        half = 0.5 * s.rest_palm_separation_m
        self.rest = np.array((xo + (0, half, 0), xo - (0, half, 0)))
        self.min_z = trained.arm.min_height_m
        # senses
        self.eye = DelayLine(pp.visual_delay_s, self.dt)
        self.proprio = DelayLine(pp.proprio_delay_s, self.dt)
        # body
        self.mvc = np.array(pp.mvc_foot) * pp.strength_scale
        fa, ra = pp.fatigue_ankle_per_s
        fk, rk = pp.fatigue_hip_knee_per_s
        rates_f = np.tile(np.array((fk, fk, fa, fa, fa)) * pp.fatigue_scale, (2, 1))
        rates_r = np.tile(np.array((rk, rk, ra, ra, ra)), (2, 1))
        self.fatigue = FatigueBank(rates_f, rates_r)  # (2 feet, 5 joint groups)
        self.activation = np.zeros((2, 5))
        self.k0 = np.array(pp.leg_stiffness)
        self._k_cap = np.array((2500.0, 2500.0, 60.0, 40.0, 25.0)) * (
            1.0 + pp.stiffness_gain_at_mvc)
        self.yaw_lim = math.radians(pp.yaw_range_deg)
        # plan
        self.steps = [("grasp", "start"), ("carry", "front"), ("screws", None),
                      ("carry", "scale_above"), ("carry", "scale"), ("release", None),
                      ("weigh", None), ("grasp", "here"), ("carry", "final_above"),
                      ("carry", "final"), ("release", None), ("rest", None)]
        self.step = 0
        self.step_t0 = 0.0
        self.wait_until = 0.0
        self.obj_plan: _Plan | None = None
        self.palm_plan: list[_Plan | None] = [None, None]
        self.squeeze_m = 0.02
        self.squeeze_yaw = 0.0
        self.correction = np.zeros((2, 3))
        self.center_xi = None
        self.nd_anchor = None
        self.t_switch = None
        self.lag = DelayLine(pp.bipedal_lag_s, self.dt)
        self.slip_rel = None
        self.slip_hist = DelayLine(0.5, self.dt)
        self.slip_rate = 0.0
        self.vis_err = np.zeros((3, 3))
        a = math.exp(-self.dt / 0.2)
        self._vis_ar = (a, math.sqrt(1 - a * a) * VISUAL_NOISE_M)
        self._centre_lim = (np.array(trained.platform.joint_limit) * 0.9)[:3]
        self.stable_s = 0.0
        self.contact_s = 0.0
        self.screw_k = 0
        self.screw_left_s = 0.0
        self.screws_done = 0
        self.roll_cmd = 0.0
        self.hand_force = np.zeros(3)
        self.hand_torque = np.zeros(3)
        self.done = False
        self.rng = np.random.default_rng([rng_seed, 17])
        # motor noise has its own stream, drawn a planning period at a time: (ticks, foot,
        # [multiplicative, floor], joint)
        self.leg_rng = np.random.default_rng([rng_seed, 18])
        self.leg_noise = np.zeros((self.plan_every, 2, 2, 5))
        self.noise_floor = pp.force_noise_floor_n * np.array((1, 1, 0.1, 0.1, 0.1))
        self.leg_acc = np.zeros(2)  # [integrated activation (s), peak fatigue]
        self.mode_switches = 0
        self._last_mode = "individual"
        self._grasp_stage = "approach"
        self._stage_t0 = 0.0
        self._anchor = np.zeros(3)
        self._via = np.zeros((2, 3))
        self._extent_y = float(self.h[1])

    # ------------------------------------------------------------ perception

    def _see(self, percept):
        # a percept's arrays are fresh every tick and never written: no copies needed
        seen = self.eye.push((percept.palm_position_m, percept.object_position_m,
                              percept.object_quat_wxyz, percept.scale_kg, percept.mode))
        palms, obj, quat, scale, mode = seen
        # slowly varying estimation error (AR(1), ~0.2 s correlation), not white per tick
        a, c = self._vis_ar
        self.vis_err = a * self.vis_err + c * self.rng.standard_normal((3, 3))
        return palms + self.vis_err[:2], obj + self.vis_err[2], quat, scale, mode

    @staticmethod
    def _roll_angle(quat) -> float:
        w, x, y, z = quat
        r02 = 2 * (x * z + w * y)
        r22 = 1 - 2 * (x * x + y * y)
        return math.atan2(r02, r22)

    def _gaps(self, palms, obj):
        """Seen gaps between each palm and the object along y (its extent along y from the
        seen orientation: a box turned on the table is wider than its grasp faces)."""
        ext = self._extent_y
        return (palms[LEFT][1] - (obj[1] + ext), (obj[1] - ext) - palms[RIGHT][1])

    # ------------------------------------------------------------ goals

    def _goal(self, name, obj):
        up = np.array((0.0, 0.0, 0.04))
        rest_z = lambda base: base + self.h[2]  # noqa: E731
        if name == "front":
            return self.front
        if name == "scale_above":
            return np.array((*self.scale_xy, rest_z(self.scale_top))) + up
        if name == "scale":
            return np.array((*self.scale_xy, rest_z(self.scale_top) + 0.002))
        if name == "final_above":
            return np.array((*self.final_xy, rest_z(self.table_z))) + up
        if name == "final":
            return np.array((*self.final_xy, rest_z(self.table_z) + 0.002))
        return obj

    def _move_time(self, distance: float) -> float:
        return fitts_time(distance, 0.02, self.pp.fitts_a_s, self.pp.fitts_b_s_per_bit) * 2.0

    def _advance(self, t):
        self.correction[:] = 0.0  # each sub-movement is planned afresh from what is seen
        self.step += 1
        self.step_t0 = t
        self.wait_until = t + self.pp.reaction_time_s
        self.obj_plan = None
        self._final_goal = None
        self.palm_plan = [None, None]
        self.stable_s = 0.0
        self.contact_s = 0.0
        if self.step >= len(self.steps):
            self.done = True

    # ------------------------------------------------------------ the tick

    def act(self, percept, rng) -> np.ndarray:
        """Foot forces (2, 5) for this control tick: a planning update every ``plan_every``
        ticks, the legs every tick (``fourarm.sim.fastloop`` runs the legs compiled)."""
        k = self._tick % self.plan_every
        if k == 0:
            self.plan(percept)
        self._tick += 1
        return self._legs(percept.xi, percept.xi_dot, self.leg_noise[k])

    def plan(self, percept) -> None:
        """The planning layer: senses, task plan, the equilibrium command ``xi_eq`` (2, 5) and
        the hands' wrench, held until the next update; draws the legs' noise for the period."""
        t = percept.t_s
        # felt pose and rendered torque reach planning late; the legs' intrinsic stiffness
        # acts on the current pose (mechanics, no delay)
        self.proprio.push((percept.xi, percept.xi_dot, percept.tau_rendered))
        self.leg_noise = self.leg_rng.standard_normal((self.plan_every, 2, 2, 5))
        palms, obj, quat, scale, mode = self._see(percept)
        w, x, y, z = quat
        row_y = np.array((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)))
        self._extent_y = float(np.abs(row_y) @ self.h)
        if mode != self._last_mode:
            self.mode_switches += 1
            if mode == "coordinated" and self._last_mode == "individual":
                self.t_switch = t
                self.nd_anchor = None
            self._last_mode = mode
        coordinated = mode in ("coordinated", "released") and self.coordinates_after_grasp
        self._update_slip(palms, obj)
        kind0 = self.steps[min(self.step, len(self.steps) - 1)][0]
        if mode == "released" and kind0 != "release":
            # the display shows the grasp lost while I meant to hold it: close with yaw
            self.squeeze_yaw = min(self.squeeze_yaw + math.radians(20.0) * self.dt,
                                   1.5 * self.yaw_lim)
        kind, arg = self.steps[min(self.step, len(self.steps) - 1)]
        self.hand_force[:] = 0.0
        self.hand_torque[:] = 0.0
        roll_rate = 0.0
        open_grasp = False
        if self.done or t < self.wait_until:
            targets = self._hold_targets(palms, obj)
        elif kind == "grasp":
            tau = self.proprio.buffer[0][2] if self.proprio.buffer else np.zeros((2, 5))
            felt = (-tau[LEFT][0], tau[RIGHT][0])  # outward push on each foot
            targets = self._do_grasp(t, palms, obj, coordinated, mode, felt)
        elif kind == "carry":
            targets = self._do_carry(t, palms, obj, arg, coordinated)
        elif kind == "screws":
            targets, roll_rate = self._do_screws(t, palms, obj, quat)
        elif kind == "release":
            targets, open_grasp = self._do_release(t, palms, obj, mode)
        elif kind == "weigh":
            targets = self._hold_targets(palms, obj)
            self.stable_s = self.stable_s + self.dt if abs(scale - 0.0) > 0.1 else 0.0
            if self.stable_s > 1.0:
                self._advance(t)
        else:  # rest
            targets = self.rest.copy()
            if np.linalg.norm(palms - self.rest, axis=1).max() < 0.03:
                self._advance(t)
        self.xi_eq = self._equilibrium(t, targets, palms, obj, coordinated, mode, roll_rate,
                                       open_grasp)

    # ------------------------------------------------------------ steps

    def _hold_targets(self, palms, obj):
        return palms.copy() if self.obj_plan is None else self._grip_targets(self.obj_plan.xf)

    def _grip_targets(self, obj_c):
        g = np.array((0.0, self.h[1] - self.squeeze_m, 0.0))
        return np.array((obj_c + g, obj_c - g))

    def _do_grasp(self, t, palms, obj, coordinated, mode, felt):
        """Approach around the object, touch both faces, then squeeze until the grasp is felt
        (individual mapping: both feet pushed outward by > 4 N) or shown (coordinated)."""
        pre = np.array((obj + (0, self.h[1] + 0.06, 0), obj - (0, self.h[1] + 0.06, 0)))
        pre[:, 2] = max(obj[2], self.min_z)
        if self.palm_plan[0] is None:  # first open sideways in front of the object, then around
            via = palms.copy()
            via[:, 1] = pre[:, 1]
            via[:, 0] = np.minimum(via[:, 0], -0.35)
            for i in (LEFT, RIGHT):
                d = np.linalg.norm(via[i] - palms[i]) + np.linalg.norm(pre[i] - via[i])
                self.palm_plan[i] = _Plan(palms[i], pre[i], t, self._move_time(d))
            self._via = via
            self._grasp_stage = "approach"
            self.squeeze_m = max(self.squeeze_m, 0.02)
        if mode == "released" and self.coordinates_after_grasp:
            # the robots are still coordinated: the centre servo closes in, yaw squeezes
            self.squeeze_yaw = min(self.squeeze_yaw + math.radians(10.0) * self.dt,
                                   1.5 * self.yaw_lim)
            return palms.copy()
        if self._grasp_stage == "approach":
            if all(p.done(t) for p in self.palm_plan):
                self._grasp_stage, self._stage_t0 = "touch", t
                self._anchor = obj.copy()
                self._anchor[2] = max(obj[2] + GRASP_ABOVE_CENTRE_M, self.min_z)
            targets = np.empty((2, 3))
            for i in (LEFT, RIGHT):
                pl = self.palm_plan[i]
                s = min(max((t - pl.t0) / pl.duration, 0.0), 1.0)
                a, b = (pl.x0, self._via[i]) if s < 0.5 else (self._via[i], pl.xf)
                targets[i] = minimum_jerk(a, b, (s % 0.5) * pl.duration, 0.5 * pl.duration) \
                    if s < 1.0 else pl.xf
            return targets
        gl, gr = self._gaps(palms, obj)
        if self._grasp_stage == "touch":
            g = np.array((0.0, self.h[1] + 0.003, 0.0))
            if (gl < 0.01 and gr < 0.01) or t - self._stage_t0 > 2.5:
                self._grasp_stage, self._stage_t0 = "squeeze", t
            return np.array((self._anchor + g, self._anchor - g))
        targets = self._grip_targets(self._anchor)
        grasp_felt = felt[LEFT] > 4.0 and felt[RIGHT] > 4.0
        self.contact_s = self.contact_s + self.dt if grasp_felt else self.contact_s
        shown = coordinated
        if (self.contact_s > 0.2 and not self.coordinates_after_grasp) or shown:
            self.obj_plan = _Plan(obj, obj, t, 0.0)
            self._advance(t)
        elif t - self._stage_t0 > 1.5:
            self.squeeze_m = min(self.squeeze_m + 0.03 * self.dt, 0.12)
        return targets

    def _do_carry(self, t, palms, obj, arg, coordinated):
        goal = self._goal(arg, obj)
        if self._lost(palms, obj):
            self.steps.insert(self.step, ("grasp", "here"))
            self.step_t0 = t
            self.palm_plan = [None, None]
            self.obj_plan = None
            self.correction[:] = 0.0
            return palms.copy()
        far = float(np.linalg.norm((goal - obj)[:2])) > 0.05
        last = getattr(self, "_final_goal", None)
        if self.obj_plan is None or last is None or np.linalg.norm(last - goal) > 1e-6:
            # from a support, lift first, then move across (how people carry)
            self._final_goal = goal.copy()
            first = obj + (0, 0, 0.08) if far and obj[2] < goal[2] + 0.03 else goal
            d = float(np.linalg.norm(first - obj))
            self.obj_plan = _Plan(obj, first, t, self._move_time(d) + 0.5)
        elif self.obj_plan.done(t) and np.linalg.norm(self.obj_plan.xf - goal) > 1e-6 and \
                np.linalg.norm(obj - self.obj_plan.xf) < 0.03:
            d = float(np.linalg.norm(goal - obj))
            self.obj_plan = _Plan(self.obj_plan.xf, goal, t, self._move_time(d) + 0.5)
        target = self.obj_plan.at(t)
        if self.obj_plan.done(t) and np.linalg.norm(self.obj_plan.xf - goal) < 1e-6 and \
                np.linalg.norm(obj - goal) < 0.02:
            self.stable_s += self.dt
            if self.stable_s > 0.3:
                self._advance(t)
                self.obj_plan = _Plan(goal, goal, t, 0.0)
        return self._grip_targets(target)

    def _do_screws(self, t, palms, obj, quat):
        if self.obj_plan is None:
            self.obj_plan = _Plan(self.front, self.front, t, 0.0)
        targets = self._grip_targets(self.front)
        if self._lost(palms, obj):
            self.steps.insert(self.step, ("carry", "front"))
            self.steps.insert(self.step, ("grasp", "here"))
            self.palm_plan = [None, None]
            self.obj_plan = None
            return palms.copy(), 0.0
        angle = self._roll_angle(quat)
        want = math.radians(SCREW_ANGLES_DEG[self.screw_k])
        err = want - angle
        if abs(err) > math.radians(8.0) and self.screw_left_s <= 0:
            return targets, float(np.clip(2.0 * err, -1.2, 1.2))  # rotate with roll
        if self.screw_left_s <= 0:
            lo, hi = self.pp.screw_time_s
            self.screw_left_s = float(self.rng.uniform(lo, hi))
            # anticipatory grip: people raise the grip force before a self-generated load
            # (Flanagan & Wing 1993); here, whatever the feet squeeze with
            self.squeeze_m = min(self.squeeze_m + 0.02, 0.12)
            self.squeeze_yaw = min(self.squeeze_yaw + math.radians(4.0), 1.5 * self.yaw_lim)
        # the hands work the screw: alternating key torque about the screw axis, a push in
        axis = np.array((math.sin(angle - want), 0.0, math.cos(angle - want)))
        phase = 2 * math.pi * 1.0 * t
        self.hand_torque[:] = self.pp.screw_torque_nm * 0.5 * (1 + math.sin(phase)) * axis
        self.hand_force[:] = -self.pp.screw_push_n * axis
        self.screw_left_s -= self.dt
        if self.screw_left_s <= 0:
            self.screws_done += 1
            self.screw_k += 1
            self.screw_left_s = 0.0
            if self.screw_k >= len(SCREW_ANGLES_DEG):
                self._advance(t)
        return targets, 0.0

    def _do_release(self, t, palms, obj, mode):
        gl, gr = self._gaps(palms, obj)
        if mode in ("coordinated", "released") and self.coordinates_after_grasp:
            return self._hold_targets(palms, obj), True
        if mode == "fetching":
            return palms.copy(), False
        # open, and keep opening further while the palms do not come off (against whatever
        # holds them on the object)
        wide = self.h[1] + min(0.09 + 0.05 * max(t - self.step_t0 - 1.0, 0.0), 0.25)
        opened = np.array((obj + (0, wide, 0), obj - (0, wide, 0)))
        opened[:, 2] = palms[:, 2]
        if gl > 0.03 and gr > 0.03:
            self._advance(t)
        return opened, False

    def _lost(self, palms, obj) -> bool:
        """Seen: the object is no longer between the palms (it fell or was left behind)."""
        gl, gr = self._gaps(palms, obj)
        return gl > 0.03 or gr > 0.03 or obj[2] - (palms[0, 2] + palms[1, 2]) / 2 < -0.06

    def _update_slip(self, palms, obj):
        """Seen slip: the object's height relative to the palms, low-passed (0.1 s), over 0.5 s."""
        rel = obj[2] - (palms[0, 2] + palms[1, 2]) / 2
        a = 1.0 - math.exp(-self.dt / SLIP_FILTER_S)
        self.slip_rel = rel if self.slip_rel is None else self.slip_rel + a * (
            rel - self.slip_rel)
        old = self.slip_hist.push(self.slip_rel)
        self.slip_rate = (self.slip_rel - old) / 0.5
        kind = self.steps[min(self.step, len(self.steps) - 1)][0]
        holding = kind in ("carry", "screws") and self.obj_plan is not None
        if holding and self.slip_rate < -0.01:  # seen slipping: squeeze harder
            self.squeeze_m = min(self.squeeze_m + 0.04 * self.dt, 0.12)
            self.squeeze_yaw = min(self.squeeze_yaw + math.radians(10.0) * self.dt,
                                   1.5 * self.yaw_lim)
        elif holding:  # effort economy: relax slowly while stable
            self.squeeze_m = max(self.squeeze_m - 0.002 * self.dt, 0.015)
            self.squeeze_yaw = max(self.squeeze_yaw - math.radians(0.3) * self.dt, 0.0)

    # ------------------------------------------------------------ feet

    def _equilibrium(self, t, targets, palms, obj, coordinated, mode, roll_rate, open_grasp):
        """Neural equilibrium poses of both feet (2, 5)."""
        k = self.pp.skill
        dom, nd = self.dom, 1 - self.dom
        if coordinated:
            j = self.j
            if self.center_xi is None:
                self.center_xi = self.proprio.buffer[0][0][j].copy() if self.proprio.buffer \
                    else np.zeros(5)
                self.center_xi[3:] = 0.0
                self._center_xi0 = self.center_xi.copy()
                self._obj0 = (palms[0] + palms[1]) / 2
            kind = self.steps[min(self.step, len(self.steps) - 1)][0]
            centre = (palms[0] + palms[1]) / 2
            if kind == "grasp":  # (re)grasp while coordinated: bring the palms around it
                err = obj - centre
                err[2] = max(obj[2], self.min_z) - centre[2]
            else:
                goal = self.obj_plan.at(t) if self.obj_plan is not None else obj
                err = goal - obj
            step = (1.0 + 2.0 * k) * self.dt * err
            # how far the foot has led the palms since the grasp (through the learned map):
            # do not push further while the robots lag behind the foot
            dxi = self.center_xi - self._center_xi0
            led = np.array((dxi[1] * self.Yc[0, 1], dxi[0] * self.Yc[1, 0],
                            dxi[2] * self.Yc[2, 2])) - (centre - self._obj0)
            step = np.where(np.sign(step) == np.sign(led), step * (np.abs(led) < 0.04), step)
            self.center_xi[0] += step[1] / self.Yc[1, 0]
            self.center_xi[1] += step[0] / self.Yc[0, 1]
            self.center_xi[2] += step[2] / self.Yc[2, 2]
            lim = self._centre_lim
            self.center_xi[:3] = np.minimum(np.maximum(self.center_xi[:3], -lim), lim)
            xi = np.zeros((2, 5))
            xi[j] = self.center_xi
            gain_yaw = self.Yc[3, 4]
            sign = 1.0 if j == RIGHT else -1.0  # positive squeeze = internal rotation
            if open_grasp:  # open as fast as the mapping allows
                xi[j, 4] = -sign * (self.yaw_dz + self.p.mapping.robot_range_squeeze_m_s
                                    / gain_yaw)
            else:
                xi[j, 4] = sign * (self.yaw_dz + self.squeeze_yaw) if self.squeeze_yaw > 0 \
                    else 0.0
            xi[j, 3] = self._roll_for(roll_rate, j)
            # the other foot keeps moving with the first for a while (§5.1)
            o = 1 - j
            if self.nd_anchor is None:
                self.nd_anchor = (self.center_xi.copy(), np.zeros(5))
            w = math.exp(-(t - (self.t_switch or t)) / max(self.pp.persistence_s, 1e-3))
            xi[o, :3] = w * (self.center_xi[:3] - self.nd_anchor[0][:3])
            return xi
        self.center_xi = None
        if mode == "fetching":
            return self._feet_for_attractors(palms)
        err = targets - palms
        if self.obj_plan is not None:
            # holding: correct where the *object* is (common mode; it may hang lower than the
            # palms or sit off-centre), and only the palms' tilt difference per palm; along
            # the grasp axis the palms press into the object on purpose
            diff = err - (err[0] + err[1]) / 2
            at = self.obj_plan.at(t)
            err = diff + (at - obj)
            err[:, 1] = at[1] - obj[1]
        elif self.steps[min(self.step, len(self.steps) - 1)][0] == "grasp" and \
                self._grasp_stage != "approach":
            err[:, 1] = 0.0  # touching / squeezing: pressing along y is intended
        self.correction += 1.5 * k * self.dt * err
        self.correction = np.minimum(np.maximum(self.correction, -0.05), 0.05)
        goal = targets + self.correction
        lagged = self.lag.push(goal[nd].copy())
        moving_sideways = abs(goal[dom][1] - palms[dom][1]) > 0.03
        if moving_sideways:
            goal[nd] = lagged
        xi = self._feet_for_attractors(goal)
        # mirrored rolls turn both palms the same way (Figure 7)
        xi[RIGHT, 3] = self._roll_for(roll_rate, RIGHT)
        xi[LEFT, 3] = -self._roll_for(roll_rate, RIGHT)
        return xi

    def _feet_for_attractors(self, targets: np.ndarray) -> np.ndarray:
        """``fourarm.operator.scripted.feet_for_attractors`` with the trained map cached."""
        d = targets - self._xo
        xi = np.zeros((2, 5))
        xi[:, 0] = d[:, 1] / self.Yu[1, 0]
        xi[:, 1] = d[:, 0] / self.Yu[0, 1]
        xi[:, 2] = d[:, 2] / self.Yu[2, 2]
        return xi

    def _roll_for(self, rate: float, side: int) -> float:
        if rate == 0.0:
            return 0.0
        return math.copysign(self.roll_dz + abs(rate) / self.Yu[3, 3], rate)

    def legs_constants(self) -> tuple[np.ndarray, ...]:
        """What the compiled legs need (``fourarm.sim.fastloop.legs_tick``)."""
        pp = self.pp
        scal = np.array((pp.stiffness_gain_at_mvc, self.yaw_lim, pp.motor_noise_k,
                         self.dt_legs, self.fatigue.l_d, self.fatigue.l_r, self.fatigue.rest))
        vec = np.array((self.k0, self._k_cap, _DAMPING_TIME_S, self.mvc, self.noise_floor))
        return scal, vec

    def _legs(self, xi, xid, noise) -> np.ndarray:
        """Leg impedances around ``xi_eq``, bounded by fatigue-limited capacity, with
        signal-dependent noise (``noise`` (2, 2, 5) standard normals). The readable reference
        of ``fourarm.sim.fastloop.legs_tick`` (tested equal)."""
        out = np.zeros((2, 5))
        for i in (LEFT, RIGHT):
            eq = self.xi_eq[i].copy()
            # the foot's own range: internal rotation is small (left foot: negative yaw)
            internal = self.yaw_lim
            external = 2.0 * self.yaw_lim
            lo, hi = (-external, internal) if i == RIGHT else (-internal, external)
            # the command may aim past the range (pushing at the end stop): the passive
            # stiffening below resists; keep it within 10 deg beyond
            eq[4] = min(max(eq[4], lo - math.radians(10.0)), hi + math.radians(10.0))
            k = self.k0 * (1.0 + self.pp.stiffness_gain_at_mvc * self.activation[i])
            k = np.minimum(k, self._k_cap)
            d = _DAMPING_TIME_S * k
            d[2:] = np.minimum(d[2:], 0.8)  # keep the 200 Hz foot loop well damped
            tau = k * (eq - xi[i]) - d * xid[i]
            over = np.abs(xi[i][4]) - (internal if (xi[i][4] > 0) == (i == RIGHT) else external)
            if over > 0:  # passive stiffening beyond the anatomical range
                tau[4] -= math.copysign(0.5 * (math.exp(over / math.radians(3.0)) - 1.0),
                                        xi[i][4])
            cap = self.mvc * self.fatigue.capacity[i]
            tau = np.clip(tau, -cap, cap)
            tau = signal_dependent_noise(tau, self.pp.motor_noise_k, noise[i, 0],
                                         self.noise_floor, noise[i, 1])
            self.activation[i] = np.minimum(np.abs(tau) / self.mvc, 1.0)
            out[i] = tau
        self.fatigue.step(self.activation, self.dt_legs)
        self.leg_acc[0] += float(np.sum(self.activation)) * self.dt_legs
        self.leg_acc[1] = max(self.leg_acc[1], float(1.0 - self.fatigue.capacity.min()))
        return out

    def hands(self):
        """(force N, torque N·m) the hands apply on the object, world frame, at its centre."""
        return self.hand_force.copy(), self.hand_torque.copy()

    @property
    def effort_integral(self) -> float:
        return float(self.leg_acc[0])

    @property
    def peak_fatigue(self) -> float:
        return float(self.leg_acc[1])

    def workload_proxies(self) -> dict:
        return {"foot_effort_integral_s": self.effort_integral,
                "peak_fatigue": self.peak_fatigue, "mode_switches_seen": self.mode_switches,
                "screws_done": self.screws_done}
