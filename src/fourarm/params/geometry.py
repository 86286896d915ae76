"""Scene geometry shared by the twin, the task monitor and the operators (no simulator)."""

from __future__ import annotations

import numpy as np

SCALE_HALF_M = (0.09, 0.07, 0.01)  # weighing-scale plate half sizes (x, y, thickness)
SCREW_ANGLES_DEG = (0.0, 35.0, 70.0, -40.0)  # the four inserts, about the grasp axis (Figure 5)


def rest_palm_positions(p) -> np.ndarray:
    """Rest pose (2, 3): both palms around x_o, ``sim.rest_palm_separation_m`` apart along y."""
    xo = np.array(p.arm.attractor_offset_m)
    h = 0.5 * p.sim.rest_palm_separation_m
    return np.array((xo + (0, h, 0), xo - (0, h, 0)))
