"""The virtual participant's pieces on their own, and its population."""


import numpy as np
import pytest

from fourarm.errors import ConfigError
from fourarm.operator.motor import (
    ThreeCompartmentFatigue,
    fitts_time,
    minimum_jerk,
    minimum_jerk_peak_speed,
    signal_dependent_noise,
)
from fourarm.operator.population import ParticipantParams, draw_population, load_participant


def test_minimum_jerk_has_its_analytic_peak_speed():
    T, D = 0.8, 0.3
    ts = np.linspace(0, T, 8001)
    x = np.array([minimum_jerk(0.0, D, t, T) for t in ts])
    v = np.diff(x) / np.diff(ts)
    assert v.max() == pytest.approx(minimum_jerk_peak_speed(D, T), rel=1e-3)
    assert v.max() == pytest.approx(1.875 * D / T, rel=1e-3)
    assert x[0] == 0.0 and x[-1] == pytest.approx(D)
    assert np.argmax(v) == pytest.approx(len(v) / 2, abs=2)


def test_fitts_law():
    assert fitts_time(0.14, 0.02, 0.3, 0.2) == pytest.approx(0.3 + 0.2 * 3.0)


def test_delay_ring_of_the_planner():
    """A 0.1 s delay at 5 ms: the first value until the ring is full, then 20 pushes late."""
    from fourarm.operator.planner import _push, _ring_rows

    ring = np.zeros((_ring_rows(0.1, 0.005), 1))
    out = [ring[_push(ring, n, np.array([float(n)])), 0] for n in range(60)]
    assert out[:21] == [0.0] * 21 and out[21] == 1.0 and out[59] == 39.0


def test_signal_dependent_noise_grows_with_the_command():
    rng = np.random.default_rng(0)
    z = np.zeros(20000)
    small = signal_dependent_noise(np.full(20000, 1.0), 0.05, rng.standard_normal(20000), 0.0,
                                   z) - 1.0
    big = signal_dependent_noise(np.full(20000, 10.0), 0.05, rng.standard_normal(20000), 0.0,
                                 z) - 10.0
    assert small.std() == pytest.approx(0.05, rel=0.05)
    assert big.std() == pytest.approx(0.5, rel=0.05)
    # the floor: constant variance, whatever the command
    floor = signal_dependent_noise(0.0, 0.05, 1.0, 0.2, 2.0)
    assert floor == pytest.approx(0.4)


def test_fatigue_under_sustained_load_then_recovery_at_rest():
    f = ThreeCompartmentFatigue(0.0150, 0.00149)
    for _ in range(int(120 / 0.05)):
        f.step(0.5, 0.05)
    tired = f.capacity
    assert tired < 0.8
    assert f.m_a + f.m_f + f.m_r == pytest.approx(1.0)
    for _ in range(int(120 / 0.05)):
        f.step(0.0, 0.05)
    assert f.capacity > tired + 0.1  # recovers at rest


def test_population_is_seeded_and_in_literature_ranges():
    a, b = draw_population(12, 5), draw_population(12, 5)
    assert a == b and draw_population(12, 6) != a
    for pp in a:
        assert 0.10 <= pp.visual_delay_s <= 0.15 and 0.32 <= pp.reaction_time_s <= 0.45
        assert 0.01 <= pp.motor_noise_k <= 0.05


def test_participant_toml(tmp_path):
    f = tmp_path / "tall.toml"
    f.write_text('strength_scale = 1.2\nyaw_range_deg = 12.0\ndominant_leg = "left"\n')
    pp = load_participant(str(f))
    assert pp.strength_scale == 1.2 and pp.dominant_leg == "left" and pp.name == "tall"
    assert load_participant("default") == ParticipantParams()
    f.write_text("strength_scale = 9.0\n")
    with pytest.raises(ConfigError, match="participant.strength_scale"):
        load_participant(str(f))
    with pytest.raises(ConfigError):
        load_participant(str(tmp_path / "nope.toml"))


def test_fatigue_closed_form_of_one_euler_step():
    """One step of eq. (Xia & Frey Law 2008) by hand: M_A = 0.2, M_F = 0.1, M_R = 0.7,
    TL = 0.5, F = 0.01, R = 0.002, L_D = 10, dt = 0.01: C = min(10 * 0.3, 10 * 0.7) = 3."""
    from fourarm.operator.motor import FatigueRates, fatigue_step

    ma, mf, mr = fatigue_step(0.2, 0.1, 0.7, 0.5, 0.01, 0.002, FatigueRates(), 0.01)
    da, df, dr = 3 - 0.01 * 0.2, 0.01 * 0.2 - 0.002 * 0.1, -3 + 0.002 * 0.1
    want = np.array((0.2 + 0.01 * da, 0.1 + 0.01 * df, 0.7 + 0.01 * dr))
    np.testing.assert_allclose((ma, mf, mr), want / want.sum(), rtol=1e-12)
    # relaxing (TL < M_A) uses L_R, and recovery at rest is r = 15 times faster
    ma, mf, mr = fatigue_step(0.2, 0.1, 0.7, 0.0, 0.01, 0.002, FatigueRates(l_r=5.0), 0.01)
    da, df, dr = 5 * -0.2 - 0.01 * 0.2, 0.01 * 0.2 - 15 * 0.002 * 0.1, 1.0 + 15 * 0.002 * 0.1
    want = np.array((0.2 + 0.01 * da, 0.1 + 0.01 * df, 0.7 + 0.01 * dr))
    np.testing.assert_allclose((ma, mf, mr), want / want.sum(), rtol=1e-12)


def test_tuning_constants_are_parameters_from_toml(tmp_path):
    """Every tuning constant of the model is a field of ParticipantParams.tuning, validated,
    settable from TOML, and acts: with moves of one Fitts time instead of two, the palms
    travel further in the first second of the approach."""
    import dataclasses

    from fourarm.operator.participant import VirtualParticipant
    from fourarm.params import load_params
    from fourarm.sim.loop import ClosedLoop
    from fourarm.trial.drive import participant_driver

    f = tmp_path / "quick.toml"
    f.write_text("[tuning]\nmove_time_factor = 1.0\ngrasp_felt_threshold_n = 3.0\n")
    pp = load_participant(str(f))
    assert pp.tuning.move_time_factor == 1.0 and pp.tuning.grasp_felt_threshold_n == 3.0
    assert pp.tuning.squeeze_max_m == ParticipantParams().tuning.squeeze_max_m
    f.write_text("[tuning]\nmove_time_factor = -1.0\n")
    with pytest.raises(ConfigError, match="participant.tuning.move_time_factor"):
        load_participant(str(f))
    f.write_text("[tuning]\nno_such_constant = 1.0\n")
    with pytest.raises(ConfigError, match="no_such_constant"):
        load_participant(str(f))
    fields = dataclasses.fields(type(pp.tuning))
    assert len(fields) > 60 and all(fd.metadata["doc"] and fd.metadata["src"] for fd in fields)

    p = load_params(strategy="U+F")
    travel = {}
    for factor in (2.0, 1.0):
        tuned = dataclasses.replace(pp, tuning=dataclasses.replace(pp.tuning,
                                                                   move_time_factor=factor))
        loop = ClosedLoop(p, VirtualParticipant(tuned, p, 0), max_time_s=1.2,
                          driver=participant_driver)
        loop.run()
        y = loop.log.column("x_left_y")
        travel[factor] = abs(y[-1] - y[0])
    assert travel[1.0] > 1.3 * travel[2.0] > 0.0
