"""What a strategy is built from, reads, remembers and writes, as named structs.

Every struct is a :class:`typing.NamedTuple` of numbers and numpy arrays, so that the compiled
tick (numba) and plain Python read the same fields by name. Per-side arrays are indexed
``[side]`` with 0 = left, 1 = right (the person's left/right); every vector is in the world
frame (= the right robot's base frame, reference-data §1b).

- :class:`StrategyConstants`: the parameters of one strategy (Appendix B, the lab code) and the
  tele-functioning matrices built from them; constant during a trial.
- :class:`StrategyState`: the strategy's memory between ticks (mode, grasp window, damping
  basis, latched x_0^D and centre offset, fetched feet); the tick updates it in place,
  :meth:`SharedControl.step` works on a copy.
- :class:`Sensed`: one tick's sensor readings (arms and platforms).
- :class:`TickOutput`: everything one tick computes: the command and its telemetry.

The constants are a named tuple while they are built (a variant adapts them with
``_replace``) and a record (:func:`fourarm.jit.as_record`) once the tick runs; state, readings
and output are records. A record is one pointer to compiled code, however many fields it
has, and numpy gives it the same attribute access in Python (``state.mode``,
``out.force_control_n``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fourarm.control.telefunction import (
    fetch_map,
    force_map_coordinated,
    force_map_uncoordinated,
    pose_map_coordinated,
    pose_map_uncoordinated,
)
from fourarm.jit import as_record
from fourarm.params.lwr import JOINT_LIMITS_DEG, VELOCITY_LIMITS_DEG_S
from fourarm.params.model import Params
from fourarm.percept import MODE_NAMES

LEFT, RIGHT = 0, 1
# modes of Figure 4 (integers in the compiled tick, names in telemetry and logs)
INDIVIDUAL, COORDINATED, RELEASED, FETCHING = 0, 1, 2, 3
MODE_CODES = {name: code for code, name in enumerate(MODE_NAMES)}
MODES = MODE_NAMES


class StrategyConstants(NamedTuple):
    """One strategy's constants (SI units; sources in ``fourarm.params.model``)."""

    force_assistance: bool  # U+F, C+F
    coordination: bool  # C, C+F
    dominant_foot: int  # j of eqs. 21-22 (LEFT or RIGHT)
    latch_center_offset: bool  # reading 8
    latch_measured_distance: bool  # eq. 19: x_0^D = x^D (else P x^D)
    d1_n_s_per_m: float  # damping along the desired velocity (eq. 3)
    d2_n_s_per_m: float  # damping orthogonal to it
    orientation_gain_per_s: float  # k_omega of Appendix B
    orientation_clip_rad: float
    min_height_m: float
    speed_limit_individual_m_s: float
    speed_limit_coordinated_m_s: float
    damping_basis_min_speed_m_s: float
    grasp_threshold_n: float  # epsilon_F of eq. 12
    target_force_individual_n: float  # F_T of eq. 11
    target_force_coordinated_n: float  # F_T of eq. 20
    modulation_a_n: float  # a, b of eq. 31 (C+F target forces)
    modulation_b_n: float
    min_palm_separation_m: float
    release_margin_m: float  # epsilon_D = ||x_0^D|| + margin (Figure 4)
    fetch_tolerance_m: float  # epsilon_x (Figure 4)
    fetch_cue_limit_n: float  # bound of the eq. 23 cue
    roll_deadzone_rad: float
    yaw_deadzone_rad: float
    self_rotation_limit_rad_s: float
    squeeze_speed_limit_m_s: float
    orientation_stiffness: np.ndarray  # (3,) K_o of eq. 4 (N·m/rad)
    orientation_damping: np.ndarray  # (3,) D_o of eq. 4 (N·m·s/rad)
    attractor_gain_per_s: np.ndarray  # (3,) A of eq. 7
    center_gain_per_s: np.ndarray  # (3,) A^C of eq. 16
    distance_gain_per_s: np.ndarray  # (3,) A^D of eq. 16
    distance_projection: np.ndarray  # (3,) P of eq. 19 (diagonal)
    attractor_offset_m: np.ndarray  # (3,) x_o of eq. 8
    palm_normal_desired: np.ndarray  # (2, 3) z_o,d^L, z_o,d^R
    platform_stiffness: np.ndarray  # (5,) K_M of eq. 6 (SI)
    platform_damping: np.ndarray  # (5,) D_M of eq. 6 (SI)
    haptic_limit: np.ndarray  # (5,) bound of tau_d
    effort_limit: np.ndarray  # (5,) bound of tau_M,c
    pose_map_individual: np.ndarray  # (4, 5) Upsilon_p^U of eq. 8
    pose_map_coordinated: np.ndarray  # (5, 5) Upsilon_p^C of eq. 21
    force_map_individual: np.ndarray  # (5, 3) Upsilon_F^U of eqs. 9, 13
    force_map_coordinated: np.ndarray  # (5, 3) Upsilon_F^C of eqs. 22, 25
    fetch_map: np.ndarray  # (5, 3) Omega_F^C of eq. 23
    window_ticks: int  # n of eq. 12
    # safety (fourarm.strategies.safety; SafetyParams)
    force_command_limit_n: float  # bound on ||F_R,c||
    torque_command_limit_nm: float  # bound on ||T_R,c||
    quat_norm_tolerance: float  # | |q|^2 - 1 | beyond which a palm quaternion is not a rotation
    sensor_max_age_s: float  # a sample older than this is stale
    network_delay_s: float  # the platforms' samples may be this much older (the network)
    future_tolerance_s: float  # a sample stamped later than the tick by more is invalid
    palm_speed_bound_m_s: float
    palm_angvel_bound_rad_s: float
    force_sensor_range_n: float
    platform_range: np.ndarray  # (5,) beyond this a platform reading is invalid
    platform_speed_bound: np.ndarray  # (5,)
    workspace_min_m: np.ndarray  # (3,) the palms' box, world frame
    workspace_max_m: np.ndarray  # (3,)
    palm_speed_fault_m_s: float
    palm_speed_fault_ticks: int
    palm_chatter_m_s: float
    joint_position_stop_rad: np.ndarray  # (7,) |q| beyond this stops the robots
    joint_speed_stop_rad_s: np.ndarray  # (7,) |qdot| beyond this stops the robots
    invalid_ticks_to_stop: int
    # passivity (fourarm.strategies.passivity; PassivityParams)
    energy_tanks: bool
    tank_initial_robot_j: float
    tank_initial_platform_j: float
    tank_min_j: float
    tank_max_j: float
    share_to_robots_per_s: float
    share_to_platforms_per_s: float
    share_level_j: float
    pool_rate_per_s: float


