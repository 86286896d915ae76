"""From a desired palm motion to the arm's Cartesian command: the saturations of the lab code,
the passive DS impedance (eq. 3) and the orientation PD (eq. 4, Appendix B)."""

from __future__ import annotations

import numpy as np

from fourarm.control import laws
from fourarm.jit import jit
from fourarm.strategies.state import Sensed, StrategyConstants, StrategyState, TickOutput


@jit
def arm_command(k: StrategyConstants, s: StrategyState, x: Sensed, i: int,
                v_desired: np.ndarray, omega_h_world: np.ndarray, speed_limit_m_s: float,
                dt_s: float, out: TickOutput) -> None:
    """Arm ``i``: bound the desired velocity (speed limit, minimum height), update the damping
    basis, then F_R,c (eq. 3) and T_R,c with omega_d (eq. 4) into ``out``. The desired palm
    normal is ``out.palm_normal_desired[i]``."""
    v = laws.saturate_speed(v_desired, speed_limit_m_s)
    v = laws.limit_descent(v, x.palm_position_m[i, 2], k.min_height_m, dt_s)
    out.palm_velocity_desired_m_s[i] = v
    e = laws.damping_direction(s.damping_dir[i], v, k.damping_basis_min_speed_m_s)
    s.damping_dir[i] = e
    out.force_control_n[i] = laws.ds_impedance_force(
        v, x.palm_velocity_m_s[i], s.damping_dir[i], k.d1_n_s_per_m, k.d2_n_s_per_m)
    torque, omega_d = laws.orientation_command(
        x.palm_quat_wxyz[i], out.palm_normal_desired[i], omega_h_world,
        x.palm_angvel_rad_s[i], k.orientation_stiffness, k.orientation_damping,
        k.orientation_gain_per_s, k.orientation_clip_rad)
    out.torque_control_nm[i] = torque
    out.palm_angvel_desired_rad_s[i] = omega_d


@jit
def hold(k: StrategyConstants, x: Sensed, out: TickOutput) -> None:
    """The safe command on a bad sample: no desired motion, no reflected torque, only damping
    on whatever feedback is finite (arms: -d2 v, -D_o omega; platforms: -D_M xi_dot, within
    the effort limits). The state is left as it was."""
    out.grasped[0] = False
    out.input_valid[0] = False
    out.squeeze_rate_m_s[0] = 0.0
    out.distance_norm_m[0] = np.nan
    out.release_distance_m[0] = np.nan
    for i in range(2):
        out.force_normal_meas_n[i] = np.nan
        out.force_normal_des_n[i] = 0.0
        out.force_window_mean_n[i] = np.nan
        out.self_rotation_rad_s[i] = 0.0
        for r in range(3):
            v = x.palm_velocity_m_s[i, r]
            w = x.palm_angvel_rad_s[i, r]
            out.palm_velocity_desired_m_s[i, r] = 0.0
            out.palm_angvel_desired_rad_s[i, r] = 0.0
            out.attractor_m[i, r] = np.nan
            out.palm_normal_desired[i, r] = k.palm_normal_desired[i, r]
            out.force_control_n[i, r] = -k.d2_n_s_per_m * (v if np.isfinite(v) else 0.0)
            out.torque_control_nm[i, r] = -k.orientation_damping[r] * (
                w if np.isfinite(w) else 0.0)
        for r in range(5):
            xd = x.xi_dot[i, r]
            out.platform_torque_reflected[i, r] = 0.0
            m = -k.platform_damping[r] * (xd if np.isfinite(xd) else 0.0)
            out.platform_torque_command[i, r] = min(max(m, -k.effort_limit[r]),
                                                    k.effort_limit[r])
