"""Metrics (eqs. 26-28) and the task monitor on hand-made logs with known answers."""

import math

import numpy as np
import pytest

from fourarm.task.falls import count_falls
from fourarm.task.metrics import (
    efficiencies,
    grasp_force_stats,
    success,
    success_eq28,
    trial_metrics,
)
from fourarm.task.monitor import TaskGeometry, detect_subtasks, held_from_log


def test_efficiency_eq26_and_unreached_subtask_is_zero():
    sig = efficiencies([30.0, None, 300.0, 0.0])
    assert sig == [0.9, 0.0, 0.0, 1.0]


def test_success_eq27_with_two_falls_and_eq28_agrees():
    durations = [10.0, 20.0, 60.0, 15.0, 5.0, 12.0, 30.0, None]
    s = sum(d is not None for d in durations)
    total = sum(d for d in durations if d is not None)
    expected = sum((300 - d) / 300 for d in durations if d is not None) / (8 * math.exp(2 / 8))
    assert success(durations, falls=2) == pytest.approx(expected)
    assert success_eq28(s, total, falls=2) == pytest.approx(expected)
    assert success([None] * 8, falls=0) == 0.0
    assert success([0.0] * 8, falls=0) == pytest.approx(1.0)


def test_force_stats_only_while_grasped():
    f = np.array([0.0, 10.0, 20.0, 30.0, 0.0])
    g = np.array([False, True, True, True, False])
    m, s = grasp_force_stats(f, g)
    assert m == pytest.approx(20.0) and s == pytest.approx(np.std([10, 20, 30]))
    assert grasp_force_stats(f, np.zeros(5, bool)) == (None, None)


GEOM = TaskGeometry(front_m=(-0.65, 0.45, 0.32), scale_xy_m=(-0.66, 0.45), scale_top_z_m=0.12,
                    scale_half_m=(0.09, 0.07), final_xy_m=(-0.68, 0.2), table_z_m=0.10,
                    object_half_z_m=0.05, object_mass_kg=0.525,
                    rest_palms_m=((-0.5, 0.55, 0.2), (-0.5, 0.35, 0.2)), screwing_s=2.0)


def _log(n):
    t = np.arange(n) * 0.005
    log = {"t_s": t, "grasped": np.zeros(n, bool), "scale_kg": np.zeros(n),
           "screws_done": np.zeros(n)}
    start = (-0.68, 0.70, 0.15)
    for a, v in zip("xyz", start, strict=True):
        log[f"object_{a}"] = np.full(n, v)
    for s, p in zip(("left", "right"), ((-0.5, 0.6, 0.3), (-0.5, 0.3, 0.3)), strict=True):
        for a, v in zip("xyz", p, strict=True):
            log[f"x_{s}_{a}"] = np.full(n, v)
    return log


def _set(log, a, b, **cols):
    for k, v in cols.items():
        if k == "obj":
            for ax, val in zip("xyz", v, strict=True):
                log[f"object_{ax}"][a:b] = val
        elif k == "palms":
            for s, p in zip(("left", "right"), v, strict=True):
                for ax, val in zip("xyz", p, strict=True):
                    log[f"x_{s}_{ax}"][a:b] = val
        else:
            log[k][a:b] = v


def test_monitor_all_eight_rules_in_order():
    n = 6000
    log = _log(n)
    _set(log, 200, 1200, grasped=True)  # 1 at 200 + 50 ticks
    _set(log, 600, 1200, obj=(-0.65, 0.45, 0.32))  # 2 in front, held
    _set(log, 700, 1200, screws_done=4)  # 3 the hands report four screws
    _set(log, 1200, 3000, obj=(-0.66, 0.45, 0.17))  # 4 resting on the scale
    _set(log, 1100, 1300, grasped=True)
    _set(log, 1400, 2000, scale_kg=0.525)  # 5 released, weighed
    _set(log, 2100, 3001, grasped=True)  # 6 grasped again (and carried)
    _set(log, 3000, n, obj=(-0.68, 0.2, 0.15))  # 7 released in the final zone
    _set(log, 4000, n, palms=((-0.5, 0.55, 0.2), (-0.5, 0.35, 0.2)))  # 8 robots back
    g = log["grasped"]  # while grasped the palms are at the faces: the moves are no falls
    for side, dy in (("left", 0.05), ("right", -0.05)):
        for ax in "xyz":
            log[f"x_{side}_{ax}"][g] = log[f"object_{ax}"][g] + (dy if ax == "y" else 0.0)
    d, falls = detect_subtasks(log, GEOM)
    ends = np.cumsum([x for x in d])
    np.testing.assert_allclose(ends, np.array([249, 600, 700, 1249, 1449, 2149, 3050, 4000])
                               * 0.005, atol=1e-9)
    assert falls == 0


def test_monitor_subtask_never_reached_stops_the_chain():
    log = _log(2000)
    _set(log, 100, 2000, grasped=True)
    d, _ = detect_subtasks(log, GEOM)
    assert d[0] is not None and d[1:] == [None] * 7
    m = trial_metrics(d, 0, {**log, "force_meas_left_n": np.ones(2000),
                             "force_meas_right_n": np.ones(2000)})
    assert m["subtasks_completed"] == 1 and m["efficiency"][1:] == [0.0] * 7


