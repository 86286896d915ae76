"""The one closed loop (``fourarm.sim.loop``): views, chunking, drivers, bad samples, the lazy
sensors, and the same code as plain Python (``NUMBA_DISABLE_JIT=1``)."""

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from fourarm.operator.participant import VirtualParticipant
from fourarm.operator.population import ParticipantParams
from fourarm.operator.scripted import ScriptedOperator
from fourarm.params import load_params
from fourarm.sim import log_schema
from fourarm.sim.loop import ClosedLoop
from fourarm.sim.twin import disable_flags_view
from fourarm.trial.drive import participant_driver


def _assert_same_log(a, b, atol=0.0):
    da, db = a.log.as_dict(), b.log.as_dict()
    assert a.log.n == b.log.n > 0
    assert (da["mode"] == db["mode"]).all()
    for c in a.log.columns:
        if da[c].dtype == object:  # text (hold_reason)
            assert (da[c] == db[c]).all(), c
            continue
        np.testing.assert_allclose(db[c].astype(float), da[c].astype(float), atol=atol,
                                   rtol=0, equal_nan=True, err_msg=c)


def _participant_loop(p, seed=2, seconds=1.0, compiled=True, pp=None):
    vp = VirtualParticipant(pp or ParticipantParams(), p, seed)
    return ClosedLoop(p, vp, seed=3, max_time_s=seconds,
                      driver=participant_driver if compiled else None)


def test_compiled_participant_driver_equals_act_per_tick():
    """The trial's compiled driver makes the same calls as ``act`` once per tick from
    Python: the same log bit for bit, and the same participant state."""
    p = load_params(strategy="C+F")
    a = _participant_loop(p, compiled=False, seconds=2.0)
    b = _participant_loop(p, compiled=True, seconds=2.0)
    a.run()
    b.advance(10**9)
    _assert_same_log(a, b)
    assert a.operator.workload_proxies() == b.operator.workload_proxies()
    assert a.operator.workload_proxies()["foot_effort_integral_s"] > 0
    np.testing.assert_array_equal(a.operator.xi_eq, b.operator.xi_eq)


def test_chunk_boundaries_do_not_change_the_trial():
    """advance() in odd chunk sizes (cutting planning periods) gives the same log."""
    p = load_params(strategy="U+F")
    whole = _participant_loop(p)
    whole.advance(10**9)
    cut = _participant_loop(p)
    sizes = [3, 7, 1, 5]
    k = 0
    while cut.advance(sizes[k % 4]):
        k += 1
    _assert_same_log(whole, cut)


def test_the_loop_objects_are_views_of_one_state():
    """Mode, telemetry, percept and log follow the loop's state at once (nothing to sync)."""
    p = load_params(strategy="U")
    loop = ClosedLoop(p, ScriptedOperator(p), max_time_s=0.5)
    loop.advance(40)
    assert loop.log.n == loop.tick_count == 40
    tel = loop.telemetry
    out, x = loop.state.out[0], loop.state.x[0]  # the loop's records
    np.testing.assert_array_equal(tel.force_normal_meas_n, out.force_normal_meas_n)
    np.testing.assert_array_equal(loop.last_tau_m, out.platform_torque_command)
    pc = loop.percept()
    np.testing.assert_array_equal(pc.xi, x.xi)
    assert pc.t_s == pytest.approx(40 * p.timing.control_dt_s)
    # the last logged row is the tick before the current one
    assert loop.log.column("t_s")[-1] == pytest.approx(39 * p.timing.control_dt_s)
    loop.state.s[0].mode = 3
    assert loop.mode == "fetching" and loop.telemetry.mode == "fetching"


def test_ft_noise_is_drawn_from_the_twins_stream():
    p = load_params(strategy="U+F")
    p = dataclasses.replace(p, sim=dataclasses.replace(p.sim, ft_noise_std_n=0.5))
    runs = []
    for _ in range(2):
        loop = ClosedLoop(p, ScriptedOperator(p), seed=4, max_time_s=0.5)
        loop.run()
        runs.append(loop)
    _assert_same_log(*runs)
    quiet = ClosedLoop(load_params(strategy="U+F"), ScriptedOperator(p), seed=4,
                       max_time_s=0.5)
    quiet.run()

    def jitter(loop):  # tick-to-tick roughness of the measured force (N)
        return np.std(np.diff(loop.log.column("force_meas_left_n"), 2))

    assert jitter(runs[0]) > 10 * jitter(quiet)  # the noise is on, and only with noise


def test_a_nan_sensor_holds_with_damping_only():
    p = load_params(strategy="U")
    loop = ClosedLoop(p, ScriptedOperator(p), max_time_s=0.3)
    loop.twin.arms[0].sensor_bias = np.array((np.nan, 0.0, 0.0))
    loop.run()
    log = loop.log.as_dict()
    assert not log["input_valid"][1:].any()
    assert np.all(log["vd_left_x"][1:] == 0.0) and np.isfinite(log["q_left_1"]).all()
    assert np.isnan(log["force_meas_left_n"][1:]).all()
    assert np.all(log["tau_d_left_1"][1:] == 0.0)


def test_planning_layer_runs_once_per_period():
    """The equilibrium command changes only at planning updates."""
    p = load_params()
    for period, every in ((0.005, 1), (0.02, 4), (0.03, 6)):
        pp = dataclasses.replace(ParticipantParams(), planning_period_s=period)
        vp = VirtualParticipant(pp, p, 0)
        loop = ClosedLoop(p, vp, max_time_s=0.3)
        changes = []
        prev = vp.xi_eq.copy()
        for k in range(loop.n_ticks):
            loop.advance(1)
            if not np.array_equal(prev, vp.xi_eq):
                changes.append(k)
            prev = vp.xi_eq.copy()
        assert vp.plan_every == every
        assert len(changes) > 3
        assert all(k % every == 0 for k in changes), (period, changes[:5])


