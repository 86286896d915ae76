"""Metrics (eqs. 26-28) and the task monitor on hand-made logs with known answers."""

import math

import numpy as np
import pytest

from fourarm.task.metrics import (
    efficiencies,
    grasp_force_stats,
    success,
    success_eq28,
    trial_metrics,
)
from fourarm.task.monitor import TaskGeometry, count_falls, detect_subtasks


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


def test_forcing_the_grasp_open_in_mid_air_counts_one_fall():
    t = np.arange(400) * 0.005
    z = np.full(400, 0.32)
    g = np.ones(400, bool)
    g[100:] = False
    fall_t = t[100:152] - t[100]
    z[100:152] = 0.32 - 0.5 * 9.81 * fall_t ** 2  # free fall onto the table at 0.15
    z[152:] = 0.15
    z = np.maximum(z, 0.15)
    assert count_falls(t, z, g, 0.3) == 1
    # a slow placement is no fall
    z2 = np.linspace(0.32, 0.15, 400)
    assert count_falls(t, z2, np.zeros(400, bool), 0.3) == 0
    # two drops, two falls
    zz = np.concatenate((z, z))
    assert count_falls(np.arange(800) * 0.005, zz, np.concatenate((g, g)), 0.3) == 2
