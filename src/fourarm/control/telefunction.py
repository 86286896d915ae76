"""Tele-functioning matrices of Appendix B, built from ranges and scalings.

Platform coordinates xi = (x, y, pitch, roll, yaw) in m and rad (paper order). Conventions
(Figure 7, reference-data §1b): robot x <- +foot y, robot y <- -foot x, robot z <- +pitch
(toes up lifts the palm), roll -> self-rotation rate omega_h, yaw -> squeeze rate xdot_h
(coordinated only). x, y, pitch are position:position maps, roll and yaw position:velocity.

Roll mirroring between the feet (Figure 7, reading 11): both platforms use the same matrix,
and omega_h multiplies each palm's own normal z_o^i; the normals of the two palms are opposite
(z_o,d^L = -z_o,d^R), so mirror-symmetric rolls (phi^L = -phi^R, e.g. both feet outward) turn
both end-effectors the same way in the world. ``tests/test_telefunction.py`` checks it.
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.params.model import MappingParams


def _angular_gain(robot_range: float, foot_range_deg: float, deadzone_deg: float,
                  rescale: bool) -> float:
    """2R / r (Appendix B), or R / (r/2 - dead zone) with ``mapping.deadzone_rescale``."""
    if rescale:
        return robot_range / math.radians(0.5 * foot_range_deg - deadzone_deg)
    return 2 * robot_range / math.radians(foot_range_deg)


def pose_map_uncoordinated(m: MappingParams) -> np.ndarray:
    """Upsilon_p^U (4 x 5) of eq. 8: rows (x_d, y_d, z_d, omega_h)."""
    Y = np.zeros((4, 5))
    Y[0, 1] = 2 * m.robot_range_x_m / m.foot_range_y_m
    Y[1, 0] = -2 * m.robot_range_y_m / m.foot_range_x_m
    Y[2, 2] = 2 * m.robot_range_z_m / math.radians(m.foot_range_pitch_deg)
    Y[3, 3] = _angular_gain(m.robot_range_omega_rad_s, m.foot_range_roll_deg,
                            m.roll_deadzone_deg, m.deadzone_rescale)
    return Y


def pose_map_coordinated(m: MappingParams) -> np.ndarray:
    """Upsilon_p^C (5 x 5) of eq. 21, rows in eq. 21's order (x_d^C, xdot_h, omega_h).

    The printed matrix puts the roll gain in row 4 and the yaw gain in row 5; eq. 21 and
    Figure 7 say roll -> omega_h and yaw -> xdot_h (reading 3), so row 4 (xdot_h) reads yaw and
    row 5 (omega_h) reads roll.
    """
    Y = np.zeros((5, 5))
    Y[:3, :] = pose_map_uncoordinated(m)[:3, :]
    Y[3, 4] = _angular_gain(m.robot_range_squeeze_m_s, m.foot_range_yaw_deg,
                            m.yaw_deadzone_deg, m.deadzone_rescale)
    Y[4, 3] = _angular_gain(m.robot_range_omega_rad_s, m.foot_range_roll_deg,
                            m.roll_deadzone_deg, m.deadzone_rescale)
    return Y


def _force_shape(sx: float, sy: float, stheta: float) -> np.ndarray:
    F = np.zeros((5, 3))
    F[0, 1] = -sx
    F[1, 0] = sy
    F[2, 2] = stheta
    return F


def force_map_uncoordinated(m: MappingParams, alpha: float) -> np.ndarray:
    """Upsilon_F^U (5 x 3) of eqs. 9 and 13: robot y force -> -foot x, x -> foot y, z -> pitch."""
    return alpha * _force_shape(m.force_scale_x, m.force_scale_y, m.force_scale_pitch_m)


def force_map_coordinated(m: MappingParams, alpha: float, dominant: str) -> np.ndarray:
    """Upsilon_F^C (5 x 3) of eqs. 22 and 25: only the grasp-axis force, on the yaw joint.

    Printed 4 x 3 with s_psi in row 4, column 2; it must be 5 x 3 with the entry on yaw (row 5)
    (reading 4). The printed sign holds for j = R (n^R = +y): positive yaw squeezes, and the
    rendered torque alpha s_psi (F_m + F_d n^j) . n^j pushes the yaw back when the palm presses
    harder than F_d. For j = L (n^L = -y) the entry changes sign so that the feel is the same.
    """
    F = np.zeros((5, 3))
    F[4, 1] = alpha * m.force_scale_yaw_m * (1.0 if dominant == "right" else -1.0)
    return F


def fetch_map(m: MappingParams) -> np.ndarray:
    """Omega_F^C (5 x 3) of eq. 23: k times the shape of Upsilon_F^U (N per m, N·m per m)."""
    return m.fetch_gain_n_per_m * _force_shape(
        m.force_scale_x, m.force_scale_y, m.force_scale_pitch_m)
