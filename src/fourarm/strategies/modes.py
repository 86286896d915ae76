"""The mode machine of Figure 4 (coordination strategies only; U and U+F stay individual)::

    individual --grasped--> coordinated --not grasped--> released --||x^D|| > eps_D--> fetching
                                 ^                          |                            |
                                 +-------grasped------------+     every foot within eps_x |
    individual <-------------------------------------------------------------------------+
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.jit import jit
from fourarm.strategies.coordinated import latch
from fourarm.strategies.individual import distance_to
from fourarm.strategies.state import (
    COORDINATED,
    FETCHING,
    INDIVIDUAL,
    RELEASED,
    Sensed,
    StrategyConstants,
    StrategyState,
)


@jit
def release_distance(k: StrategyConstants, s: StrategyState) -> float:
    """epsilon_D = ||x_0^D|| + the release margin (m)."""
    x0 = s.distance_latched_m
    return math.sqrt(x0[0] ** 2 + x0[1] ** 2 + x0[2] ** 2) + k.release_margin_m


@jit
def transition(k: StrategyConstants, s: StrategyState, x: Sensed, grasped: bool,
               distance_m: np.ndarray, distance_norm_m: float, attractors: np.ndarray) -> None:
    """One step of Figure 4 on ``s.mode`` (and ``s.fetched``); latches x_0^D and the centre
    offset when coordination starts. ``attractors`` (2, 3) are the feet's eq. 8 attractors."""
    mode = s.mode
    fetched, pos = s.fetched, x.palm_position_m
    start = False
    if mode == INDIVIDUAL and grasped:
        mode, start = COORDINATED, True
    elif mode == COORDINATED and not grasped:
        mode = RELEASED
    elif mode == RELEASED:
        if grasped:
            mode, start = COORDINATED, True
        elif distance_norm_m > release_distance(k, s):
            mode = FETCHING
            fetched[0] = fetched[1] = False
    if mode == FETCHING:
        for i in range(2):
            if distance_to(attractors[i], pos[i]) < k.fetch_tolerance_m:
                fetched[i] = True
        if fetched[0] and fetched[1]:
            mode = INDIVIDUAL
            fetched[0] = fetched[1] = False
    s.mode = mode
    if start:
        latch(k, s, x, distance_m)
