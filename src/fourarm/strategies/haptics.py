"""Haptic rendering to the foot platforms: the reflected torques tau_d (eqs. 9, 13, 22, 23, 25)
and the platform law (eq. 6)."""

from __future__ import annotations

import numpy as np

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
    for i in range(2):
        for r in range(5):
            t = min(max(out.platform_torque_reflected[i, r], -k.haptic_limit[r]),
                    k.haptic_limit[r])
            out.platform_torque_reflected[i, r] = t
            m = t - k.platform_stiffness[r] * x.xi[i, r] - k.platform_damping[r] * x.xi_dot[i, r]
            out.platform_torque_command[i, r] = min(max(m, -k.effort_limit[r]),
                                                    k.effort_limit[r])
