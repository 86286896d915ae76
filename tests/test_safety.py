"""The robots stay inside their limits whatever the input or the parameters (issue 13 §2):
the stability bound on parameter combinations, what a tick trusts, the escalation from a hold
to a latched safe stop, bounded commands, sensor faults in the twin, deadlines."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from fourarm.cli import EXIT_FAULTED, main
from fourarm.control.stability import sampled_spectral_radius, stability_problems
from fourarm.deadlines import DeadlineMonitor
from fourarm.errors import ConfigError
from fourarm.params import load_params, params_from_dict
from fourarm.strategies import SharedControl, safety
from fourarm.trial.run import run_trial
from tests.conftest import make_obs

# ------------------------------------------------------------------ parameter combinations


@pytest.mark.parametrize("config, key", [
    ({"timing": {"control_dt_s": 0.02}}, "timing.control_dt_s = 0.02"),
    ({"arm": {"damping_task_n_s_per_m": 2000.0}}, "arm.damping_task_n_s_per_m = 2000"),
    ({"timing": {"control_dt_s": 0.1}, "sim": {"physics_dt_s": 0.01}},
     "timing.control_dt_s = 0.1"),
    ({"arm": {"damping_orthogonal_n_s_per_m": 1500.0}}, "arm.damping_orthogonal_n_s_per_m"),
])
def test_unstable_combinations_are_rejected_with_the_reason(config, key):
    with pytest.raises(ConfigError) as e:
        params_from_dict(config)
    assert key in str(e.value) and "unstable" in str(e.value)


def test_default_parameters_are_well_inside_the_bound():
    p = load_params()
    assert stability_problems(p) == []
    m, d1, dt = p.arm.effective_mass_min_kg, p.arm.damping_task_n_s_per_m, p.timing.control_dt_s
    assert d1 * dt / m < 0.6  # the fast pole 1 - d1 T / m stays near 0.5


def test_spectral_radius_closed_form_for_a_pure_damper():
    # stiffness 0: v[k+1] = (1 - d T / m) v[k]
    assert sampled_spectral_radius(2.0, 0.0, 100.0, 0.01) == pytest.approx(0.5)
    assert sampled_spectral_radius(2.0, 0.0, 500.0, 0.01) == pytest.approx(1.5)


def _bypass(p, **arm):
    """Parameters built without validation (what the bound protects against)."""
    return dataclasses.replace(p, arm=dataclasses.replace(p.arm, **arm))


def _peak_palm_speed(log) -> float:
    v = [np.linalg.norm(np.c_[[log[f"v_{s}_{a}"] for a in "xyz"]].T, axis=1)
         for s in ("left", "right")]
    return float(max(v[0].max(), v[1].max()))


def _chatter(log) -> float:
    """RMS of the left palm velocity's change from tick to tick (m/s)."""
    v = np.array([log[f"v_left_{a}"] for a in "xyz"]).T
    return float(np.sqrt(np.mean(np.sum(np.diff(v, axis=0) ** 2, axis=1))))


def test_the_bound_predicts_the_twins_instability():
    """Inside the bound (d1 T = 2.5 kg < 2 m = 3 kg) the twin is stable; beyond it (4.5 kg)
    its palms chatter (measured: the RMS tick-to-tick change of the palm velocity, 0.007 m/s
    inside, 0.4 beyond), and the runtime monitor stops the robots."""
    base = load_params(strategy="U")
    inside = _bypass(base, damping_task_n_s_per_m=500.0, damping_orthogonal_n_s_per_m=500.0)
    beyond = _bypass(base, damping_task_n_s_per_m=900.0, damping_orthogonal_n_s_per_m=900.0)
    assert stability_problems(inside) == [] and stability_problems(beyond)
    ok = run_trial(inside, max_time_s=4.0)
    assert not ok.metrics["faulted"] and _peak_palm_speed(ok.log) < 0.35
    assert _chatter(ok.log) < 0.02
    bad = run_trial(beyond, max_time_s=4.0)
    assert bad.metrics["faulted"] and bad.metrics["fault_reason"] == "palm velocity chattering"
    assert _chatter(bad.log) > 0.1


