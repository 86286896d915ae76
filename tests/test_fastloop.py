"""The compiled closed loop (``fourarm.sim.fastloop``) computes the reference loop's ticks."""

import dataclasses

import numpy as np
import pytest

from fourarm.operator.participant import VirtualParticipant
from fourarm.operator.population import ParticipantParams
from fourarm.operator.scripted import ScriptedOperator
from fourarm.params import STRATEGIES, load_params
from fourarm.sim import fastloop
from fourarm.sim.loop import ClosedLoop

pytestmark = pytest.mark.skipif(not fastloop.AVAILABLE, reason="libmujoco not linkable")


def _pair(p, make_operator, seconds, prepare=None):
    loops = []
    for _ in range(2):
        loop = ClosedLoop(p, make_operator(), seed=3, max_time_s=seconds)
        if prepare is not None:
            prepare(loop)
        loops.append(loop)
    ref, fast = loops
    for _ in range(ref.n_ticks):
        ref.tick()
        if getattr(ref.operator, "done", False):
            break
    fast.advance(10**9)
    return ref, fast


def _assert_same_log(ref, fast, atol=1e-8):
    a, b = ref.log.as_dict(), fast.log.as_dict()
    assert ref.log.n == fast.log.n > 0
    assert (a["mode"] == b["mode"]).all()
    for c in ref.log.columns:
        np.testing.assert_allclose(b[c].astype(float), a[c].astype(float), atol=atol,
                                   rtol=0, equal_nan=True, err_msg=c)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_compiled_loop_equals_reference_with_the_script(strategy):
    p = load_params(strategy=strategy)
    ref, fast = _pair(p, lambda: ScriptedOperator(p), 1.5)
    _assert_same_log(ref, fast)


def test_compiled_loop_equals_reference_with_a_virtual_participant():
    """Planning layer every 4 ticks in Python, compiled legs, fatigue and noise every tick."""
    p = load_params(strategy="C+F")
    ref, fast = _pair(p, lambda: VirtualParticipant(ParticipantParams(), p, 5), 4.0)
    _assert_same_log(ref, fast)
    wa, wb = ref.operator.workload_proxies(), fast.operator.workload_proxies()
    for key in wa:
        assert wb[key] == pytest.approx(wa[key], rel=1e-9, abs=1e-12)
    assert wa["foot_effort_integral_s"] > 0


def test_compiled_loop_draws_the_same_ft_noise():
    p = load_params(strategy="U+F")
    p = dataclasses.replace(p, sim=dataclasses.replace(p.sim, ft_noise_std_n=0.5))
    ref, fast = _pair(p, lambda: ScriptedOperator(p), 0.5)
    _assert_same_log(ref, fast)
    assert np.std(np.diff(ref.log.as_dict()["force_meas_left_n"])) > 1e-3  # noise is on


def test_compiled_loop_holds_on_a_nan_sensor_like_the_reference():
    """A NaN force sample: both paths hold (zero desired motion, damping only)."""
    p = load_params(strategy="U")

    def poison(loop):
        loop.twin.arms[0].sensor_bias = np.array((np.nan, 0.0, 0.0))

    ref, fast = _pair(p, lambda: ScriptedOperator(p), 0.3, prepare=poison)
    _assert_same_log(ref, fast)
    log = fast.log.as_dict()
    assert not log["input_valid"].any()
    assert np.all(log["vd_left_x"] == 0.0) and np.isfinite(log["q_left_1"]).all()


def test_tick_after_advance_is_refused():
    p = load_params(strategy="U")
    loop = ClosedLoop(p, ScriptedOperator(p), max_time_s=0.1)
    assert loop.advance(3) == 3
    with pytest.raises(RuntimeError, match="advance"):
        loop.tick()


def test_compiled_legs_equal_the_reference_legs():
    """legs_tick vs VirtualParticipant._legs over a random sequence that reaches the yaw end
    stops, the capacity clip and fatigue."""
    p = load_params()
    pp = dataclasses.replace(ParticipantParams(), fatigue_scale=5.0)
    a, b = VirtualParticipant(pp, p, 0), VirtualParticipant(pp, p, 0)
    rng = np.random.default_rng(1)
    scal, vec = b.legs_constants()
    out = np.zeros((2, 5))
    for k in range(3000):
        xi = rng.normal(0, 1, (2, 5)) * (0.05, 0.05, 0.3, 0.3, 0.5)
        xid = rng.normal(0, 1, (2, 5))
        eq = rng.normal(0, 1, (2, 5)) * (0.1, 0.1, 1.0, 1.0, 1.0)
        noise = rng.standard_normal((2, 2, 5))
        a.xi_eq = eq
        b.xi_eq = eq
        ref = a._legs(xi, xid, noise)
        fb = b.fatigue
        fastloop.legs_tick(xi, xid, eq, scal, vec, b.activation, fb.m_a, fb.m_f, fb.m_r,
                           fb.f, fb.r, noise, out, b.leg_acc)
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12, err_msg=f"tick {k}")
    np.testing.assert_allclose(b.fatigue.capacity, a.fatigue.capacity, rtol=1e-12)
    assert a.peak_fatigue > 0.01
    assert b.leg_acc[0] == pytest.approx(a.leg_acc[0], rel=1e-12)


