"""Haptic rendering to the foot platforms: the reflected torques tau_d (eqs. 9, 13, 22, 23, 25)
and the platform law (eq. 6)."""

from __future__ import annotations

import numpy as np

from fourarm.control import laws
from fourarm.control.spatial import copy1
from fourarm.jit import jit
from fourarm.strategies.state import Sensed, StrategyConstants, TickOutput


@jit
def _force_map(upsilon: np.ndarray, force_n: np.ndarray, target_n: float,
               direction: np.ndarray, tau_out: np.ndarray) -> None:
    """tau_out (5,) = Upsilon_F (F_m + F_d n) (the sum in column order)."""
    for r in range(5):
        acc = 0.0
        for c in range(3):
            acc += upsilon[r, c] * (force_n[c] + target_n * direction[c])
        tau_out[r] = acc


@jit
def reflect_individual(k: StrategyConstants, force_n: np.ndarray, target_n: float,
                       palm_normal: np.ndarray, tau_out: np.ndarray) -> None:
    """Eq. 9 (U, target 0) and eq. 13 (U+F): Upsilon_F^U (F_R,m + F_d z_o) on one foot."""
    _force_map(k.force_map_individual, force_n, target_n, palm_normal, tau_out)


@jit
def reflect_coordinated(k: StrategyConstants, force_n: np.ndarray, target_n: float,
                        grasp_axis: np.ndarray, tau_out: np.ndarray) -> None:
    """Eq. 25 (C, target 0) and eq. 22 (C+F): Upsilon_F^C (F_R,m^j + F_d^j n^j) on foot j."""
    _force_map(k.force_map_coordinated, force_n, target_n, grasp_axis, tau_out)


@jit
def fetch_cue(k: StrategyConstants, palm_m: np.ndarray, attractor_m: np.ndarray,
              tau_out: np.ndarray) -> None:
    """Eq. 23: Omega_F^C (x^i - x_d^i), bounded by the fetch cue limit: pulls the foot towards
    the pose that commands its robot's current position."""
    lim = k.fetch_cue_limit_n
    m = k.fetch_map
    for r in range(5):
        cue = (m[r, 0] * (palm_m[0] - attractor_m[0]) + m[r, 1] * (palm_m[1] - attractor_m[1])
               + m[r, 2] * (palm_m[2] - attractor_m[2]))
        tau_out[r] = min(max(cue, -lim), lim)


@jit
def platform_command(k: StrategyConstants, x: Sensed, out: TickOutput) -> None:
    """tau_d clipped to the haptic limits, then eq. 6, tau_M,c = tau_d - K_M xi - D_M xi_dot,
    clipped to the motors' effort limits, for both platforms."""
    reflected, command = out.platform_torque_reflected, out.platform_torque_command
    xi, xi_dot = x.xi, x.xi_dot
    haptic, effort = k.haptic_limit, k.effort_limit
    k_m, d_m = k.platform_stiffness, k.platform_damping
    for i in range(2):
        tau_d = laws.clip_symmetric(reflected[i], haptic)
        copy1(reflected[i], tau_d)
        copy1(command[i], laws.clip_symmetric(
            laws.platform_torque(tau_d, xi[i], xi_dot[i], k_m, d_m), effort))
