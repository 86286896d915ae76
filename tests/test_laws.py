import math

import numpy as np
import pytest

from fourarm.control import laws
from fourarm.control.spatial import palm_normal, quat_from_axis_angle, quat_mul

rng = np.random.default_rng(0)


def test_ds_impedance_hand_case():
    # control-libraries' dissipative test: d1 = 10, desired (1, 0, 0), at rest -> (10, 0, 0)
    e = laws.damping_direction(np.array([0, 1.0, 0]), np.array([1.0, 0, 0]), 1e-6)
    f = laws.ds_impedance_force(np.array([1.0, 0, 0]), np.zeros(3), e, 10.0, 1.0)
    np.testing.assert_allclose(f, [10.0, 0, 0])
    # moving orthogonally at 0.5 m/s with d2 = 1: -0.5 N along that axis
    f = laws.ds_impedance_force(np.array([1.0, 0, 0]), np.array([0, 0.5, 0]), e, 10.0, 1.0)
    np.testing.assert_allclose(f, [10.0, -0.5, 0])


def test_damping_matrix_spd_with_right_eigenvectors():
    for _ in range(20):
        v = rng.normal(size=3)
        e = laws.damping_direction(np.zeros(3), v, 1e-6)
        D = laws.damping_matrix(e, 150.0, 40.0)
        np.testing.assert_allclose(D, D.T)
        w, V = np.linalg.eigh(D)
        assert (w > 0).all()
        np.testing.assert_allclose(sorted(w), [40.0, 40.0, 150.0])
        np.testing.assert_allclose(D @ e, 150.0 * e)
        ortho = np.cross(e, rng.normal(size=3))
        np.testing.assert_allclose(D @ ortho, 40.0 * ortho, atol=1e-12)
        # the inlined force equals the matrix form
        xd, x = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(laws.ds_impedance_force(xd, x, e, 150, 40), D @ (xd - x))


def test_damping_basis_kept_when_desired_velocity_vanishes():
    prev = np.array([0.0, 0.0, 1.0])
    assert laws.damping_direction(prev, np.array([1e-7, 0, 0]), 1e-6) is prev


def test_power_orthogonal_to_desired_velocity_is_dissipative():
    for _ in range(200):
        xd = rng.normal(size=3)
        e = xd / np.linalg.norm(xd)
        v = rng.normal(size=3)
        v_perp = v - (v @ e) * e
        f = laws.ds_impedance_force(xd, v, e, 150.0, 30.0)
        assert f @ v_perp <= 1e-12


def test_linear_ds_converges_monotonically():
    A = np.array([2.0, 2.0, 2.0])
    target = np.array([0.1, -0.3, 0.5])
    x = np.array([1.0, 1.0, -1.0])
    dist = [np.linalg.norm(x - target)]
    for _ in range(2000):
        x = x + 0.005 * laws.linear_ds(A, target, x)
        dist.append(np.linalg.norm(x - target))
    assert all(b < a for a, b in zip(dist, dist[1:], strict=False))
    assert dist[-1] < 1e-6 * dist[0]


def test_smooth_step_continuous_and_monotone():
    a, b = 10.0, 15.0
    assert laws.smooth_step(a - 1e-9, a, b) == 0.0 and laws.smooth_step(a, a, b) == 0.0
    assert laws.smooth_step(b, a, b) == pytest.approx(1.0) and laws.smooth_step(b + 1e-9, a, b) == 1
    assert laws.smooth_step(12.5, a, b) == pytest.approx(0.5)
    xs = np.linspace(5, 20, 1001)
    ys = [laws.smooth_step(x, a, b) for x in xs]
    assert all(y2 >= y1 for y1, y2 in zip(ys, ys[1:], strict=False))
    assert max(abs(y2 - y1) for y1, y2 in zip(ys, ys[1:], strict=False)) < 0.02


def test_cf_target_forces_reading_7():
    nl, nr = np.array([0, -1.0, 0]), np.array([0, 1.0, 0])
    fl, fr = laws.modulated_target_forces(np.zeros(3), nl, nr, 150, 150, 30, 10, 15)
    assert (fl, fr) == (30.0, 30.0)
    # centre moving along -y (n^L): robot R is pulled away -> robot L's target rises
    fl, fr = laws.modulated_target_forces(np.array([0, -0.15, 0]), nl, nr, 150, 150, 30, 10, 15)
    assert fr == 30.0 and fl == pytest.approx(60.0)
    fl, fr = laws.modulated_target_forces(np.array([0, -0.1167, 0]), nl, nr, 150, 150, 30, 10, 15)
    assert fr == 30.0 and 30.0 < fl < 60.0


def test_alignment_error_closed_form():
    z = np.array([1.0, 0, 0])
    zd = np.array([0, 1.0, 0])
    np.testing.assert_allclose(laws.alignment_error(z, zd), [0, 0, math.pi / 2])
    np.testing.assert_allclose(laws.alignment_error(zd, zd), 0)
    anti = laws.alignment_error(z, -z)
    assert np.linalg.norm(anti) == pytest.approx(math.pi) and abs(anti @ z) < 1e-12


def _integrate_orientation(q, z_od, steps=4000, dt=0.001, inertia=0.05):
    """Rigid body with isotropic inertia driven by eq. 4 (world-frame angular velocity)."""
    k_o, d_o = np.full(3, 15.0), np.full(3, 2.0)
    w = np.zeros(3)
    for _ in range(steps):
        T, _ = laws.orientation_command(q, z_od, np.zeros(3), w, k_o, d_o, 5.0, 0.2)
        w = w + dt * T / inertia
        q = quat_mul(quat_from_axis_angle(w * dt), q)
        q = q / np.linalg.norm(q)
    return q


def test_orientation_law_aligns_palm_normal_from_random_starts():
    for _ in range(6):
        q0 = rng.normal(size=4)
        q0 /= np.linalg.norm(q0)
        z_od = rng.normal(size=3)
        z_od /= np.linalg.norm(z_od)
        q = _integrate_orientation(q0, z_od)
        assert palm_normal(q) @ z_od > math.cos(math.radians(1.0))


def test_platform_law_eq6():
    tau = laws.platform_torque(np.ones(5), np.full(5, 0.1), np.full(5, 0.2),
                               np.array([0, 0, 0, 3.5, 1.0]), np.array([3, 5, .02, .06, .03]))
    np.testing.assert_allclose(tau, 1 - np.array([0, 0, 0, 0.35, 0.1])
                               - 0.2 * np.array([3, 5, .02, .06, .03]))


def test_saturations():
    v = laws.saturate_speed(np.array([3.0, 4.0, 0]), 0.3)
    np.testing.assert_allclose(np.linalg.norm(v), 0.3)
    np.testing.assert_allclose(v / 0.3, [0.6, 0.8, 0])
    assert laws.limit_descent(np.array([0, 0, -1.0]), 0.15, 0.15, 0.005)[2] == 0.0
    assert laws.limit_descent(np.array([0, 0, -1.0]), 0.10, 0.15, 0.005)[2] == 0.0
    # 1 cm above the floor: at most 1 cm of descent in one 5 ms tick (2 m/s), -1 m/s passes
    assert laws.limit_descent(np.array([0, 0, -1.0]), 0.16, 0.15, 0.005)[2] == -1.0
    assert laws.limit_descent(np.array([0, 0, -3.0]), 0.16, 0.15, 0.005)[2] == \
        pytest.approx(-2.0)
    np.testing.assert_allclose(laws.clip_symmetric(np.array([30, -30, 1.0]),
                                                   np.array([25, 25, 5.0])), [25, -25, 1])
