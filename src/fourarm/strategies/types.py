"""What the hardware-facing :meth:`SharedControl.step` reads and returns (the compiled tick
works on the structs of :mod:`fourarm.strategies.state`).

Every per-side array is indexed ``[side]`` with 0 = left, 1 = right (the person's left/right),
and every vector is in the world frame (= the right robot's base frame, reference-data §1b).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fourarm.strategies.state import COORDINATED, MODE_NAMES, RELEASED


@dataclass(frozen=True)
class Observation:
    """Sensor readings of one control tick.

    palm_force_n is F_R,m of eq. 1: the external force the environment applies on each palm,
    world frame, after bias removal, tool-gravity removal and filtering (while a palm presses
    an object it points against the palm normal). ``sample_t_s`` holds the time stamps of the
    four sources (arm L, arm R, platform L, platform R), on the clock of ``t_s``; None means
    "fresh now". The joint readings are optional; given, the safety layer also watches the
    joints' position and velocity limits.
    """

    t_s: float
    palm_position_m: np.ndarray  # (2, 3)
    palm_velocity_m_s: np.ndarray  # (2, 3)
    palm_quat_wxyz: np.ndarray  # (2, 4)
    palm_angvel_rad_s: np.ndarray  # (2, 3)
    palm_force_n: np.ndarray  # (2, 3)
    xi: np.ndarray  # (2, 5) platform coordinates (x, y, pitch, roll, yaw), m and rad
    xi_dot: np.ndarray  # (2, 5)
    sample_t_s: np.ndarray | None = None  # (4,)
    joint_position_rad: np.ndarray | None = None  # (2, 7)
    joint_velocity_rad_s: np.ndarray | None = None  # (2, 7)

    @classmethod
    def from_sensed(cls, x) -> Observation:
        """A copy of a loop's :class:`~fourarm.strategies.state.Sensed` record as an
        observation (what that tick's strategy step read)."""
        known = bool(x.joints_known)
        return cls(float(x.t_s), x.palm_position_m.copy(), x.palm_velocity_m_s.copy(),
                   x.palm_quat_wxyz.copy(), x.palm_angvel_rad_s.copy(), x.palm_force_n.copy(),
                   x.xi.copy(), x.xi_dot.copy(), x.sample_t_s.copy(),
                   x.joint_position_rad.copy() if known else None,
                   x.joint_velocity_rad_s.copy() if known else None)


class _RecordView:
    """Read-only named access to the fields of a tick's output record (no copies: a view is
    built in a fraction of a microsecond, each field is read when asked for)."""

    __slots__ = ("_out",)

    def __init__(self, out: np.record):
        self._out = out

    def __repr__(self) -> str:
        names = ", ".join(f"{n}={getattr(self, n)!r}" for n in self.FIELDS)
        return f"{type(self).__name__}({names})"


def _field(name: str, doc: str, kind=None):
    if kind is None:
        return property(lambda self: self._out[name], doc=doc)
    return property(lambda self: kind(self._out[name]), doc=doc)


class Command(_RecordView):
    """What the strategy asks of the robots and the platforms (a view of the tick's output)."""

    FIELDS = ("palm_velocity_desired_m_s", "palm_angvel_desired_rad_s", "force_control_n",
              "torque_control_nm", "platform_torque_reflected", "platform_torque_command")
    palm_velocity_desired_m_s = _field("palm_velocity_desired_m_s",
                                       "(2, 3) xdot_d after saturation (m/s)")
    palm_angvel_desired_rad_s = _field("palm_angvel_desired_rad_s", "(2, 3) omega_d (rad/s)")
    force_control_n = _field("force_control_n", "(2, 3) F_R,c of eq. 3 (N)")
    torque_control_nm = _field("torque_control_nm", "(2, 3) T_R,c of eq. 4 (N·m)")
    platform_torque_reflected = _field(
        "platform_torque_reflected", "(2, 5) tau_d (eqs. 9, 13, 22, 23, 25), clipped")
    platform_torque_command = _field(
        "platform_torque_command", "(2, 5) tau_M,c of eq. 6, within the effort limits")


class Telemetry(_RecordView):
    """Everything a plot, a log or the task monitor needs about the tick (a view of the
    tick's output, with the mode and fetched feet of the state after it)."""

    __slots__ = ("_mode", "_fetched", "hold_reason")
    FIELDS = ("mode", "grasped", "coordinated", "input_valid", "hold_reason", "faulted",
              "force_normal_meas_n", "force_normal_des_n", "force_window_mean_n",
              "attractor_m", "palm_normal_desired", "squeeze_rate_m_s", "self_rotation_rad_s",
              "distance_norm_m", "release_distance_m", "fetched")

    def __init__(self, out: np.record, mode: int, fetched: tuple, hold_reason: str = ""):
        super().__init__(out)
        self._mode = mode
        self._fetched = fetched
        self.hold_reason = hold_reason  # why the tick held ('' when it did not)

    @property
    def mode(self) -> str:
        """individual, coordinated, released or fetching (Figure 4)."""
        return MODE_NAMES[self._mode]

    @property
    def coordinated(self) -> bool:
        """The robots coordinate (modes coordinated and released)."""
        return self._mode in (COORDINATED, RELEASED)

    @property
    def fetched(self) -> tuple:
        """(bool, bool): each foot has fetched its robot (Figure 4)."""
        return self._fetched

    grasped = _field("grasped", "eq. 12", bool)
    input_valid = _field("input_valid", "False when the tick held on a bad sample", bool)
    faulted = _field("faulted", "a latched safe stop is in force (reset needed)", bool)
    force_normal_meas_n = _field("force_normal_meas_n",
                                 "(2,) -F_R,m . z_o, positive when pressing (N)")
    force_normal_des_n = _field("force_normal_des_n", "(2,) F_d of eqs. 11 / 20 (N)")
    force_window_mean_n = _field("force_window_mean_n", "(2,) mu_F of eq. 12 (N)")
    attractor_m = _field("attractor_m", "(2, 3) x_d^i (eq. 8; coordinated x_d^C -/+ x_d^D/2)")
    palm_normal_desired = _field("palm_normal_desired", "(2, 3) z_o,d^i")
    squeeze_rate_m_s = _field("squeeze_rate_m_s", "xdot_h", float)
    self_rotation_rad_s = _field("self_rotation_rad_s", "(2,) omega_h^i")
    distance_norm_m = _field("distance_norm_m", "||x^D||", float)
    release_distance_m = _field("release_distance_m", "epsilon_D (nan before the first grasp)",
                                float)
