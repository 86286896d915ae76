"""Scripted operators: test drivers, not models of a person.

:class:`FixedPoseOperator` holds both platforms at given poses with stiff foot impedances.
:class:`ScriptedOperator` reaches, grasps, lifts the object to the front, releases it and
returns to rest, for any of the four strategies. It knows the mapping it was trained on (the
inverse of eq. 8 / eq. 21), sees the palms and the object, reads the mode on the set-up's
status display, and closes the loop visually with an integrator on the palm (or object) error.
It is a deterministic script with privileged knowledge of the mode; the virtual participants
(``fourarm.operator.participant``) replace it as the model of a person.
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.control.telefunction import pose_map_coordinated, pose_map_uncoordinated
from fourarm.params.model import Params

# Foot impedance of the script (N/m, N·s/m on x, y; N·m/rad, N·m·s/rad on the angles).
FOOT_K = np.array((2500.0, 2500.0, 25.0, 25.0, 25.0))
FOOT_D = np.array((60.0, 60.0, 0.8, 0.8, 0.8))


def foot_impedance(xi_target: np.ndarray, xi: np.ndarray, xi_dot: np.ndarray) -> np.ndarray:
    """Foot forces (5,) of a stiff leg holding xi_target."""
    return FOOT_K * (xi_target - xi) - FOOT_D * xi_dot


class FixedPoseOperator:
    """Feet holding fixed platform poses. With ``compensate`` the feet also push back exactly
    the torque the platform motors render (a leg that does not yield to the haptic feedback)."""

    name = "fixed-pose"

    def __init__(self, xi_targets: np.ndarray, compensate: bool = False):
        self.xi_targets = np.asarray(xi_targets, dtype=float)
        self.compensate = compensate

    def act(self, percept, rng):
        f = np.array([foot_impedance(self.xi_targets[i], percept.xi[i], percept.xi_dot[i])
                      for i in (0, 1)])
        return f - percept.tau_rendered if self.compensate else f


class ScheduleOperator:
    """Stiff feet following ``xi_of_t(t_s) -> (2, 5)`` platform poses (tests, benchmarks)."""

    name = "schedule"

    def __init__(self, xi_of_t):
        self.xi_of_t = xi_of_t

    def act(self, percept, rng):
        xi_t = np.asarray(self.xi_of_t(percept.t_s), dtype=float)
        return np.array([foot_impedance(xi_t[i], percept.xi[i], percept.xi_dot[i])
                         for i in (0, 1)])


def feet_for_attractors(p: Params, targets: np.ndarray) -> np.ndarray:
    """Platform poses (2, 5) whose eq. 8 attractors are ``targets`` (2, 3) (roll = yaw = 0)."""
    Y = pose_map_uncoordinated(p.mapping)
    d = np.asarray(targets) - np.array(p.arm.attractor_offset_m)
    xi = np.zeros((2, 5))
    xi[:, 0] = d[:, 1] / Y[1, 0]
    xi[:, 1] = d[:, 0] / Y[0, 1]
    xi[:, 2] = d[:, 2] / Y[2, 2]
    return xi


class ScriptedOperator:
    """Reach, grasp, lift to the front, hold, release, return to rest (all strategies)."""

    name = "scripted"

    def __init__(self, p: Params):
        self.p = p
        s = p.sim
        self.half_w = s.object_half_size_m[1]
        self.start = np.array((*s.object_start_xy_m, s.table_height_m + s.object_half_size_m[2]))
        self.front = np.array(s.front_position_m)
        xo = np.array(p.arm.attractor_offset_m)
        h = 0.5 * s.rest_palm_separation_m
        self.rest = np.array((xo + (0, h, 0), xo - (0, h, 0)))
        self.Yp_u = pose_map_uncoordinated(p.mapping)
        self.Yp_c = pose_map_coordinated(p.mapping)
        # How far inside the object the attractors go to grasp: enough force to trigger eq. 12
        # with margin, more when the feet alone must hold the object (U).
        self.press_m = {"U": 0.12, "U+F": 0.05, "C": 0.06, "C+F": 0.05}[p.strategy]
        self.squeeze_yaw_rad = math.radians(18.0)
        self.correction = np.zeros((2, 3))
        self.center_xi = None
        self.phase = "rest"
        self.phase_t0 = 0.0
        self.grasp_seen = False
        self.released = False

    def _targets(self, t: float, percept) -> np.ndarray:
        """Palm targets (2, 3) of the script at time t."""
        g = np.array((0, self.half_w, 0))
        if t < 1.0:
            return self.rest
        pre = np.array((self.start + g + (0, 0.06, 0), self.start - g - (0, 0.06, 0)))
        if t < 3.0:  # open sideways first (in front of the object), then go around it
            a = (t - 1.0) / 2.0
            side = self.rest.copy()
            side[:, 1] = pre[:, 1]
            return self.rest + a * (side - self.rest)
        if t < 5.0:
            a = min((t - 3.0) / 1.5, 1.0)
            side = self.rest.copy()
            side[:, 1] = pre[:, 1]
            return side + a * (pre - side)
        if not self.grasp_seen or t < 7.0:  # close
            press = np.array((0, self.press_m, 0))
            return np.array((self.start + g - press, self.start - g + press))
        return None  # after the grasp, the object's target drives the feet

    def _object_target(self, t: float) -> np.ndarray:
        lift = self.start + (0, 0, 0.15)
        if t < 10.0:
            a = min(max((t - 7.0) / 3.0, 0.0), 1.0)
            return self.start + a * (lift - self.start)
        a = min((t - 10.0) / 4.0, 1.0)
        return lift + a * (self.front - lift)

    def act(self, percept, rng):
        p, t = self.p, percept.t_s
        coordinated = percept.mode in ("coordinated", "released")
        if percept.mode in ("coordinated",) or (not coordinated and t > 7.0 and not
                                                 self.released and self._grasp_force(percept)):
            self.grasp_seen = True
        xi_t = np.zeros((2, 5))
        release = t > 17.0
        if release:
            self.released = True
        if not self.grasp_seen or t < 7.0:
            targets = self._targets(t, percept)
            xi_t = self._servo_palms(targets, percept)
        elif not release:
            obj_t = self._object_target(t)
            if coordinated:
                xi_t = self._servo_center(obj_t, percept)
                if p.strategy == "C":
                    xi_t[1, 4] = self.squeeze_yaw_rad
            else:
                g = np.array((0, self.half_w, 0))
                press = np.array((0, self.press_m, 0))
                targets = np.array((obj_t + g - press, obj_t - g + press))
                xi_t = self._servo_palms(targets, percept, gain=0.0)
        else:  # open and go back to rest
            if coordinated:
                xi_t = self._servo_center(self.front, percept)
                xi_t[1, 4] = -math.radians(25.0)
            elif percept.mode == "fetching":
                xi_t = feet_for_attractors(p, percept.palm_position_m)
            else:
                a = min((t - 17.0) / 3.0, 1.0)
                g = np.array((0, self.half_w + 0.1, 0))
                opened = np.array((self.front + g, self.front - g))
                targets = opened + max(0.0, (t - 20.0) / 3.0) * (self.rest - opened) \
                    if t > 20.0 else self.front + a * (opened - self.front)
                if t > 23.0:
                    targets = self.rest
                xi_t = self._servo_palms(targets, percept, gain=0.0)
        return np.array([foot_impedance(xi_t[i], percept.xi[i], percept.xi_dot[i])
                         for i in (0, 1)])

    def _grasp_force(self, percept) -> bool:
        # Felt: the reflected force pushes both feet outward.
        return percept.tau_rendered[0, 0] < -2.0 and percept.tau_rendered[1, 0] > 2.0

    def _servo_palms(self, targets, percept, gain: float = 1.0) -> np.ndarray:
        """Feet for the palm targets, corrected by integrating the seen palm error."""
        err = targets - percept.palm_position_m
        err[:, 1] = 0.0  # pressing along y is intended: do not integrate it away
        self.correction += gain * self.p.timing.control_dt_s * err
        self.correction = np.clip(self.correction, -0.05, 0.05)
        self.center_xi = None
        return feet_for_attractors(self.p, targets + self.correction)

    def _servo_center(self, obj_target, percept) -> np.ndarray:
        """Dominant (right) foot moves the centre towards the object target (eq. 21)."""
        if self.center_xi is None:
            self.center_xi = percept.xi[1].copy()
            self.center_xi[3:] = 0.0
        err = obj_target - percept.object_position_m
        step = 1.5 * self.p.timing.control_dt_s * err
        Y = self.Yp_c
        self.center_xi[0] += step[1] / Y[1, 0]
        self.center_xi[1] += step[0] / Y[0, 1]
        self.center_xi[2] += step[2] / Y[2, 2]
        lim = np.array(self.p.platform.joint_limit) * 0.9
        self.center_xi = np.clip(self.center_xi, -lim, lim)
        xi = np.zeros((2, 5))
        xi[1] = self.center_xi
        return xi
