"""Property tests (hypothesis): whatever a strategy is fed — NaN, inf, ±1e308, spikes, zero
vectors, zero or non-unit quaternions, stale, backward or future time stamps — every command
is finite and inside the envelope (issue 13 §2).

``FOURARM_FUZZ_EXAMPLES`` sequences of ``OBS_PER_EXAMPLE`` observations per strategy: 40 in
``make test`` (800 observations), 500 in ``make fuzz`` (10,000 per strategy)."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fourarm.params import STRATEGIES, load_params
from fourarm.strategies import Observation, SharedControl

EXAMPLES = int(os.environ.get("FOURARM_FUZZ_EXAMPLES", "40"))
OBS_PER_EXAMPLE = 20
DT = 0.005
S = math.sqrt(0.5)

SPECIAL = st.sampled_from([math.nan, math.inf, -math.inf, 1.7e308, -1.7e308, 1e6, -1e6, 0.0,
                           1e-300])


def _values(scale: float):
    """Mostly plausible readings, sometimes hostile ones."""
    return st.one_of(st.floats(-scale, scale, allow_nan=False), SPECIAL)


def _array(shape, scale, base=None):
    n = int(np.prod(shape))
    plain = st.lists(st.floats(-scale, scale, allow_nan=False), min_size=n, max_size=n)
    hostile = st.lists(_values(scale), min_size=n, max_size=n)
    zeros = st.just([0.0] * n)

    def build(v):
        a = np.array(v, dtype=float).reshape(shape)
        return a if base is None else a + base

    return st.one_of(plain, plain, hostile, zeros).map(build)


def _quats():
    unit = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).map(
        lambda q: np.array(q) / np.linalg.norm(q) if np.linalg.norm(q) > 1e-3
        else np.array((1.0, 0, 0, 0)))
    facing = st.just(np.array(((S, S, 0.0, 0.0), (S, -S, 0.0, 0.0))))
    zero = st.just(np.zeros((2, 4)))
    scaled = st.floats(0.5, 2.0).map(lambda k: k * np.array(((S, S, 0, 0), (S, -S, 0, 0))))
    hostile = _array((2, 4), 2.0)
    return st.one_of(facing, facing, st.tuples(unit, unit).map(np.array), zero, scaled, hostile)


PALMS = np.array(((-0.5, 0.5, 0.2), (-0.5, 0.4, 0.2)))


@st.composite
def observation_sequences(draw):
    t = draw(st.floats(0.0, 100.0))
    seq = []
    for _ in range(OBS_PER_EXAMPLE):
        t += draw(st.sampled_from([DT, DT, DT, 0.0, -DT, 0.5]))  # on time, repeated, backward
        stamp_kind = draw(st.sampled_from(["none", "fresh", "stale", "future", "back", "nan"]))
        stamps = {"none": None, "fresh": np.full(4, t), "stale": np.full(4, t - 1.0),
                  "future": np.full(4, t + 1.0), "back": np.full(4, t - 1e4),
                  "nan": np.array((t, math.nan, t, t))}[stamp_kind]
        force = draw(st.one_of(
            st.floats(0, 60).map(lambda f: np.array(((0, f, 0), (0, -f, 0)), dtype=float)),
            _array((2, 3), 100.0)))
        seq.append(Observation(
            t_s=t, palm_position_m=draw(_array((2, 3), 0.3, PALMS)),
            palm_velocity_m_s=draw(_array((2, 3), 0.5)), palm_quat_wxyz=draw(_quats()),
            palm_angvel_rad_s=draw(_array((2, 3), 2.0)), palm_force_n=force,
            xi=draw(_array((2, 5), 0.3)), xi_dot=draw(_array((2, 5), 1.0)), sample_t_s=stamps))
    return seq


@pytest.fixture(scope="module", params=STRATEGIES)
def controller(request):
    return SharedControl(load_params(strategy=request.param))


def _check(sc: SharedControl, obs: Observation, cmd, tel) -> None:
    p = sc.params
    for name in ("palm_velocity_desired_m_s", "palm_angvel_desired_rad_s", "force_control_n",
                 "torque_control_nm", "platform_torque_reflected", "platform_torque_command"):
        assert np.isfinite(getattr(cmd, name)).all(), name
    speed = np.linalg.norm(cmd.palm_velocity_desired_m_s, axis=1)
    limit = (p.arm.speed_limit_coordinated_m_per_s if tel.coordinated
             else p.arm.speed_limit_individual_m_per_s)
    assert (speed <= limit + 1e-9).all()
    if tel.input_valid:  # the floor of 0.15 m: no desired descent below it
        z = obs.palm_position_m[:, 2]
        floor = np.minimum((p.arm.min_height_m - z) / DT, 0.0)
        assert (cmd.palm_velocity_desired_m_s[:, 2] >= floor - 1e-9).all()
    else:
        assert (speed == 0.0).all()
    assert (np.linalg.norm(cmd.force_control_n, axis=1)
            <= p.safety.force_command_limit_n + 1e-9).all()
    assert (np.linalg.norm(cmd.torque_control_nm, axis=1)
            <= p.safety.torque_command_limit_nm + 1e-9).all()
    assert (np.abs(cmd.platform_torque_command) <= np.array(p.platform.effort_limit)
            + 1e-9).all()
    assert (np.abs(cmd.platform_torque_reflected) <= np.array(p.platform.haptic_limit)
            + 1e-9).all()


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.large_base_example,
                                 HealthCheck.function_scoped_fixture])
@given(seq=observation_sequences())
def test_every_command_is_finite_and_inside_the_envelope(controller, seq):
    state = controller.initial_state()
    for obs in seq:
        state, cmd, tel = controller.step(state, obs, DT)
        _check(controller, obs, cmd, tel)
        if tel.faulted:  # a latched stop lasts until the reset: exercise the reset too
            state = controller.reset(state)
