"""Grasp detection, eq. 12.

mu_F^i is the mean of the last n normal forces of arm i (one sample per control tick,
reading 12); the mean counts as 0 until the window is full (lab code). Grasped when both
means reach epsilon_F.
"""

from __future__ import annotations

import numpy as np


def normal_forces(palm_force_n: np.ndarray, palm_normal: np.ndarray) -> np.ndarray:
    """-F_R,m . z_o for both arms (N): positive when the palm presses along its normal."""
    return -(palm_force_n * palm_normal).sum(axis=1)


def update_window(
    window: np.ndarray, count: int, index: int, sample: np.ndarray
) -> tuple[np.ndarray, int, int, np.ndarray]:
    """Push one (2,) sample into the (2, n) ring buffer; return (window, count, index, mean).

    The returned mean is 0 for both arms until n samples have been seen.
    """
    n = window.shape[1]
    w = window.copy()
    w[:, index] = sample
    count = min(count + 1, n)
    index = (index + 1) % n
    mean = w.mean(axis=1) if count >= n else np.zeros(2)
    return w, count, index, mean


def is_grasped(mean_n: np.ndarray, threshold_n: float) -> bool:
    """Eq. 12: both means >= epsilon_F."""
    return bool(mean_n[0] >= threshold_n and mean_n[1] >= threshold_n)