class _Scene:
    """A synthetic log at 200 Hz: the object (upright) and both palms, set piece by piece."""

    def __init__(self, seconds: float):
        n = int(round(seconds / 0.005))
        self.t = np.arange(n) * 0.005
        self.obj = np.tile((-0.65, 0.45, 0.32), (n, 1))
        self.left = np.tile((-0.65, 0.50, 0.32), (n, 1))  # at the faces (half width 5 cm)
        self.right = np.tile((-0.65, 0.40, 0.32), (n, 1))
        self.grasped = np.ones(n, bool)

    def i(self, t_s):
        return int(round(t_s / 0.005))

    def free_fall(self, t0_s, z_floor, bounce_m=0.0):
        """The object drops from where it is at t0 onto z_floor (a small bounce optional)."""
        a, z0 = self.i(t0_s), self.obj[self.i(t0_s), 2]
        tt = self.t[a:] - self.t[a]
        z = np.maximum(z0 - 0.5 * 9.81 * tt ** 2, z_floor)
        if bounce_m:
            land = np.argmax(z <= z_floor)
            up = np.arange(40) / 39.0
            z[land:land + 40] = z_floor + bounce_m * np.sin(np.pi * up)
        self.obj[a:, 2] = z

    def log(self):
        log = {"t_s": self.t, "grasped": self.grasped}
        for name, x in (("object_", self.obj), ("x_left_", self.left), ("x_right_", self.right)):
            for k, ax in enumerate("xyz"):
                log[name + ax] = x[:, k]
        return log

    def falls(self):
        obj = self.obj
        return count_falls(self.t, obj, held_from_log(self.log(), obj, [self.left, self.right],
                                                      GEOM), GEOM.falls)


def test_fall_while_the_grasp_flag_is_still_on_counts():
    sc = _Scene(3.0)
    sc.free_fall(1.0, 0.17, bounce_m=0.01)  # out of the palms onto the scale, flag on all along
    assert sc.grasped.all() and sc.falls() == 1


def test_slow_slide_out_of_the_palms_is_a_fall_a_caught_slip_is_not():
    sc = _Scene(12.0)
    a = sc.i(1.0)
    sc.obj[a:, 2] = np.maximum(0.32 - 0.02 * (sc.t[a:] - 1.0), 0.17)  # 2 cm/s down to the scale
    assert sc.falls() == 1
    caught = _Scene(4.0)
    caught.obj[caught.i(1.0):, 2] = np.maximum(0.32 - 0.02 * (caught.t[caught.i(1.0):] - 1.0),
                                               0.30)  # slips 2 cm in the palms, then held
    assert caught.falls() == 0


def test_a_set_down_on_purpose_and_a_release_just_above_are_not_falls():
    sc = _Scene(6.0)
    b = sc.i(3.0)
    z = np.interp(sc.t, [1.0, 3.0], [0.32, 0.17])  # palms lower it onto the scale
    for x in (sc.obj, sc.left, sc.right):
        x[:, 2] = z
    sc.left[b:, 1] += np.linspace(0, 0.06, sc.t.size - b)  # then open
    sc.right[b:, 1] -= np.linspace(0, 0.06, sc.t.size - b)
    sc.grasped[b:] = False
    assert sc.falls() == 0
    high = _Scene(6.0)
    z = np.interp(high.t, [1.0, 3.0], [0.32, 0.173])  # let go 3 mm above the scale
    for x in (high.obj, high.left, high.right):
        x[:, 2] = z
    high.left[b:, 1] += 0.05
    high.right[b:, 1] -= 0.05
    high.free_fall(3.2, 0.17)
    assert high.falls() == 0


def test_the_object_falling_off_the_table_is_a_fall():
    sc = _Scene(5.0)
    sc.obj[:] = (-0.30, 0.45, 0.15)  # resting on the table near its edge (x = -0.25)
    sc.left[:, 1] += 0.3  # palms far away
    sc.right[:, 1] -= 0.3
    a = sc.i(1.0)
    sc.obj[a:, 0] = np.minimum(-0.30 + 0.1 * (sc.t[a:] - 1.0), -0.15)  # pushed over the edge
    sc.free_fall(2.0, -0.60)  # onto the floor
    assert sc.falls() == 1


def test_two_drops_in_quick_succession_are_two_falls():
    sc = _Scene(4.0)
    sc.free_fall(0.5, 0.17)  # drop 1 onto the scale, at rest from about 0.7 s
    a, b, c = sc.i(1.2), sc.i(1.5), sc.i(2.0)
    for x, dy in ((sc.left, 0.05), (sc.right, -0.05)):
        x[a:, 2] = np.interp(sc.t[a:], [1.2, 1.5], [0.32, 0.17])  # palms come down to it,
        x[a:, 1] = 0.45 + dy
    for x in (sc.obj, sc.left, sc.right):  # hold it, lift it
        x[b:, 2] = np.interp(sc.t[b:], [1.5, 2.0], [0.17, 0.30])
    sc.free_fall(2.1, 0.17)  # drop 2
    sc.obj[:c, 2] = np.minimum(sc.obj[:c, 2], 0.32)
    assert sc.falls() == 2


