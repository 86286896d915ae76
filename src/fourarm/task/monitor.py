"""The task monitor: the eight sub-tasks of §3.1 and the falls, detected from a trial log.

Pure function of the log columns (``t_s``, ``grasped``, ``object_{x,y,z}``, ``scale_kg``,
``x_<side>_{x,y,z}``) and the scene geometry. Rules, checked in order (sub-task k can only end
after k - 1 has):

1. reach and grasp: grasped (eq. 12) continuously for ``hold_s``.
2. lift and bring in front: grasped, object centre within ``front_tol_m`` of the front position.
3. screws: the hands report four screws done (log column ``screws_done``); for a log without
   hands (scripted operator, real logs without that column) the object held (grasped) within
   ``screw_zone_m`` of the front position for a total of ``screwing_s`` (four screws at 10 s,
   reference-data §5b) counts instead.
4. on the scale: object resting on the scale plate (centre within the plate, height within
   1 cm of resting on it).
5. break the grasp and weigh: not grasped, and the scale reads the object's mass within 5 %
   continuously for ``hold_s``.
6. grasp again: grasped continuously for ``hold_s``.
7. move to the final zone and release: not grasped, object resting in the final zone.
8. robots back: both palms within ``rest_tol_m`` of their rest positions.

Falls, as an observer counts them (:mod:`fourarm.task.falls`): each time the object comes to
rest, not held between the palms, more than 2 cm lower than where the palms last held it, one
per drop; the grasp flag is not used (it lags a loss of contact by eq. 12's window). A
deliberate set-down, where the palms hold the object until it rests, is no fall.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fourarm.task.falls import FallRule, fall_indices, held, object_extents


@dataclass(frozen=True)
class TaskGeometry:
    front_m: tuple
    scale_xy_m: tuple
    scale_top_z_m: float
    scale_half_m: tuple
    final_xy_m: tuple
    table_z_m: float
    object_half_z_m: float
    object_mass_kg: float
    rest_palms_m: tuple  # ((x, y, z), (x, y, z))
    object_half_m: tuple = (0.08, 0.05, 0.05)
    hold_s: float = 0.25
    front_tol_m: float = 0.05
    screw_zone_m: float = 0.10
    screwing_s: float = 40.0
    zone_half_m: tuple = (0.11, 0.07)
    rest_tol_m: float = 0.05
    falls: FallRule = FallRule()


def geometry_from_params(p) -> TaskGeometry:
    from fourarm.params.geometry import SCALE_HALF_M, rest_palm_positions

    s = p.sim
    return TaskGeometry(
        front_m=tuple(s.front_position_m), scale_xy_m=tuple(s.scale_xy_m),
        scale_top_z_m=s.table_height_m + 2 * SCALE_HALF_M[2],
        scale_half_m=tuple(SCALE_HALF_M[:2]), final_xy_m=tuple(s.final_xy_m),
        table_z_m=s.table_height_m, object_half_z_m=s.object_half_size_m[2],
        object_mass_kg=s.object_mass_kg, object_half_m=tuple(s.object_half_size_m),
        rest_palms_m=tuple(map(tuple, rest_palm_positions(p))))


def _sustained(cond: np.ndarray, start: int, n: int) -> int | None:
    """First index >= start at which cond has held for n consecutive ticks."""
    run = 0
    for i in range(start, cond.size):
        run = run + 1 if cond[i] else 0
        if run >= n:
            return i
    return None


def detect_subtasks(log: dict, g: TaskGeometry) -> tuple[list[float | None], int]:
    """(durations of the 8 sub-tasks, None where not done; number of falls)."""
    t = np.asarray(log["t_s"], dtype=float)
    n = t.size
    if n == 0:
        return [None] * 8, 0
    dt = float(np.median(np.diff(t))) if n > 1 else 0.005
    hold = max(1, int(round(g.hold_s / dt)))
    grasped = np.asarray(log["grasped"], dtype=bool)
    obj = _xyz(log, "object_")
    front = np.array(g.front_m)
    d_front = np.linalg.norm(obj - front, axis=1)
    on_z = lambda base: np.abs(obj[:, 2] - (base + g.object_half_z_m)) < 0.01  # noqa: E731
    in_zone = lambda xy, half: ((np.abs(obj[:, 0] - xy[0]) < half[0])  # noqa: E731
                                & (np.abs(obj[:, 1] - xy[1]) < half[1]))
    on_scale = on_z(g.scale_top_z_m) & in_zone(g.scale_xy_m, g.scale_half_m)
    in_final = on_z(g.table_z_m) & in_zone(g.final_xy_m, g.zone_half_m)
    weighed = np.abs(np.asarray(log["scale_kg"], dtype=float) - g.object_mass_kg) \
        < 0.05 * g.object_mass_kg
    palms = [_xyz(log, f"x_{side}_") for side in ("left", "right")]
    at_rest = np.ones(n, dtype=bool)
    for k in range(2):
        at_rest &= np.linalg.norm(palms[k] - np.array(g.rest_palms_m[k]), axis=1) < g.rest_tol_m

    ends: list[int | None] = []
    ends.append(_sustained(grasped, 0, hold))
    steps = [
        lambda s: _sustained(grasped & (d_front < g.front_tol_m), s, 1),
        None,  # screws: cumulative hold near the front
        lambda s: _sustained(on_scale, s, hold),
        lambda s: _sustained(~grasped & weighed, s, hold),
        lambda s: _sustained(grasped, s, hold),
        lambda s: _sustained(~grasped & in_final, s, hold),
        lambda s: _sustained(at_rest, s, 1),
    ]
    for k, rule in enumerate(steps, start=2):
        prev = ends[-1]
        if prev is None:
            ends.append(None)
            continue
        if k == 3 and "screws_done" in log and np.asarray(log["screws_done"]).max() > 0:
            hit = np.nonzero(np.asarray(log["screws_done"])[prev + 1:] >= 4)[0]
            ends.append(prev + 1 + int(hit[0]) if hit.size else None)
        elif k == 3:
            near = grasped & (d_front < g.screw_zone_m)
            need = int(round(g.screwing_s / dt))
            cum = np.cumsum(near[prev + 1:])
            hit = np.nonzero(cum >= need)[0]
            ends.append(prev + 1 + int(hit[0]) if hit.size else None)
        else:
            ends.append(rule(prev + 1))
    durations: list[float | None] = []
    t_prev = t[0]
    for e in ends:
        if e is None:
            durations.append(None)
        else:
            durations.append(float(t[e] - t_prev))
            t_prev = t[e]
    return durations, len(fall_times(log, g))


def fall_times(log: dict, g: TaskGeometry) -> list[float]:
    """When each fall of the log is counted (s, trial time; :mod:`fourarm.task.falls`)."""
    t = np.asarray(log["t_s"], dtype=float)
    obj = _xyz(log, "object_")
    palms = [_xyz(log, f"x_{side}_") for side in ("left", "right")]
    return [float(t[i]) for i in fall_indices(t, obj, held_from_log(log, obj, palms, g),
                                              g.falls)]


def _xyz(log: dict, prefix: str) -> np.ndarray:
    """(n, 3) the log columns ``<prefix>x``, ``<prefix>y``, ``<prefix>z``."""
    return np.stack([np.asarray(log[f"{prefix}{a}"], dtype=float) for a in "xyz"], axis=1)


def held_from_log(log: dict, obj_m: np.ndarray, palms_m: list, g: TaskGeometry) -> np.ndarray:
    """(n,) bool: the palms ``palms_m`` (left, right: (n, 3)) hold the object ``obj_m``
    (:func:`fourarm.task.falls.held`); its orientation
    from ``object_q{w,x,y,z}`` where logged, upright otherwise."""
    n = obj_m.shape[0]
    if all(f"object_q{a}" in log for a in "wxyz"):
        quat = np.stack([np.asarray(log[f"object_q{a}"], dtype=float) for a in "wxyz"], axis=1)
    else:
        quat = np.tile((1.0, 0.0, 0.0, 0.0), (n, 1))
    ext = object_extents(quat, np.asarray(g.object_half_m, dtype=float))
    return held(obj_m, ext, palms_m[0], palms_m[1], g.falls.contact_gap_m)


def current_subtask(durations: list[float | None], t_s: np.ndarray) -> np.ndarray:
    """Per-tick index (1-8) of the sub-task being worked on (9 once all are done)."""
    out = np.full(t_s.size, 1, dtype=np.int64)
    t_end = float(t_s[0]) if t_s.size else 0.0
    for k, d in enumerate(durations, start=1):
        if d is None:
            break
        t_end += d
        out[t_s > t_end] = k + 1
    return out