def test_lazy_sensors_leave_the_trajectory_unchanged():
    """Sensors computed only on each tick's last physics step: the same trial."""
    p = load_params(strategy="C+F")
    a = _participant_loop(p, seconds=1.5)
    assert a.twin.device.lazy_sensors
    b = _participant_loop(p, seconds=1.5)
    b.twin.device.lazy_sensors = False
    a.advance(10**9)
    participant_driver(b, b.n_ticks)
    _assert_same_log(a, b)


def test_disable_flags_view_is_the_models_field():
    """The lazy-sensor switch writes model.opt.disableflags and leaves it as it was."""
    p = load_params(strategy="U")
    loop = ClosedLoop(p, ScriptedOperator(p), max_time_s=0.1)
    m = loop.twin.model
    view = disable_flags_view(m)
    assert view is not None and view.shape == (1,)
    m.opt.disableflags = 4
    assert int(view[0]) == 4
    view[0] = 0
    assert int(m.opt.disableflags) == 0


def test_log_columns_come_from_the_schema():
    p = load_params(strategy="U")
    loop = ClosedLoop(p, ScriptedOperator(p), max_time_s=0.1)
    loop.run()
    assert loop.log.columns == list(log_schema.COLUMN_NAMES)
    row = loop.log.data[loop.log.n - 1]
    x = loop.log.index
    # the palm normal column is z_o of the palm quaternion of the same tick
    assert row[x["zo_left_y"]] == pytest.approx(-1.0, abs=0.05)
    assert row[x["zo_right_y"]] == pytest.approx(1.0, abs=0.05)
    here = os.path.dirname(__file__)
    doc = open(os.path.join(here, "..", "docs", "interfaces.md"), encoding="utf-8").read()
    assert log_schema.markdown_table() in doc, "docs/interfaces.md: regenerate the column table"


_DUMP = """
import json, sys
import numpy as np
from fourarm.params import load_params
from fourarm.trial.run import run_trial
r = run_trial(load_params(strategy=sys.argv[1]), seed=1, max_time_s=float(sys.argv[2]))
text = ("mode", "hold_reason")
cols = [k for k in r.log if k not in text]
np.savez(sys.argv[3], **{k: np.asarray(r.log[k], dtype=float) for k in cols},
         **{k: np.array([str(m) for m in r.log[k]]) for k in text})
print(json.dumps(r.metrics["workload_proxies"]))
"""


@pytest.mark.slow
def test_uncompiled_is_the_same_code(tmp_path):
    """NUMBA_DISABLE_JIT=1 runs the production path as Python (the physics through the mujoco
    bindings): the same trial to 1e-9 on every column."""
    outs = {}
    for jit in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit)
        path = tmp_path / f"log{jit}.npz"
        res = subprocess.run([sys.executable, "-c", _DUMP, "C+F", "6", str(path)], env=env,
                             capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr[-2000:]
        outs[jit] = (np.load(path), json.loads(res.stdout.strip().splitlines()[-1]))
    (a, wa), (b, wb) = outs["0"], outs["1"]
    assert len(a["t_s"]) == 1200
    assert (a["mode"] == b["mode"]).all() and (a["hold_reason"] == b["hold_reason"]).all()
    for c in a.files:
        if c not in ("mode", "hold_reason"):
            np.testing.assert_allclose(b[c], a[c], rtol=0, atol=1e-9, equal_nan=True,
                                       err_msg=c)
    assert np.abs(a["x_left_y"] - a["x_left_y"][0]).max() > 1e-3  # the palms moved
    for k in wa:
        assert wb[k] == pytest.approx(wa[k], rel=1e-9, abs=1e-12)


def test_cached_code_is_flushed_when_a_compiled_source_changes(tmp_path):
    """numba keys a cached function on its own file only; the package's digest of every file
    with compiled functions flushes all of them when any changes."""
    from fourarm.jit import ensure_fresh_caches

    pkg, cache = tmp_path / "pkg", tmp_path / "pkg" / "__pycache__"
    cache.mkdir(parents=True)
    (pkg / "a.py").write_text("@jit\ndef f(x):\n    return x\n")
    (pkg / "b.py").write_text("def g():\n    return 1\n")  # no compiled code: not watched
    for name in ("a.f-1.py311.nbi", "a.f-1.py311.1.nbc"):
        (cache / name).write_text("cached")
    assert ensure_fresh_caches(str(pkg), [str(cache)]) is True  # no digest yet: flush
    assert not list(cache.glob("*.nb?"))
    (cache / "a.f-1.py311.nbi").write_text("cached again")
    assert ensure_fresh_caches(str(pkg), [str(cache)]) is False  # unchanged
    (pkg / "b.py").write_text("def g():\n    return 2\n")
    assert ensure_fresh_caches(str(pkg), [str(cache)]) is False  # not a compiled source
    assert (cache / "a.f-1.py311.nbi").exists()
    (pkg / "a.py").write_text("@jit\ndef f(x):\n    return x + 1\n")
    assert ensure_fresh_caches(str(pkg), [str(cache)]) is True  # a compiled source changed
    assert not (cache / "a.f-1.py311.nbi").exists()
