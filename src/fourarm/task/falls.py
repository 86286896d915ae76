"""Falls, counted as an observer counts them: the object left the palms and dropped.

An observer watching the 4A task counts a fall each time the object leaves the palms and drops
(from where it was held or carried) onto the table, the scale or the floor, whatever the grasp
detector (eq. 12) says at that moment; a deliberate set-down is not a fall. The rule, on the
logged object pose and palm positions only (the grasp flag is not used: it lags a loss of
contact by the detection window):

- **held**: both palms are at the object's grasp faces (each within ``contact_gap_m`` of its
  face along y, the face's extent taken from the object's orientation) with their centres on
  the face (within the face's extent along x and z). While the object is held, the height it
  would fall from follows it.
- **at rest**: the object's height changes by less than ``rest_speed_m_s`` × ``rest_s`` over
  the last ``rest_s``.
- **a fall**: the object comes to rest, not held, lower by more than ``drop_m`` than where it
  last was held (or, if it was not held since it last rested, than where it last rested).
  Then the height a fall is measured from is reset to where it lies, so a drop counts once
  however it bounces, and a second drop counts only after it was picked up (or pushed off a
  support) again.

What follows from it: a drop while the grasp flag is still on counts; a slow slide out of the
palms counts (it is measured from where the palms stopped holding the object, their centres
leaving its faces); a set-down counts not (the palms hold the object until it rests); a
release a few millimetres above a support counts not (``drop_m`` = 2 cm); an object falling
off the table to the floor counts. Sliding off the 2 cm scale plate onto the table is at the
threshold and counts not. This is our reading of "falls" in §3.2 (the paper does not define
one); ``docs/virtual-participant.md`` lists it with the metrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FallRule:
    """The constants of the fall rule (m, s)."""

    drop_m: float = 0.02  # lower than where it was held by more than this: a fall
    contact_gap_m: float = 0.01  # a palm this close to its face touches it
    rest_speed_m_s: float = 0.005  # slower than this ...
    rest_s: float = 0.1  # ... for this long: at rest


def object_extents(quat_wxyz: np.ndarray, half_m: np.ndarray) -> np.ndarray:
    """(n, 3) half extents along world x, y, z of a box of half sizes ``half_m`` (3,) turned
    by the unit quaternions ``quat_wxyz`` (n, 4): sum_j |R_ij| h_j."""
    w, x, y, z = (quat_wxyz[:, i] for i in range(4))
    r = np.empty((quat_wxyz.shape[0], 3, 3))
    r[:, 0] = np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), 1)
    r[:, 1] = np.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), 1)
    r[:, 2] = np.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), 1)
    return np.abs(r) @ np.asarray(half_m, dtype=float)


def held(obj_m: np.ndarray, extents_m: np.ndarray, left_m: np.ndarray, right_m: np.ndarray,
         contact_gap_m: float) -> np.ndarray:
    """(n,) bool: both palms at the object's grasp faces, their centres on the faces. Inputs
    (n, 3) world positions of the object's centre, its half extents, the left (+y) and right
    palms."""
    gap_left = left_m[:, 1] - (obj_m[:, 1] + extents_m[:, 1])
    gap_right = (obj_m[:, 1] - extents_m[:, 1]) - right_m[:, 1]
    on = np.ones(obj_m.shape[0], dtype=bool)
    for palm in (left_m, right_m):
        on &= np.abs(palm[:, 0] - obj_m[:, 0]) < extents_m[:, 0]
        on &= np.abs(palm[:, 2] - obj_m[:, 2]) < extents_m[:, 2]
    return on & (gap_left < contact_gap_m) & (gap_right < contact_gap_m)


def count_falls(t_s: np.ndarray, obj_m: np.ndarray, held_now: np.ndarray,
                rule: FallRule = FallRule()) -> int:
    """The number of falls (module docstring) in a log: times ``t_s`` (n,), the object's
    centre ``obj_m`` (n, 3), and ``held_now`` (n,) from :func:`held`."""
    return len(fall_indices(t_s, obj_m, held_now, rule))


def fall_indices(t_s: np.ndarray, obj_m: np.ndarray, held_now: np.ndarray,
                 rule: FallRule = FallRule()) -> list[int]:
    """The log rows at which each fall is counted (the object has come to rest), inputs as
    :func:`count_falls`."""
    n = t_s.size
    if n < 2:
        return []
    z = obj_m[:, 2]
    dt = float(np.median(np.diff(t_s)))
    w = max(1, int(round(rule.rest_s / max(dt, 1e-9))))
    still = np.zeros(n, dtype=bool)
    still[w:] = np.abs(z[w:] - z[:-w]) <= rule.rest_speed_m_s * rule.rest_s
    still[-1] = True  # the log's end: where the object lies then
    falls = []
    z_from = float(z[0])
    for i in range(n):
        if held_now[i]:
            z_from = float(z[i])
        elif still[i]:
            if z_from - float(z[i]) > rule.drop_m:
                falls.append(i)
            z_from = float(z[i])
    return falls
