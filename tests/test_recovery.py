"""The virtual participant recovers from a lost grasp (model v1.2), end to end in the twin.

Each trial is short: it stops soon after the sub-task in question (CPU budget of the default
suite); the whole-study picture is for ``fourarm study``.
"""

import dataclasses

import numpy as np
import pytest

from fourarm.operator.population import draw_population
from fourarm.params import load_params
from fourarm.study.design import STRATEGIES, make_design
from fourarm.task.monitor import detect_subtasks, geometry_from_params
from fourarm.trial.run import run_trial


def _pulled(strategy: str):
    """Parameters with a hand pulling the object down (60 N for 0.5 s, world -z) once it is
    lifted 8 cm off the table: mid-carry of sub-task 2."""
    p = load_params(strategy=strategy)
    return dataclasses.replace(p, sim=dataclasses.replace(
        p.sim, disturbance_force_n=(0.0, 0.0, -60.0), disturbance_min_height_m=0.08,
        disturbance_duration_s=0.5))


def _until(log: dict, t_end_s: float) -> dict:
    n = int(np.searchsorted(log["t_s"], t_end_s))
    return {k: np.asarray(v)[:n] for k, v in log.items()}


@pytest.mark.parametrize("strategy", ["U", "U+F", "C", "C+F"])
def test_grasp_broken_mid_carry_is_regrasped_and_the_carry_completed(strategy):
    p = _pulled(strategy)
    r = run_trial(p, seed=0, participant="default", max_time_s=75.0)
    z = np.asarray(r.log["object_z"])
    lifted = np.nonzero(z > 0.15 + 0.08)[0][0]  # the pull starts here
    assert z[lifted:].min() < 0.18  # it was pulled out of the palms and fell (table or scale)
    d = r.metrics["subtask_times_s"]
    assert d[1] is not None, "the carry to the front (sub-task 2) was not completed"
    end_2 = d[0] + d[1]
    t_pull = r.log["t_s"][lifted]
    assert d[0] < t_pull < end_2  # the drop happened during that carry
    # the monitor counts exactly that drop, from the pull to the end of the carry (and a
    # little after); a drop of the participant's own before the pull is not the test's
    g = geometry_from_params(p)
    _, falls_after = detect_subtasks(_until(r.log, end_2 + 2.0), g)
    _, falls_before = detect_subtasks(_until(r.log, t_pull), g)
    assert falls_after - falls_before == 1


def test_the_stuck_coordinated_trial_recovers():
    """P01_C of ``fourarm study --participants 12 --seed 7`` (seed 700035) with model v1.1:
    the grasp was lost during sub-task 3, the palms closed over the object on the scale and
    nothing happened for the 258 s left. Now: open with yaw, fetch, approach in individual
    mode, grasp again (coordinated shown again) and lift it off the scale."""
    spec = next(s for s in make_design(12, list(STRATEGIES), 7, False)
                if s.participant == "P01" and s.strategy == "C")
    assert spec.seed == 700035
    pp = draw_population(12, 7)[spec.participant_index]
    r = run_trial(load_params(strategy="C"), seed=spec.seed, participant=pp,
                  max_time_s=60.0)
    mode = np.asarray(r.log["mode"])
    z = np.asarray(r.log["object_z"])
    lost = np.nonzero(mode == "released")[0][0]
    fetch = lost + np.nonzero(mode[lost:] == "fetching")[0][0]
    again = fetch + np.nonzero(mode[fetch:] == "coordinated")[0][0]
    down = lost + np.nonzero(z[lost:] < 0.18)[0][0]
    assert again > down  # grasped again after the object came down
    assert z[again:].max() > 0.25  # and lifted again
