import math

import numpy as np
import pytest

from fourarm.control.telefunction import (
    fetch_map,
    force_map_coordinated,
    force_map_uncoordinated,
    pose_map_coordinated,
    pose_map_uncoordinated,
)
from fourarm.params import Params

m = Params().mapping


def test_uncoordinated_pose_map_edges_reach_robot_ranges():
    Y = pose_map_uncoordinated(m)
    assert Y.shape == (4, 5)
    edge_y = np.array([0, m.foot_range_y_m / 2, 0, 0, 0])
    edge_x = np.array([m.foot_range_x_m / 2, 0, 0, 0, 0])
    edge_p = np.array([0, 0, math.radians(m.foot_range_pitch_deg) / 2, 0, 0])
    edge_r = np.array([0, 0, 0, math.radians(m.foot_range_roll_deg) / 2, 0])
    np.testing.assert_allclose(Y @ edge_y, [0.4, 0, 0, 0])  # R_x
    np.testing.assert_allclose(Y @ edge_x, [0, -0.4, 0, 0])  # -R_y: foot right -> palm right
    np.testing.assert_allclose(Y @ edge_p, [0, 0, 0.3, 0])  # R_z
    np.testing.assert_allclose(Y @ edge_r, [0, 0, 0, 1.5])  # R_omega


def test_coordinated_pose_map_orders_outputs_as_eq_21():
    Y = pose_map_coordinated(m)
    yaw_edge = np.array([0, 0, 0, 0, math.radians(m.foot_range_yaw_deg) / 2])
    roll_edge = np.array([0, 0, 0, math.radians(m.foot_range_roll_deg) / 2, 0])
    np.testing.assert_allclose(Y @ yaw_edge, [0, 0, 0, 0.3, 0])  # yaw -> xdot_h (R_xdot)
    np.testing.assert_allclose(Y @ roll_edge, [0, 0, 0, 0, 1.5])  # roll -> omega_h
    np.testing.assert_allclose(Y[:3], pose_map_uncoordinated(m)[:3])


def test_force_maps_shapes_and_signs():
    F = force_map_uncoordinated(m, 0.7)
    assert F.shape == (5, 3)
    np.testing.assert_allclose(F @ [1, 2, 3], 0.7 * np.array([-2, 1, 0.6, 0, 0]))
    Fc = force_map_coordinated(m, 1.0, "right")
    assert Fc.shape == (5, 3)
    # right palm pressing +y with 30 N feels F_m = -30 y: yaw pushed back (opening)
    t = Fc @ [0, -30.0, 0]
    assert t[4] < 0 and np.count_nonzero(t) == 1
    Fl = force_map_coordinated(m, 1.0, "left")
    assert (Fl @ [0, 30.0, 0])[4] < 0  # same feel with the left foot dominant
    Om = fetch_map(m)
    np.testing.assert_allclose(Om, 200 * force_map_uncoordinated(m, 1.0))


def test_reflected_force_opposes_the_foot_that_caused_it():
    """Pushing the right foot to the left (-x) moves the right palm to +y (into the object);
    the object's reaction on the right palm (-y) must push that foot back to +x."""
    Yp = pose_map_uncoordinated(m)
    dx_palm = Yp @ np.array([-0.01, 0, 0, 0, 0])
    assert dx_palm[1] > 0
    tau = force_map_uncoordinated(m, 1.0) @ np.array([0, -10.0, 0])
    assert tau[0] > 0


def test_mirrored_rolls_rotate_both_palms_the_same_way():
    Y = pose_map_uncoordinated(m)
    z_l, z_r = np.array([0, -1.0, 0]), np.array([0, 1.0, 0])
    phi = math.radians(15)
    w_l = (Y @ [0, 0, 0, -phi, 0])[3] * z_l
    w_r = (Y @ [0, 0, 0, phi, 0])[3] * z_r
    np.testing.assert_allclose(w_l, w_r)
    assert np.linalg.norm(w_l) > 0


def test_dead_zones_keep_the_full_range_unless_rescaled():
    """Printed gains with the lab code's dead zones: the half range maps short of R
    (omega_h 4.297 x (20 - 5) deg, xdot_h 0.859 x (20 - 7) deg); with
    mapping.deadzone_rescale the half range maps exactly onto R_omega and R_xdot."""
    import dataclasses

    from fourarm.strategies.individual import map_pose

    rad = math.radians
    half_roll = np.array([0, 0, 0, rad(m.foot_range_roll_deg) / 2, 0])
    half_yaw = np.array([0, 0, 0, 0, rad(m.foot_range_yaw_deg) / 2])
    dz_r, dz_y = rad(m.roll_deadzone_deg), rad(m.yaw_deadzone_deg)
    for rescale, omega, squeeze in (
            (False, 2 * 1.5 / rad(40) * rad(20 - 5), 2 * 0.3 / rad(40) * rad(20 - 7)),
            (True, 1.5, 0.3)):
        mm = dataclasses.replace(m, deadzone_rescale=rescale)
        Yu, Yc = pose_map_uncoordinated(mm), pose_map_coordinated(mm)
        assert map_pose(Yu, half_roll, dz_r, dz_y, 3) == pytest.approx(omega)
        assert map_pose(Yc, half_roll, dz_r, dz_y, 4) == pytest.approx(omega)
        assert map_pose(Yc, half_yaw, dz_r, dz_y, 3) == pytest.approx(squeeze)
    assert 2 * 1.5 / rad(40) * rad(20.5 - 5) == pytest.approx(1.162, abs=1e-3)  # roll limit
