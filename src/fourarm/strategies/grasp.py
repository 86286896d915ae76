"""Grasp detection, eq. 12.

mu_F^i is the mean of the last n normal forces of arm i (one sample per control tick,
reading 12); the mean counts as 0 until the window is full (lab code). Grasped when both
means reach epsilon_F.
"""

from __future__ import annotations

import numpy as np

from fourarm.jit import jit
from fourarm.strategies.state import StrategyState


@jit
def normal_force(palm_force_n: np.ndarray, palm_normal: np.ndarray) -> float:
    """-F_R,m . z_o of one arm (N): positive when the palm presses along its normal."""
    return -(palm_force_n[0] * palm_normal[0] + palm_force_n[1] * palm_normal[1]
             + palm_force_n[2] * palm_normal[2])


@jit
def push_window(s: StrategyState, force_normal_n: np.ndarray, mean_out: np.ndarray) -> None:
    """Push one (2,) sample into the ring ``s.window_n``; ``mean_out`` (2,) gets mu_F, 0 for
    both arms until n samples have been seen."""
    window = s.window_n
    n = window.shape[1]
    index = s.window_index
    for i in range(2):
        window[i, index] = force_normal_n[i]
    s.window_count = min(s.window_count + 1, n)
    s.window_index = (index + 1) % n
    full = s.window_count >= n
    for i in range(2):
        if full:
            acc = 0.0
            for k in range(n):
                acc += window[i, k]
            mean_out[i] = acc / n
        else:
            mean_out[i] = 0.0


@jit
def is_grasped(mean_n: np.ndarray, threshold_n: float) -> bool:
    """Eq. 12: both means >= epsilon_F."""
    return mean_n[0] >= threshold_n and mean_n[1] >= threshold_n