QUAT_NORM_TOLERANCE = 2e-3  # |q|^2 - 1 beyond which a palm quaternion is not a rotation


def strategy_constants(p: Params) -> StrategyConstants:
    """The constants of ``p.strategy`` from the parameters."""
    m, a, g, c, sf = p.mapping, p.arm, p.grasp, p.coordination, p.safety
    f = np.array
    return StrategyConstants(
        force_assistance=bool(p.force_assistance),
        coordination=bool(p.coordination_assistance),
        dominant_foot=RIGHT if c.dominant_foot == "right" else LEFT,
        latch_center_offset=bool(c.latch_center_offset),
        latch_measured_distance=c.distance_latch == "measured",
        d1_n_s_per_m=float(a.damping_task_n_s_per_m),
        d2_n_s_per_m=float(a.damping_orthogonal_n_s_per_m),
        orientation_gain_per_s=float(a.orientation_gain_k_omega_per_s),
        orientation_clip_rad=float(a.orientation_error_clip_rad),
        min_height_m=float(a.min_height_m),
        speed_limit_individual_m_s=float(a.speed_limit_individual_m_per_s),
        speed_limit_coordinated_m_s=float(a.speed_limit_coordinated_m_per_s),
        damping_basis_min_speed_m_s=float(a.damping_basis_min_speed_m_per_s),
        grasp_threshold_n=float(g.threshold_n),
        target_force_individual_n=float(g.target_force_uncoordinated_n),
        target_force_coordinated_n=float(g.target_force_coordinated_n),
        modulation_a_n=float(g.modulation_a_n),
        modulation_b_n=float(g.modulation_b_n),
        min_palm_separation_m=float(g.min_palm_separation_m),
        release_margin_m=float(c.release_margin_m),
        fetch_tolerance_m=float(c.fetch_tolerance_m),
        fetch_cue_limit_n=float(m.fetch_cue_limit_n),
        roll_deadzone_rad=math.radians(m.roll_deadzone_deg),
        yaw_deadzone_rad=math.radians(m.yaw_deadzone_deg),
        self_rotation_limit_rad_s=float(c.self_rotation_limit_rad_s),
        squeeze_speed_limit_m_s=float(c.squeeze_speed_limit_m_s),
        orientation_stiffness=f(a.orientation_stiffness_nm_per_rad, dtype=float),
        orientation_damping=f(a.orientation_damping_nm_s_per_rad, dtype=float),
        attractor_gain_per_s=f(a.attractor_gain_per_s, dtype=float),
        center_gain_per_s=f(c.center_gain_per_s, dtype=float),
        distance_gain_per_s=f(c.distance_gain_per_s, dtype=float),
        distance_projection=f(c.distance_projection, dtype=float),
        attractor_offset_m=f(a.attractor_offset_m, dtype=float),
        palm_normal_desired=f((a.palm_normal_desired_left, a.palm_normal_desired_right),
                              dtype=float),
        platform_stiffness=f(p.platform.stiffness_si(), dtype=float),
        platform_damping=f(p.platform.damping_si(), dtype=float),
        haptic_limit=f(p.platform.haptic_limit, dtype=float),
        effort_limit=f(p.platform.effort_limit, dtype=float),
        pose_map_individual=pose_map_uncoordinated(m),
        pose_map_coordinated=pose_map_coordinated(m),
        force_map_individual=force_map_uncoordinated(m, p.feedback_alpha_individual()),
        force_map_coordinated=force_map_coordinated(m, p.feedback_alpha_coordinated(),
                                                    c.dominant_foot),
        fetch_map=fetch_map(m),
        window_ticks=int(g.window_ticks),
        force_command_limit_n=float(sf.force_command_limit_n),
        torque_command_limit_nm=float(sf.torque_command_limit_nm),
        quat_norm_tolerance=QUAT_NORM_TOLERANCE,
        sensor_max_age_s=float(p.timing.sensor_max_age_s),
        network_delay_s=float(p.delay.platform_to_robot_s + p.delay.jitter_s),
        future_tolerance_s=float(sf.future_tolerance_s),
        palm_speed_bound_m_s=float(sf.palm_speed_bound_m_s),
        palm_angvel_bound_rad_s=float(sf.palm_angvel_bound_rad_s),
        force_sensor_range_n=float(sf.force_sensor_range_n),
        platform_range=f(p.platform.joint_limit, dtype=float) * (1.0 + sf.platform_range_margin),
        platform_speed_bound=f(sf.platform_speed_bound, dtype=float),
        workspace_min_m=f(sf.workspace_min_m, dtype=float),
        workspace_max_m=f(sf.workspace_max_m, dtype=float),
        palm_speed_fault_m_s=float(sf.palm_speed_fault_m_s),
        palm_speed_fault_ticks=int(sf.palm_speed_fault_ticks),
        palm_chatter_m_s=float(sf.palm_chatter_m_s),
        joint_position_stop_rad=np.radians(np.array(JOINT_LIMITS_DEG, dtype=float)
                                           - sf.joint_limit_margin_deg),
        joint_speed_stop_rad_s=np.radians(np.array(VELOCITY_LIMITS_DEG_S, dtype=float)
                                          * sf.joint_speed_fraction),
        invalid_ticks_to_stop=int(sf.invalid_ticks_to_stop),
        energy_tanks=bool(p.passivity.energy_tanks),
        tank_initial_robot_j=float(p.passivity.robot_initial_energy_j),
        tank_initial_platform_j=float(p.passivity.platform_initial_energy_j),
        tank_min_j=float(p.passivity.min_energy_j),
        tank_max_j=float(p.passivity.max_energy_j),
        share_to_robots_per_s=float(p.passivity.share_to_robots_per_s),
        share_to_platforms_per_s=float(p.passivity.share_to_platforms_per_s),
        share_level_j=float(p.passivity.share_level_j),
        pool_rate_per_s=float(p.passivity.pool_rate_per_s),
    )


