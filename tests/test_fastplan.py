"""The compiled planning layer (``fourarm.operator.fastplan``) makes the Python one's trials.

``test_fastloop.py`` checks the compiled loop (with this planner, the default) against the
readable ``ClosedLoop.tick``; here whole trials, every sub-task included (grasp, carry, the
screws, release, weighing, the re-grasp, rest; lost grasps and the steps they insert; the
switch to coordinated control), are compared with the compiled loop driven by the
participant's Python ``plan``: the same random streams, so the same trial bit for bit.
"""

import dataclasses

import numpy as np
import pytest

from fourarm.operator import fastplan
from fourarm.operator.participant import VirtualParticipant
from fourarm.operator.population import ParticipantParams
from fourarm.params import load_params
from fourarm.sim import fastloop
from fourarm.sim.loop import ClosedLoop

pytestmark = pytest.mark.skipif(not fastloop.AVAILABLE, reason="libmujoco not linkable")


def _trial(strategy, seconds, compiled, seed=0, switch_after=None, ft_noise=False):
    p = load_params(strategy=strategy)
    if ft_noise:
        p = dataclasses.replace(p, sim=dataclasses.replace(p.sim, ft_noise_std_n=0.3))
    loop = ClosedLoop(p, VirtualParticipant(ParticipantParams(), p, seed), seed=seed,
                      max_time_s=seconds)
    loop.compiled_planner = compiled and switch_after is None
    if switch_after is not None:  # Python planner first, then the compiled one takes over
        loop.advance(switch_after)
        assert loop._fast.plan_state is None
        loop._fast.compiled_planner = True
    while loop.advance(400) and not loop.operator.done:
        pass
    return loop


def _assert_same_trial(a, b):
    assert a.log.n == b.log.n > 0
    np.testing.assert_array_equal(a.log.data[:a.log.n], b.log.data[:b.log.n])
    np.testing.assert_array_equal(a.log.mode_codes, b.log.mode_codes)
    va, vb = a.operator, b.operator
    assert va.workload_proxies() == vb.workload_proxies()
    assert (va.steps, va.step, va.done, va._tick) == (vb.steps, vb.step, vb.done, vb._tick)
    np.testing.assert_array_equal(va.xi_eq, vb.xi_eq)
    assert va.rng.bit_generator.state == vb.rng.bit_generator.state
    assert va.leg_rng.bit_generator.state == vb.leg_rng.bit_generator.state


def test_a_whole_trial_is_the_same_with_the_compiled_planner():
    """U+F to the end of the task: all eight sub-tasks, screws, weighing, rest."""
    ref, fast = _trial("U+F", 300.0, False), _trial("U+F", 300.0, True)
    assert fast.operator.done and fast.operator.screws_done == 4
    assert fast._fast.plan_state is not None and ref._fast.plan_state is None
    _assert_same_trial(ref, fast)


@pytest.mark.parametrize("strategy", ["U", "C", "C+F"])
def test_lost_grasps_and_coordination_are_the_same(strategy):
    """45 s: U and C lose the object during the screws (steps inserted), C and C+F switch
    to coordinated control after the grasp."""
    ref, fast = _trial(strategy, 45.0, False), _trial(strategy, 45.0, True)
    _assert_same_trial(ref, fast)
    op = fast.operator
    if strategy in ("U", "C"):
        assert len(op.steps) > 12  # a lost grasp inserted a re-grasp
    if strategy.startswith("C"):
        assert op.mode_switches > 0


def test_the_compiled_planner_takes_over_mid_trial():
    """pack() from a participant in mid-task (full delay lines, plans under way), with F/T
    noise drawn in the compiled loop."""
    ref = _trial("C+F", 12.0, False, seed=4, ft_noise=True)
    cut = _trial("C+F", 12.0, True, seed=4, switch_after=1203, ft_noise=True)
    assert cut._fast.plan_state is not None
    _assert_same_trial(ref, cut)


def test_pack_keeps_the_delay_lines_in_order():
    p = load_params()
    vp = VirtualParticipant(ParticipantParams(), p, 0)
    for k in range(vp.eye.n + 5):  # overfull: the deque dropped its oldest items
        vp.eye.push((np.full((2, 3), k), np.full(3, k), np.full(4, k), float(k), "fetching"))
    s = fastplan.pack(vp, np.zeros(6), 10)
    n = int(s.iv[fastplan.I_EYE_N])
    row = fastplan._push(s.eye, s.iv, fastplan.I_EYE_N, np.full(fastplan.EYE_ROW, -1.0))
    expected = vp.eye.push((np.zeros((2, 3)), np.zeros(3), np.zeros(4), -1.0, "individual"))
    assert n == vp.eye.n + 1
    assert s.eye[row, 13] == expected[3] == 5.0  # 0..n+4 pushed, then -1: the slots hold 5..n+4, -1
    assert s.eye[(row + 1) % s.eye.shape[0], 14] == fastplan.M_FETCHING


def test_no_way_back_to_the_python_planner_mid_trial():
    p = load_params()
    loop = ClosedLoop(p, VirtualParticipant(ParticipantParams(), p, 0), max_time_s=1.0)
    loop.advance(10)
    loop._fast.compiled_planner = False
    with pytest.raises(RuntimeError, match="compiled planner"):
        loop.advance(10)


def test_a_subclass_or_a_replaced_method_keeps_the_python_planner():
    """The compiled copy would ignore a changed model: only a plain participant compiles."""

    class StandStill(VirtualParticipant):
        def _equilibrium(self, *args):
            return np.zeros((2, 5))

    p = load_params()
    loop = ClosedLoop(p, StandStill(ParticipantParams(), p, 0), max_time_s=0.5)
    assert loop.advance(40) == 40
    assert loop._fast.plan_state is None
    np.testing.assert_array_equal(loop.operator.xi_eq, 0.0)  # the override ran
    vp = VirtualParticipant(ParticipantParams(), p, 0)
    assert fastplan.can_compile(vp)
    vp._do_grasp = lambda *args: None
    assert not fastplan.can_compile(vp)
    vp = VirtualParticipant(ParticipantParams(), p, 0)
    vp.steps.append(("wave", None))
    assert not fastplan.can_compile(vp)
