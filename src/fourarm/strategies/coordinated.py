"""Coordinated control after the grasp: C (eqs. 14-19, 21, 24-25) and C+F (eqs. 14-22).

One foot j (the dominant foot of the mapping) drives the centre of the palms x^C and, with its
yaw, the squeeze rate xdot_h; the distance x^D between the palms is held at the value latched
at the grasp, x_0^D.
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.control import laws
from fourarm.control.spatial import copy1, fill1
from fourarm.jit import jit
from fourarm.strategies import haptics
from fourarm.strategies.individual import map_pose, palms_separated
from fourarm.strategies.state import (
    COORDINATED,
    LEFT,
    RIGHT,
    Sensed,
    StrategyConstants,
    StrategyState,
    TickOutput,
)


@jit
def center_command(k: StrategyConstants, xi_j: np.ndarray, distance_latched_m: np.ndarray,
                   center_out: np.ndarray) -> tuple[float, float]:
    """Eq. 21 from foot j: writes x_d^C (3,) without the latched offset and returns
    (xdot_h m/s, omega_h rad/s), both bounded. x_o^C = x_o^R - x_0^D / 2 (Appendix B;
    x_o^L + x_0^D / 2 when j = L)."""
    Y, offset = k.pose_map_coordinated, k.attractor_offset_m
    roll_dz, yaw_dz = k.roll_deadzone_rad, k.yaw_deadzone_rad
    half = -0.5 if k.dominant_foot == RIGHT else 0.5
    for r in range(3):
        center_out[r] = (map_pose(Y, xi_j, roll_dz, yaw_dz, r) + offset[r]
                         + half * distance_latched_m[r])
    squeeze = map_pose(Y, xi_j, roll_dz, yaw_dz, 3)
    omega = map_pose(Y, xi_j, roll_dz, yaw_dz, 4)
    sl, ol = k.squeeze_speed_limit_m_s, k.self_rotation_limit_rad_s
    return min(max(squeeze, -sl), sl), min(max(omega, -ol), ol)


@jit
def latch(k: StrategyConstants, s: StrategyState, x: Sensed, distance_m: np.ndarray) -> None:
    """At the grasp (Figure 4): latch x_0^D (eq. 19): P x^D by default (P zeroes x and z, lab
    code), x^D as measured with ``coordination.distance_latch = "measured"``; and, with
    ``latch_center_offset`` (reading 8), the offset that keeps the palms' centre where it is
    when coordination starts."""
    s.has_grasped_once = True
    latched, offset, projection = s.distance_latched_m, s.center_offset_m, k.distance_projection
    for r in range(3):
        p = 1.0 if k.latch_measured_distance else projection[r]
        latched[r] = p * distance_m[r]  # eq. 19
    if k.latch_center_offset:
        c = np.empty(3)
        center_command(k, x.xi[k.dominant_foot], latched, c)
        pos = x.palm_position_m
        for r in range(3):
            offset[r] = 0.5 * (pos[0, r] + pos[1, r]) - c[r]
    else:
        fill1(offset, 0.0)


@jit
def coordinated(k: StrategyConstants, s: StrategyState, x: Sensed, grasped: bool,
                distance_m: np.ndarray, v_d: np.ndarray, w_h: np.ndarray,
                out: TickOutput) -> float:
    """C or C+F while coordinated or released: ``v_d`` (2, 3), ``w_h`` (2, 3), target forces,
    rendered torques, attractors and desired normals into ``out``. Returns xdot_h (m/s)."""
    j = k.dominant_foot
    held = grasped and s.mode == COORDINATED
    latched, offset, pos = s.distance_latched_m, s.center_offset_m, x.palm_position_m
    c = np.empty(3)
    squeeze, omega_h = center_command(k, x.xi[j], latched, c)
    for r in range(3):
        c[r] += offset[r]  # eq. 21 + the latched offset (reading 8)
    if c[2] < k.min_height_m:
        c[2] = k.min_height_m
    # eq. 19: the desired distance, x_0^D while the grasp holds, else the current one
    x_dd = latched.copy() if held else k.distance_projection * distance_m
    nd = math.sqrt(x_dd[0] * x_dd[0] + x_dd[1] * x_dd[1] + x_dd[2] * x_dd[2])
    n_l = x_dd / nd if nd > 1e-9 else k.palm_normal_desired[LEFT].copy()  # eq. 18
    n_r = -n_l
    separated = palms_separated(k, distance_m, n_l)
    x_c = np.empty(3)
    for r in range(3):
        x_c[r] = 0.5 * (pos[0, r] + pos[1, r])  # eq. 14
    v_c = laws.linear_ds(k.center_gain_per_s, c, x_c)  # eq. 16
    v_dd = laws.linear_ds(k.distance_gain_per_s, x_dd, distance_m)
    if squeeze > 0.0 and not separated:  # squeeze only while the palms are apart (lab code)
        squeeze = 0.0
    f_l = f_r = 0.0
    if k.force_assistance and held and separated:  # eq. 20 with Appendix B's targets
        f_l, f_r = laws.modulated_target_forces(
            v_c, n_l, n_r, k.d1_n_s_per_m, k.d1_n_s_per_m, k.target_force_coordinated_n,
            k.modulation_a_n, k.modulation_b_n)
    f_des, normals, reflected = (out.force_normal_des_n, out.palm_normal_desired,
                                 out.platform_torque_reflected)
    attractor, rotation = out.attractor_m, out.self_rotation_rad_s
    f_des[0], f_des[1] = f_l, f_r
    d1 = k.d1_n_s_per_m
    for r in range(3):  # eq. 17 (C+F) / eq. 24 (C, no target force)
        v_d[0, r] = v_c[r] - 0.5 * v_dd[r] + (f_l / d1 + squeeze) * n_l[r]
        v_d[1, r] = v_c[r] + 0.5 * v_dd[r] - (f_r / d1 + squeeze) * n_l[r]
    copy1(normals[0], n_l)
    copy1(normals[1], n_r)
    sign_j = 1.0 if j == LEFT else -1.0  # n^j
    for r in range(3):  # omega_d,h = omega_h n^j on both robots (Appendix B)
        w_h[0, r] = omega_h * sign_j * n_l[r]
        w_h[1, r] = omega_h * sign_j * n_l[r]
    fill1(reflected[1 - j], 0.0)
    haptics.reflect_coordinated(k, x.palm_force_n[j], f_des[j], normals[j], reflected[j])
    for r in range(3):
        attractor[0, r] = c[r] - 0.5 * x_dd[r]
        attractor[1, r] = c[r] + 0.5 * x_dd[r]
    for i in range(2):
        rotation[i] = (w_h[i, 0] * normals[i, 0] + w_h[i, 1] * normals[i, 1]
                       + w_h[i, 2] * normals[i, 2])
    return squeeze