class StrategyState(NamedTuple):
    """The strategy's memory between ticks (held as a record: see :func:`initial_state`)."""

    mode: int  # INDIVIDUAL, COORDINATED, RELEASED or FETCHING
    window_n: np.ndarray  # (2, n) the last n normal forces of each arm (eq. 12), a ring
    window_count: int  # samples seen, up to n
    window_index: int  # next slot of the ring
    damping_dir: np.ndarray  # (2, 3) first eigenvector of D (eq. 3), kept at rest
    distance_latched_m: np.ndarray  # (3,) x_0^D latched at the grasp (eq. 19)
    center_offset_m: np.ndarray  # (3,) latched centre offset (reading 8)
    fetched: np.ndarray  # (2,) bool: each foot has fetched its robot (Figure 4)
    has_grasped_once: bool
    # safety (fourarm.strategies.safety)
    last_t_s: float  # the tick time of the last usable sample (-inf before)
    last_sample_t_s: np.ndarray  # (4,) its source time stamps (arm L, arm R, platform L, R)
    invalid_streak: int  # unusable samples in a row
    palm_over_ticks: np.ndarray  # (2,) int: ticks in a row over palm_speed_fault_m_s
    palm_last_velocity_m_s: np.ndarray  # (2, 3) the last usable sample's palm velocities
    palm_last_change_m_s: np.ndarray  # (2, 3) their change at that tick
    palm_chatter_ticks: np.ndarray  # (2,) int: ticks in a row chattering
    fault_reason: int  # latched safe stop (0: none; codes of fourarm.strategies.safety)
    fault_detail: int  # for a run of unusable samples: the last one's reason
    fault_t_s: float  # when it latched (NaN: never)
    tank_j: np.ndarray  # (2,) the robots' energy tanks (J; fourarm.strategies.passivity)


