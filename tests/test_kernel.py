"""The compiled tick equals the readable reference on closed-loop observations (all modes)."""

import numpy as np
import pytest

from fourarm.params import load_params
from fourarm.strategies import SharedControl
from tests.conftest import make_obs

FIELDS = ("palm_velocity_desired_m_s", "palm_angvel_desired_rad_s", "force_control_n",
          "torque_control_nm", "platform_torque_reflected", "platform_torque_command")
TEL = ("force_normal_meas_n", "force_normal_des_n", "force_window_mean_n", "attractor_m",
       "palm_normal_desired", "self_rotation_rad_s")


def _compare(sc, observations):
    a = b = sc.initial_state()
    modes = set()
    for o in observations:
        a, ca, ta = sc.step(a, o, 0.005)
        b, cb, tb = sc.step_reference(b, o, 0.005)
        for f in FIELDS:
            np.testing.assert_allclose(getattr(ca, f), getattr(cb, f), rtol=1e-12, atol=1e-12)
        for f in TEL:
            np.testing.assert_allclose(getattr(ta, f), getattr(tb, f), rtol=1e-12, atol=1e-12)
        assert (ta.mode, ta.grasped, ta.fetched, ta.input_valid) == \
            (tb.mode, tb.grasped, tb.fetched, tb.input_valid)
        assert ta.squeeze_rate_m_s == pytest.approx(tb.squeeze_rate_m_s, abs=1e-12)
        modes.add(ta.mode)
    return modes


@pytest.mark.parametrize("strategy", ["U", "U+F", "C", "C+F"])
def test_kernel_equals_reference_on_a_synthetic_sweep(strategy):
    rng = np.random.default_rng(11)
    seq = []
    for k in range(600):
        phase = k // 60
        f = 30.0 if phase in (1, 2, 3, 6) else rng.uniform(0, 3)
        xl, xr = (-0.5, 0.5, 0.2), (-0.5, 0.4, 0.2)
        if phase in (4, 5):  # opened beyond eps_D
            xl, xr = (-0.5, 0.62, 0.2), (-0.5, 0.25, 0.2)
        xi = rng.uniform(-0.05, 0.05, (2, 5))
        v = rng.normal(0, 0.05, (2, 3))
        seq.append(make_obs(t=k * 0.005, f_left=f, f_right=f, x_left=xl, x_right=xr,
                            xi_left=xi[0], xi_right=xi[1], v=v))
    seq[300] = make_obs(f_left=float("nan"))  # a bad sample in the middle
    modes = _compare(SharedControl(load_params(strategy=strategy)), seq)
    if strategy in ("C", "C+F"):
        assert {"individual", "coordinated", "released"} <= modes


@pytest.mark.slow
def test_kernel_equals_reference_in_the_closed_loop():
    from fourarm.bench import _record

    p, obs, _ = _record("C+F", 30.0)
    modes = _compare(SharedControl(p), obs)
    assert {"individual", "coordinated"} <= modes