def test_an_unstable_loop_goes_to_a_safe_stop_and_the_trial_is_faulted():
    """The issue's first example, with validation bypassed: the palm or a joint runs away;
    the robots stop within a fraction of a second and the trial ends, marked faulted."""
    base = load_params(strategy="U")
    p = dataclasses.replace(base, timing=dataclasses.replace(base.timing, control_dt_s=0.02))
    r = run_trial(p, max_time_s=10.0)
    m = r.metrics
    assert m["faulted"] and m["fault_reason"] in (
        "palm speed over its limit", "joint near its velocity limit",
        "joint near its position limit") and m["fault_t_s"] < 1.0
    assert m["sim_time_s"] < 10.0  # the trial ended at the stop
    stopped = np.asarray(r.log["hold_reason"]) == m["fault_reason"]
    i = int(np.argmax(stopped))
    assert stopped[i:].all()  # latched: every tick after it is a stop
    tau = np.array([r.log[f"tau_m_{s}_{k}"][i + 1:] for s in ("left", "right")
                    for k in range(1, 6)])
    assert np.all(tau == 0.0)  # the platforms are freed


def test_run_exits_non_zero_when_the_robots_stop(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[safety]\npalm_speed_fault_m_s = 0.05\n")  # a normal reach breaks it
    out = tmp_path / "run"
    rc = main(["run", "--strategy", "U", "--max-time-s", "6", "--config", str(cfg),
               "--out", str(out), "--quiet"])
    assert rc == EXIT_FAULTED
    m = json.loads((out / "metrics.json").read_text())
    assert m["faulted"] and m["fault_reason"] == "palm speed over its limit"
    assert "safe stop" in capsys.readouterr().err


# ------------------------------------------------------------------ what a tick trusts


@pytest.fixture(scope="module")
def uf():
    return SharedControl(load_params(strategy="U+F"))


def _replace(obs, **kw):
    return dataclasses.replace(obs, **kw)


def _step(sc, obs, state=None, dt=0.005):
    return sc.step(sc.initial_state() if state is None else state, obs, dt)


@pytest.mark.parametrize("change, reason", [
    (dict(palm_velocity_m_s=np.full((2, 3), 1e3)), "palm speed beyond the sensor bound"),
    (dict(palm_angvel_rad_s=np.full((2, 3), 50.0)), "palm angular speed beyond"),
    (dict(palm_force_n=np.array(((0.0, 1e6, 0.0), (0.0, -1e6, 0.0)))), "F/T sensor range"),
    (dict(palm_position_m=np.array(((-0.5, 0.5, -0.32), (-0.5, 0.4, 0.2)))), "workspace"),
    (dict(xi=np.full((2, 5), 1.0)), "platform reading beyond its range"),
    (dict(xi_dot=np.full((2, 5), 100.0)), "platform speed beyond"),
    (dict(sample_t_s=np.array((1.0, 1.0, 1.0, 1.5))), "time stamp in the future"),
    (dict(sample_t_s=np.array((0.9, 1.0, 1.0, 1.0))), "stale sample"),
    (dict(palm_quat_wxyz=np.zeros((2, 4))), "non-unit palm quaternion"),
])
def test_a_reading_beyond_a_physical_bound_holds(uf, change, reason):
    cmd_ok = _step(uf, make_obs(t=1.0, f_left=20.0, f_right=20.0))[1]
    state, cmd, tel = _step(uf, _replace(make_obs(t=1.0, f_left=20.0, f_right=20.0), **change))
    assert not tel.input_valid and reason in tel.hold_reason and not tel.faulted
    assert np.all(cmd.palm_velocity_desired_m_s == 0.0)
    assert np.all(np.isfinite(cmd.force_control_n))
    assert np.linalg.norm(cmd.force_control_n, axis=1).max() <= 140.0 + 1e-9
    assert int(state.window_count) == 0  # nothing entered the grasp window
    assert np.isfinite(cmd_ok.force_control_n).all()


def test_a_force_spike_does_not_count_towards_the_grasp(uf):
    state = uf.initial_state()
    for k in range(20):  # 1e6 N readings: never a grasp
        state, _, tel = uf.step(state, make_obs(t=0.005 * k, f_left=1e6, f_right=1e6), 0.005)
        assert not tel.grasped
    assert int(state.window_count) == 0


def test_the_hold_is_finite_for_any_input(uf):
    huge = make_obs(t=1.0, v=np.full((2, 3), 1.7e308))
    huge = _replace(huge, palm_angvel_rad_s=np.full((2, 3), -1.7e308),
                    xi_dot=np.full((2, 5), 1.7e308))
    _, cmd, tel = _step(uf, huge)
    assert not tel.input_valid
    for a in (cmd.force_control_n, cmd.torque_control_nm, cmd.platform_torque_command):
        assert np.isfinite(a).all()
        assert np.all(a == 0.0)  # a speed that is not a measurement is not damped
    # a real speed just under its bound: damped, within the wrench bound
    fast = _replace(make_obs(t=1.0, v=np.full((2, 3), 1.7)), palm_force_n=np.full((2, 3), 1e6))
    _, cmd, tel = _step(uf, fast)
    assert not tel.input_valid
    assert np.linalg.norm(cmd.force_control_n, axis=1).max() == pytest.approx(140.0)


@pytest.mark.parametrize("dt", [0.0, -0.005, math.nan, math.inf])
def test_a_control_period_not_above_zero_is_an_error(uf, dt):
    with pytest.raises(ValueError, match="control period"):
        _step(uf, make_obs(), dt=dt)


def test_a_time_stamp_that_goes_backwards_is_invalid(uf):
    state, _, tel = _step(uf, make_obs(t=1.0))
    assert tel.input_valid
    state, _, tel = uf.step(state, make_obs(t=0.99), 0.005)
    assert not tel.input_valid and tel.hold_reason == "time stamp went backwards"
    fresh = make_obs(t=1.005, sample_t=np.array((1.005, 0.5, 1.005, 1.005)))
    state, _, tel = uf.step(state, fresh, 0.005)
    assert tel.hold_reason == "time stamp went backwards"  # right arm's stamp < its last


def test_frozen_samples_hold_then_latch_a_safe_stop_that_needs_a_reset(uf):
    """1000 identical observations whose sources stop: stale after sensor_max_age_s (4
    ticks), a latched stop after invalid_ticks_to_stop more, kept until the reset."""
    p = uf.params
    state = uf.initial_state()
    frozen = np.zeros(4)
    first_stale = first_stop = None
    for k in range(1000):
        obs = make_obs(t=0.005 * k, sample_t=frozen)
        state, cmd, tel = uf.step(state, obs, 0.005)
        if not tel.input_valid and first_stale is None:
            first_stale = k
        if tel.faulted and first_stop is None:
            first_stop = k
    assert first_stale == int(round(p.timing.sensor_max_age_s / 0.005)) + 1
    assert first_stop == first_stale + p.safety.invalid_ticks_to_stop - 1
    assert tel.faulted and "stale sample" in tel.hold_reason
    assert np.all(cmd.platform_torque_command == 0.0)  # the feet are freed
    # fresh data does not clear a latched stop ...
    state, _, tel = uf.step(state, make_obs(t=5.0), 0.005)
    assert tel.faulted
    # ... the explicit reset does
    state = uf.reset(state)
    state, _, tel = uf.step(state, make_obs(t=5.005), 0.005)
    assert tel.input_valid and not tel.faulted


def test_a_few_bad_samples_only_hold(uf):
    state = uf.initial_state()
    n = uf.params.safety.invalid_ticks_to_stop
    for k in range(3 * n):
        bad = (k % n) < n - 1  # n - 1 bad in a row, then one good
        obs = make_obs(t=0.005 * k, v=np.full((2, 3), 1e3) if bad else None)
        state, _, tel = uf.step(state, obs, 0.005)
        assert tel.input_valid != bad and not tel.faulted


def test_measured_overspeed_and_joint_limits_latch(uf):
    n = uf.params.safety.palm_speed_fault_ticks
    state = uf.initial_state()
    fast = np.array(((0.0, 0.7, 0.0), (0.0, 0.0, 0.0)))  # within the sensor bound, over 0.6
    for k in range(n):
        state, _, tel = uf.step(state, make_obs(t=0.005 * k, v=fast), 0.005)
        assert tel.faulted == (k == n - 1)
    assert tel.hold_reason == "palm speed over its limit"
    q = np.zeros((2, 7))
    q[1, 3] = math.radians(118.0)  # 2 deg from the 120 deg limit of joint 4
    obs = _replace(make_obs(t=1.0), joint_position_rad=q, joint_velocity_rad_s=np.zeros((2, 7)))
    _, _, tel = _step(uf, obs)
    assert tel.faulted and tel.hold_reason == "joint near its position limit"
    qd = np.zeros((2, 7))
    qd[0, 0] = math.radians(105.0)  # over 0.9 x 110 deg/s
    obs = _replace(make_obs(t=1.0), joint_position_rad=np.zeros((2, 7)), joint_velocity_rad_s=qd)
    _, _, tel = _step(uf, obs)
    assert tel.faulted and tel.hold_reason == "joint near its velocity limit"


def test_a_trip_from_outside_latches(uf):
    state = uf.trip(uf.initial_state(), safety.DEADLINE_MISSES, 2.0)
    _, cmd, tel = uf.step(state, make_obs(t=2.0), 0.005)
    assert tel.faulted and tel.hold_reason == "control deadlines missed in a row"


def test_commands_are_bounded_for_a_valid_but_extreme_sample(uf):
    """A palm far from its attractor, moving fast the other way, within every bound: the
    wrench is saturated to its documented limit."""
    obs = make_obs(t=1.0, v=np.array(((2.5, 0.0, 0.0), (-2.5, 0.0, 0.0))))
    _, cmd, tel = _step(uf, obs)
    assert tel.input_valid
    assert np.linalg.norm(cmd.force_control_n, axis=1).max() <= 140.0 + 1e-9


# ------------------------------------------------------------------ sensor faults in the twin


def _faulty(strategy: str, **faults):
    p = load_params(strategy=strategy)
    return dataclasses.replace(p, sim=dataclasses.replace(
        p.sim, faults=dataclasses.replace(p.sim.faults, **faults)))


def test_a_frozen_ft_stream_leads_to_a_safe_stop_within_the_stated_time():
    p = _faulty("U", ft_side="right", ft_freeze_t_s=1.0)
    r = run_trial(p, max_time_s=4.0)
    m = r.metrics
    stated = p.timing.sensor_max_age_s + p.safety.invalid_ticks_to_stop * p.timing.control_dt_s
    assert m["faulted"] and m["fault_reason"] == "unusable samples in a row (stale sample)"
    assert 1.0 < m["fault_t_s"] <= 1.0 + stated + 1e-9


def test_a_single_ft_spike_causes_no_fall_and_no_stop():
    """200 N on one raw sample of the left F/T while the object is held up (U+F, t = 15 s)."""
    p = _faulty("U+F", ft_side="left", ft_spike_n=(0.0, 0.0, 200.0), ft_spike_t_s=15.0)
    r = run_trial(p, max_time_s=20.0)
    m = r.metrics
    t = np.asarray(r.log["t_s"])
    k = int(np.searchsorted(t, 15.0))
    assert abs(r.log["force_meas_left_n"][k + 1] - r.log["force_meas_left_n"][k - 1]) > 5.0
    assert m["falls"] == 0 and not m["faulted"]


def test_a_huge_ft_spike_is_dropped_by_the_driver():
    p = _faulty("U", ft_side="left", ft_spike_n=(0.0, 0.0, 1e6), ft_spike_t_s=1.0)
    r = run_trial(p, max_time_s=2.0)
    f = np.asarray(r.log["force_meas_left_n"])
    assert np.abs(f).max() < 50.0 and not r.metrics["faulted"]


def test_an_encoder_glitch_holds_one_tick():
    p = _faulty("U", encoder_side="right", encoder_glitch=(0.0, 0.0, 0.0, 1.0, 0.0),
                encoder_glitch_t_s=1.0)
    m = run_trial(p, max_time_s=2.0).metrics
    assert m["holds"] == {"platform reading beyond its range": 1} and not m["faulted"]


def test_dropped_platform_messages_hold_only_when_stale():
    p = _faulty("U", encoder_side="both", platform_drop_probability=0.5)
    r = run_trial(p, max_time_s=3.0)
    m = r.metrics
    assert not m["faulted"] and set(m["holds"]) == {"stale sample"}
    assert 0 < m["hold_ticks"] < 0.1 * len(r.log["t_s"])


def test_bias_drift_shows_in_the_measured_force():
    p = _faulty("U", ft_side="left", ft_drift_n_per_s=(0.0, 0.0, 2.0))
    r = run_trial(p, max_time_s=3.0)
    f = np.array([r.log["force_meas_left_n"]])[0]
    base = run_trial(load_params(strategy="U"), max_time_s=3.0).log["force_meas_left_n"]
    assert abs(abs(f[-1] - base[-1]) - 2.0 * 3.0) < 1.0  # 2 N/s for 3 s, along the tool axis


# ------------------------------------------------------------------ deadlines


def test_deadline_monitor_counts_overruns_and_trips():
    d = DeadlineMonitor(period_s=0.005, max_consecutive_misses=3)
    t = 0.0
    for _ in range(10):  # on time
        assert not d.tick(t)
        t += 0.005
    for k in range(3):  # each 4 ms late: misses in a row
        assert d.tick(d.next_deadline_s() + 0.004)
        assert d.tripped == (k == 2)
    s = d.summary()
    assert s["overruns"] == 3 and s["longest_miss_run"] == 3 and s["tripped"]
    assert s["period_p50_ms"] == pytest.approx(5.0)


def test_a_following_deadline_monitor_counts_late_ticks_not_a_shifted_phase():
    """The bridge's controller follows the devices' clock: one 3 ms shift of their phase is
    one late tick, not a late tick for ever after (as for a loop with its own schedule)."""
    own, follow = DeadlineMonitor(0.005), DeadlineMonitor(0.005, follow=True)
    times = [0.005 * k for k in range(10)] + [0.005 * k + 0.003 for k in range(10, 20)]
    for t in times:
        own.tick(t)
        follow.tick(t)
    assert follow.overruns == 1
    assert own.overruns == 10