def initial_state(k) -> np.record:
    """Before the first tick: individual control, empty grasp window (a record; its fields
    are the names of :class:`StrategyState`)."""
    return as_record(StrategyState(
        mode=INDIVIDUAL, window_n=np.zeros((2, int(k.window_ticks))), window_count=0,
        window_index=0, damping_dir=np.array(k.palm_normal_desired), distance_latched_m=np.zeros(3),
        center_offset_m=np.zeros(3), fetched=np.zeros(2, dtype=np.bool_),
        has_grasped_once=False, last_t_s=-np.inf, last_sample_t_s=np.full(4, -np.inf),
        invalid_streak=0, palm_over_ticks=np.zeros(2, dtype=np.int64),
        palm_last_velocity_m_s=np.full((2, 3), np.nan), palm_last_change_m_s=np.zeros((2, 3)),
        palm_chatter_ticks=np.zeros(2, dtype=np.int64), fault_reason=0,
        fault_detail=0, fault_t_s=np.nan,
        tank_j=np.full(2, float(k.tank_initial_robot_j))))[0]


def record_array(r: np.record) -> np.ndarray:
    """A one-element record array holding a copy of the record ``r``."""
    return np.array([r], dtype=r.dtype)


def mode_name(state) -> str:
    return MODE_NAMES[int(state.mode)]


class Sensed(NamedTuple):
    """One tick's sensor readings (world frame, SI), held as a record (:func:`empty_sensed`)."""

    palm_position_m: np.ndarray  # (2, 3)
    palm_velocity_m_s: np.ndarray  # (2, 3)
    palm_quat_wxyz: np.ndarray  # (2, 4)
    palm_angvel_rad_s: np.ndarray  # (2, 3)
    palm_force_n: np.ndarray  # (2, 3) F_R,m of eq. 1, processed (bias, tool gravity, filter)
    xi: np.ndarray  # (2, 5) platform coordinates (x, y, pitch, roll, yaw), m and rad
    xi_dot: np.ndarray  # (2, 5)
    t_s: float  # the tick's time (s, the clock of the sample times)
    sample_t_s: np.ndarray  # (4,) when each source was sampled: arm L, arm R, platform L, R
    joint_position_rad: np.ndarray  # (2, 7) arm joints (used where joints_known)
    joint_velocity_rad_s: np.ndarray  # (2, 7)
    joints_known: bool  # the joint readings are given (hardware drivers may omit them)
    energy_in_j: np.ndarray  # (2,) energy the platforms' tanks sent the robots' (J)


