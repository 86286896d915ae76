"""Individual control: U (eqs. 7-9), U+F (eqs. 10-13), the pre-grasp phase of C and C+F, and
the fetching phase of Figure 4 (eq. 23). Each foot drives its own robot."""

from __future__ import annotations

import math

import numpy as np

from fourarm.control import laws
from fourarm.control.spatial import copy1, deadzone, fill1
from fourarm.jit import jit
from fourarm.strategies import haptics
from fourarm.strategies.state import RIGHT, Sensed, StrategyConstants, StrategyState, TickOutput


@jit
def map_pose(upsilon: np.ndarray, xi: np.ndarray, roll_deadzone_rad: float,
             yaw_deadzone_rad: float, row: int) -> float:
    """Row ``row`` of Upsilon_p xi~, xi~ the platform pose with the lab code's dead zones on
    roll and yaw (the sum in column order)."""
    roll = deadzone(xi[3], roll_deadzone_rad)
    yaw = deadzone(xi[4], yaw_deadzone_rad)
    return (upsilon[row, 0] * xi[0] + upsilon[row, 1] * xi[1] + upsilon[row, 2] * xi[2]
            + upsilon[row, 3] * roll + upsilon[row, 4] * yaw)


@jit
def foot_attractor(k: StrategyConstants, xi: np.ndarray, attractor_out: np.ndarray) -> float:
    """Eq. 8 for one foot: writes x_d^i (3,) (the minimum height applied) and returns the
    self-rotation rate omega_h^i (rad/s, bounded)."""
    Y, offset = k.pose_map_individual, k.attractor_offset_m
    roll_dz, yaw_dz = k.roll_deadzone_rad, k.yaw_deadzone_rad
    z_min, lim = k.min_height_m, k.self_rotation_limit_rad_s
    for r in range(3):
        attractor_out[r] = map_pose(Y, xi, roll_dz, yaw_dz, r) + offset[r]
    if attractor_out[2] < z_min:
        attractor_out[2] = z_min
    omega = map_pose(Y, xi, roll_dz, yaw_dz, 3)
    return min(max(omega, -lim), lim)


@jit
def palms_separated(k: StrategyConstants, distance_m: np.ndarray, axis: np.ndarray) -> bool:
    """The palms are apart along the grasp axis (lab code): force assistance and squeezing act
    only then."""
    return abs(distance_m[0] * axis[0] + distance_m[1] * axis[1]
               + distance_m[2] * axis[2]) > k.min_palm_separation_m


@jit
def individual(k: StrategyConstants, x: Sensed, grasped: bool, attractors: np.ndarray,
               omega_h: np.ndarray, palm_normals: np.ndarray, distance_m: np.ndarray,
               v_d: np.ndarray, w_h: np.ndarray, out: TickOutput) -> None:
    """U or U+F: desired velocities ``v_d`` (2, 3) and self-rotations ``w_h`` (2, 3), the
    target forces and the rendered torques into ``out``."""
    f_t = k.target_force_individual_n
    z_od = k.palm_normal_desired
    use_force = (k.force_assistance and not k.coordination and grasped
                 and palms_separated(k, distance_m, z_od[RIGHT]))
    gain, pos, force = k.attractor_gain_per_s, x.palm_position_m, x.palm_force_n
    f_des, z_out, attr_out = out.force_normal_des_n, out.palm_normal_desired, out.attractor_m
    rot_out, reflected = out.self_rotation_rad_s, out.platform_torque_reflected
    for i in range(2):
        v = laws.linear_ds(gain, attractors[i], pos[i])  # eq. 7
        f_des[i] = 0.0
        if use_force:
            f_des[i] = f_t  # eq. 11
            v = v + (f_t / k.d1_n_s_per_m) * palm_normals[i]  # eq. 10
        copy1(v_d[i], v)
        copy1(w_h[i], omega_h[i] * palm_normals[i])  # omega_d,h = omega_h^i z_o^i (App. B)
        copy1(z_out[i], z_od[i])
        copy1(attr_out[i], attractors[i])
        rot_out[i] = omega_h[i]
        haptics.reflect_individual(k, force[i], f_des[i], palm_normals[i], reflected[i])


@jit
def fetching(k: StrategyConstants, s: StrategyState, x: Sensed, attractors: np.ndarray,
             omega_h: np.ndarray, palm_normals: np.ndarray, v_d: np.ndarray,
             w_h: np.ndarray, out: TickOutput) -> None:
    """Both robots hold still until each foot has fetched its own (Figure 4); the feet feel
    the cue of eq. 23 towards their robots. A foot that has fetched drives its robot again
    (individual law, no force assistance)."""
    z_od, gain, fetched = k.palm_normal_desired, k.attractor_gain_per_s, s.fetched
    pos, force = x.palm_position_m, x.palm_force_n
    f_des, z_out, attr_out = out.force_normal_des_n, out.palm_normal_desired, out.attractor_m
    rot_out, reflected = out.self_rotation_rad_s, out.platform_torque_reflected
    for i in range(2):
        copy1(z_out[i], z_od[i])
        copy1(attr_out[i], attractors[i])
        rot_out[i] = omega_h[i]
        f_des[i] = 0.0
        if fetched[i]:
            copy1(v_d[i], laws.linear_ds(gain, attractors[i], pos[i]))
            copy1(w_h[i], omega_h[i] * palm_normals[i])
            haptics.reflect_individual(k, force[i], 0.0, palm_normals[i], reflected[i])
        else:
            fill1(v_d[i], 0.0)
            fill1(w_h[i], 0.0)
            haptics.fetch_cue(k, pos[i], attractors[i], reflected[i])


@jit
def distance_to(a: np.ndarray, b: np.ndarray) -> float:
    """||a - b|| of two 3-vectors (m)."""
    dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)