def test_chunk_boundaries_do_not_change_the_trial():
    """advance() in odd chunk sizes (cutting planning periods) gives the same log."""
    p = load_params(strategy="U+F")
    ref, fast = _pair(p, lambda: VirtualParticipant(ParticipantParams(), p, 2), 1.0)
    cut = ClosedLoop(p, VirtualParticipant(ParticipantParams(), p, 2), seed=3, max_time_s=1.0)
    sizes = [3, 7, 1, 5]
    k = 0
    while cut.advance(sizes[k % 4]):
        k += 1
    _assert_same_log(fast, cut, atol=0.0)
    _assert_same_log(ref, cut)


def test_planning_layer_runs_once_per_period():
    p = load_params()
    for period, every in ((0.005, 1), (0.02, 4), (0.03, 6)):
        pp = dataclasses.replace(ParticipantParams(), planning_period_s=period)
        vp = VirtualParticipant(pp, p, 0)
        calls: list[float] = []
        plan = vp.plan
        vp.plan = lambda pc, plan=plan, calls=calls: (calls.append(pc.t_s), plan(pc))
        loop = ClosedLoop(p, vp, max_time_s=0.3)
        loop.run()
        assert vp.plan_every == every
        assert len(calls) == -(-loop.n_ticks // every)
        np.testing.assert_allclose(np.diff(calls), every * p.timing.control_dt_s, atol=1e-9)


def test_disable_flags_view_is_the_models_field():
    """The lazy-sensor switch writes model.opt.disableflags and leaves it as it was."""
    p = load_params(strategy="U")
    loop = ClosedLoop(p, ScriptedOperator(p), max_time_s=0.1)
    m = loop.twin.model
    view = fastloop.disable_flags_view(m)
    assert view is not None and view.shape == (1,)
    m.opt.disableflags = 4
    assert int(view[0]) == 4
    view[0] = 0
    assert int(m.opt.disableflags) == 0
    loop.advance(5)
    assert loop.fast_driver().gi[fastloop.G_LAZY_SENSORS] == 1
    assert int(m.opt.disableflags) == 0  # restored after every control period


def test_without_the_c_library_advance_falls_back_to_the_reference(monkeypatch):
    """Where libmujoco cannot be linked, trials still run (through ClosedLoop.tick) and give
    the compiled path's log."""
    p = load_params(strategy="U+F")
    fast = ClosedLoop(p, VirtualParticipant(ParticipantParams(), p, 1), seed=3, max_time_s=0.5)
    fast.advance(10**9)
    monkeypatch.setattr(fastloop, "AVAILABLE", False)
    slow = ClosedLoop(p, VirtualParticipant(ParticipantParams(), p, 1), seed=3, max_time_s=0.5)
    assert slow.advance(7) == 7 and slow._fast is None
    slow.advance(10**9)
    _assert_same_log(slow, fast)


def test_a_finished_loop_is_freed_without_the_cycle_collector():
    """No reference cycles (loop <-> driver, twin <-> ports): a study worker's trials free
    their model, data and log as soon as they end."""
    import gc
    import weakref

    p = load_params(strategy="U+F")
    warm = ClosedLoop(p, ScriptedOperator(p), max_time_s=0.1)
    warm.advance(5)
    gc.disable()
    try:
        loop = ClosedLoop(p, ScriptedOperator(p), max_time_s=0.1)
        loop.advance(5)
        refs = (weakref.ref(loop), weakref.ref(loop.twin), weakref.ref(loop.fast_driver()))
        del loop
        assert [r() for r in refs] == [None, None, None]
    finally:
        gc.enable()


def test_cached_kernels_are_flushed_when_a_file_they_compile_in_changes(tmp_path):
    """numba tracks only each function's own file; a changed digest of the kernel, planner
    and participant files flushes the loop's cached machine code, once."""
    flushed = []

    class Cache:
        def flush(self):
            flushed.append(1)

    fake = [type("Dispatcher", (), {"_cache": Cache()})() for _ in range(3)]
    assert fastloop._flush_stale_caches(str(tmp_path), fake) is True  # no digest yet
    assert fastloop._flush_stale_caches(str(tmp_path), fake) is False
    assert len(flushed) == 3
    stamp = tmp_path / "fourarm-kernels.sha256"
    good = stamp.read_text()
    stamp.write_text("0" * 64)  # as if strategies/kernel.py had been edited
    assert fastloop._flush_stale_caches(str(tmp_path), fake) is True
    assert stamp.read_text() == good and len(flushed) == 6
    real = [d for d in vars(fastloop).values() if getattr(d, "_cache", None) is not None]
    assert {"run_ticks", "run_planned", "_first_half"} <= {d.__name__ for d in real}