_EMPTY_SENSED = None


def empty_sensed() -> np.ndarray:
    """Zero readings: a fresh one-element record array (compiled code takes ``[0]``; passing
    a record array from Python costs ~0.5 µs, a bare ``numpy.record`` ~7 µs)."""
    global _EMPTY_SENSED
    if _EMPTY_SENSED is None:
        z = np.zeros
        _EMPTY_SENSED = as_record(Sensed(z((2, 3)), z((2, 3)), z((2, 4)), z((2, 3)), z((2, 3)),
                                         z((2, 5)), z((2, 5)), 0.0, z(4), z((2, 7)),
                                         z((2, 7)), False, z(2))).dtype
    return np.zeros(1, dtype=_EMPTY_SENSED)


class TickOutput(NamedTuple):
    """What one tick writes: the command (first six fields) and its telemetry (a record:
    :func:`empty_output`)."""

    palm_velocity_desired_m_s: np.ndarray  # (2, 3) xdot_d after saturation
    palm_angvel_desired_rad_s: np.ndarray  # (2, 3) omega_d
    force_control_n: np.ndarray  # (2, 3) F_R,c of eq. 3
    torque_control_nm: np.ndarray  # (2, 3) T_R,c of eq. 4
    platform_torque_reflected: np.ndarray  # (2, 5) tau_d, clipped
    platform_torque_command: np.ndarray  # (2, 5) tau_M,c of eq. 6, within the effort limits
    force_normal_meas_n: np.ndarray  # (2,) -F_R,m . z_o, positive when pressing
    force_normal_des_n: np.ndarray  # (2,) F_d of eqs. 11 / 20
    force_window_mean_n: np.ndarray  # (2,) mu_F of eq. 12
    attractor_m: np.ndarray  # (2, 3) x_d^i (eq. 8, or x_d^C -/+ x_d^D / 2 when coordinated)
    palm_normal_desired: np.ndarray  # (2, 3) z_o,d^i
    self_rotation_rad_s: np.ndarray  # (2,) omega_h^i (coordinated: omega_h . n^i)
    squeeze_rate_m_s: float  # xdot_h
    distance_norm_m: float  # ||x^D||
    release_distance_m: float  # epsilon_D (nan before the first grasp)
    grasped: bool  # eq. 12
    input_valid: bool  # False when the tick held on a bad sample
    hold_reason: int  # why the tick held (0: it did not; fourarm.strategies.safety.REASONS)
    faulted: bool  # a latched safe stop is in force
    energy_out_j: np.ndarray  # (2,) energy the robots' tanks send the platforms' (J)
    tank_scale: np.ndarray  # (2,) alpha of each arm's wrench (1: unscaled)
    port_power_w: np.ndarray  # (2,) each arm's port power after scaling (W)


_EMPTY_OUTPUT = None


def empty_output() -> np.ndarray:
    """A fresh one-element output record array."""
    global _EMPTY_OUTPUT
    if _EMPTY_OUTPUT is None:
        z = np.zeros
        _EMPTY_OUTPUT = as_record(TickOutput(
            z((2, 3)), z((2, 3)), z((2, 3)), z((2, 3)), z((2, 5)), z((2, 5)), z(2), z(2), z(2),
            z((2, 3)), z((2, 3)), z(2), 0.0, 0.0, 0.0, False, True, 0, False, z(2),
            np.ones(2), z(2))).dtype
    out = np.zeros(1, dtype=_EMPTY_OUTPUT)
    out["tank_scale"] = 1.0  # unscaled until the passivity layer says otherwise
    return out
