"""From a desired palm motion to the arm's Cartesian command: the saturations of the lab code,
the passive DS impedance (eq. 3) and the orientation PD (eq. 4, Appendix B)."""

from __future__ import annotations

import numpy as np

from fourarm.control import laws
from fourarm.control.spatial import copy1, copy2, fill1, fill2
from fourarm.jit import jit
from fourarm.strategies.state import Sensed, StrategyConstants, StrategyState, TickOutput


@jit
def arm_command(k: StrategyConstants, s: StrategyState, x: Sensed, i: int,
                v_desired: np.ndarray, omega_h_world: np.ndarray, speed_limit_m_s: float,
                dt_s: float, out: TickOutput) -> None:
    """Arm ``i``: bound the desired velocity (speed limit, minimum height), update the damping
    basis, then F_R,c (eq. 3) and T_R,c with omega_d (eq. 4) into ``out``, each within its
    safety bound (``safety.force_command_limit_n``, ``torque_command_limit_nm``). The desired
    palm normal is ``out.palm_normal_desired[i]``."""
    # the fields used, read once
    z, z_min, basis_min = x.palm_position_m[i, 2], k.min_height_m, k.damping_basis_min_speed_m_s
    d1, d2, basis, vel = k.d1_n_s_per_m, k.d2_n_s_per_m, s.damping_dir, x.palm_velocity_m_s[i]
    quat, angvel, z_od = x.palm_quat_wxyz[i], x.palm_angvel_rad_s[i], out.palm_normal_desired[i]
    k_o, d_o = k.orientation_stiffness, k.orientation_damping
    k_omega, clip = k.orientation_gain_per_s, k.orientation_clip_rad
    v_out, f_out = out.palm_velocity_desired_m_s, out.force_control_n
    t_out, w_out = out.torque_control_nm, out.palm_angvel_desired_rad_s
    v = laws.saturate_speed(v_desired, speed_limit_m_s)
    v = laws.limit_descent(v, z, z_min, dt_s)
    copy1(v_out[i], v)
    copy1(basis[i], laws.damping_direction(basis[i], v, basis_min))
    force = laws.ds_impedance_force(v, vel, basis[i], d1, d2)
    copy1(f_out[i], laws.saturate_wrench(force, k.force_command_limit_n))  # safety bound
    torque, omega_d = laws.orientation_command(quat, z_od, omega_h_world, angvel, k_o, d_o,
                                               k_omega, clip)
    copy1(t_out[i], laws.saturate_wrench(torque, k.torque_command_limit_nm))
    copy1(w_out[i], omega_d)


@jit
def hold(k: StrategyConstants, x: Sensed, out: TickOutput, free_platforms: bool) -> None:
    """The safe command on a bad sample or in a safe stop: no desired motion, no reflected
    torque, only damping on whatever feedback is finite (arms: -d2 v, -D_o omega, within the
    wrench bounds, finite for any input); platforms: -D_M xi_dot within the effort limits, or
    no torque at all when ``free_platforms`` (the safe stop frees the feet). The state is left
    as it was."""
    out.grasped = False
    out.input_valid = False
    out.squeeze_rate_m_s = 0.0
    out.distance_norm_m = np.nan
    out.release_distance_m = np.nan
    fill1(out.force_normal_meas_n, np.nan)
    fill1(out.force_normal_des_n, 0.0)
    fill1(out.force_window_mean_n, np.nan)
    fill1(out.self_rotation_rad_s, 0.0)
    fill2(out.palm_velocity_desired_m_s, 0.0)
    fill2(out.palm_angvel_desired_rad_s, 0.0)
    fill2(out.attractor_m, np.nan)
    copy2(out.palm_normal_desired, k.palm_normal_desired)
    fill2(out.platform_torque_reflected, 0.0)
    fill1(out.energy_out_j, 0.0)  # no passivity bookkeeping on a held tick (its damping
    fill1(out.tank_scale, 1.0)  # only dissipates)
    fill1(out.port_power_w, 0.0)
    vel, angvel, xi_dot = x.palm_velocity_m_s, x.palm_angvel_rad_s, x.xi_dot
    force, torque, plat = out.force_control_n, out.torque_control_nm, out.platform_torque_command
    d_o, d_m, effort = k.orientation_damping, k.platform_damping, k.effort_limit
    f, t = np.empty(3), np.empty(3)
    for i in range(2):
        # damping only on a speed that can be a measurement (finite, within its bound)
        v_ok = _within(vel[i], k.palm_speed_bound_m_s)
        w_ok = _within(angvel[i], k.palm_angvel_bound_rad_s)
        for r in range(3):
            f[r] = -k.d2_n_s_per_m * vel[i, r] if v_ok else 0.0
            t[r] = -d_o[r] * angvel[i, r] if w_ok else 0.0
        copy1(force[i], laws.saturate_wrench(f, k.force_command_limit_n))
        copy1(torque[i], laws.saturate_wrench(t, k.torque_command_limit_nm))
        for r in range(5):
            xd = xi_dot[i, r]
            ok = np.isfinite(xd) and abs(xd) <= k.platform_speed_bound[r]
            m = -d_m[r] * xd if ok else 0.0
            plat[i, r] = 0.0 if free_platforms else min(max(m, -effort[r]), effort[r])


@jit
def _within(v: np.ndarray, bound: float) -> bool:
    """A finite 3-vector with norm <= bound."""
    n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    return np.isfinite(n2) and n2 <= bound * bound
