"""What the hardware-facing :meth:`SharedControl.step` reads and returns (the compiled tick
works on the structs of :mod:`fourarm.strategies.state`).

Every per-side array is indexed ``[side]`` with 0 = left, 1 = right (the person's left/right),
and every vector is in the world frame (= the right robot's base frame, reference-data §1b).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Observation:
    """Sensor readings of one control tick.

    palm_force_n is F_R,m of eq. 1: the external force the environment applies on each palm,
    world frame, after bias removal, tool-gravity removal and filtering (while a palm presses
    an object it points against the palm normal). ``sample_t_s`` holds the time stamps of the
    four sources (arm L, arm R, platform L, platform R); None means "fresh now".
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


@dataclass(frozen=True)
class Command:
    """What the strategy asks of the robots and the platforms."""

    palm_velocity_desired_m_s: np.ndarray  # (2, 3) xdot_d after saturation
    palm_angvel_desired_rad_s: np.ndarray  # (2, 3) omega_d
    force_control_n: np.ndarray  # (2, 3) F_R,c of eq. 3
    torque_control_nm: np.ndarray  # (2, 3) T_R,c of eq. 4
    platform_torque_reflected: np.ndarray  # (2, 5) tau_d (eqs. 9, 13, 22, 23, 25), clipped
    platform_torque_command: np.ndarray  # (2, 5) tau_M,c of eq. 6, within the effort limits


@dataclass(frozen=True)
class Telemetry:
    """Everything a plot, a log or the task monitor needs about the tick."""

    mode: str
    grasped: bool
    coordinated: bool
    input_valid: bool
    hold_reason: str
    force_normal_meas_n: np.ndarray  # (2,) -F_R,m . z_o, positive when pressing
    force_normal_des_n: np.ndarray  # (2,) F_d of eqs. 11 / 20 (0 without force assistance)
    force_window_mean_n: np.ndarray  # (2,) mu_F of eq. 12
    attractor_m: np.ndarray  # (2, 3) x_d^i (eq. 8, or x_d^C -/+ x_d^D / 2 when coordinated)
    palm_normal_desired: np.ndarray  # (2, 3) z_o,d^i
    squeeze_rate_m_s: float  # xdot_h
    self_rotation_rad_s: np.ndarray  # (2,) omega_h^i (coordinated: omega_h on both)
    distance_norm_m: float  # ||x^D||
    release_distance_m: float  # epsilon_D (nan before the first grasp)
    fetched: tuple  # (bool, bool)
