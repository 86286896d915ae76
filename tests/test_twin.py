"""Measured physics of the digital twin (issue 3)."""

import mujoco
import numpy as np
import pytest

from fourarm.control.telefunction import pose_map_uncoordinated
from fourarm.errors import SimulationError
from fourarm.operator.scripted import FixedPoseOperator, ScheduleOperator, feet_for_attractors
from fourarm.params import load_params, params_from_dict
from fourarm.sim.kinematics import dh_forward
from fourarm.sim.loop import ClosedLoop
from fourarm.sim.twin import DigitalTwin


def test_forward_kinematics_matches_independent_dh():
    p = load_params()
    tw = DigitalTwin(p, with_object=False)
    d = mujoco.MjData(tw.model)
    rng = np.random.default_rng(7)
    for side_index, side in enumerate(("left", "right")):
        arm = tw.arms[side_index]
        base = np.array(getattr(p.sim, f"base_pose_world_{side}"))
        R_base = np.empty(9)
        mujoco.mju_quat2Mat(R_base, base[3:])
        R_base = R_base.reshape(3, 3)
        lim = tw.model.jnt_range[arm.joint_ids, 1]
        for _ in range(25):
            q = rng.uniform(-lim, lim)
            d.qpos[arm.qadr] = q
            mujoco.mj_kinematics(tw.model, d)
            T = dh_forward(q)
            flange = R_base @ T[:3, 3] + base[:3]
            np.testing.assert_allclose(d.site_xpos[arm.ft_site], flange, atol=1e-6)
            z_mj = d.site_xmat[arm.ft_site].reshape(3, 3)[:, 2]
            np.testing.assert_allclose(z_mj, R_base @ T[:3, 2], atol=1e-9)


def test_palm_jacobian_equals_mujoco_and_finite_differences():
    """The compiled port's Jacobian (joint axes and anchors) equals mj_jacSite, and its
    linear rows equal the finite-difference derivative of the palm position."""
    from fourarm.sim import devices

    p = load_params()
    tw = DigitalTwin(p, with_object=False)
    m, d = tw.model, tw.data
    rng = np.random.default_rng(3)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for i, arm in enumerate(tw.arms):
        lim = m.jnt_range[arm.joint_ids, 1]
        for _ in range(10):
            q = rng.uniform(-0.8 * lim, 0.8 * lim)
            d.qpos[arm.qadr] = q
            mujoco.mj_forward(m, d)
            devices.palm_jacobian(tw.arrays, i)
            J = tw.device.jacobian[i]
            mujoco.mj_jacSite(m, d, jp, jr, arm.palm_site)
            np.testing.assert_allclose(J[:3], jp[:, arm.dadr], atol=1e-12)
            np.testing.assert_allclose(J[3:], jr[:, arm.dadr], atol=1e-12)
            x0 = d.site_xpos[arm.palm_site].copy()
            for c in range(7):
                d.qpos[arm.qadr[c]] = q[c] + 1e-7
                mujoco.mj_kinematics(m, d)
                fd = (d.site_xpos[arm.palm_site] - x0) / 1e-7
                d.qpos[arm.qadr[c]] = q[c]
                np.testing.assert_allclose(J[:3, c], fd, atol=1e-6)


def test_control_period_must_be_whole_physics_steps():
    p = params_from_dict({})
    p = p.__class__(**{**p.__dict__, "sim": p.sim.__class__(**{**p.sim.__dict__,
                                                              "physics_dt_s": 0.0015})})
    with pytest.raises(SimulationError, match="whole number"):
        DigitalTwin(p)


WALL = ('<body name="wall" pos="-0.5 0.45 0.2"><geom type="box" size="0.1 0.05 0.1" '
        'contype="1" conaffinity="0" rgba=".5 .5 .5 1"/></body>')


def test_uf_force_term_presses_30n_on_a_rigid_surface():
    """Eq. 10 end to end: press to trigger eq. 12, then attractors on the surface: F = F_T."""
    p = load_params(strategy="U+F")
    surface = np.array(((-0.5, 0.5, 0.2), (-0.5, 0.4, 0.2)))
    press = feet_for_attractors(p, surface + ((0, -0.03, 0), (0, 0.03, 0)))
    rest = feet_for_attractors(p, surface)
    op = ScheduleOperator(lambda t: press if t < 1.0 else rest)
    loop = ClosedLoop(p, op, max_time_s=4.0, with_object=False, extra_bodies=WALL,
                      initial_palms=surface + ((0, 0.02, 0), (0, -0.02, 0)))
    loop.run()
    log = loop.log.as_dict()
    tail = log["t_s"] > 3.0
    assert log["grasped"][tail].all()
    for side in ("left", "right"):
        f = log[f"force_meas_{side}_n"][tail]
        assert f.mean() == pytest.approx(30.0, rel=0.05)
        assert log[f"force_des_{side}_n"][tail].min() == 30.0
    # reading 6: F_R,m points against the palm normal while pressing
    tel = loop.telemetry
    assert tel.force_normal_meas_n.min() > 25


def test_object_on_the_scale_reads_its_mass():
    p = load_params()
    loop = ClosedLoop(p, FixedPoseOperator(feet_for_attractors(p, np.array(
        ((-0.5, 0.55, 0.2), (-0.5, 0.35, 0.2))))), max_time_s=1.5)
    sx, sy = p.sim.scale_xy_m
    loop.twin.place_object(np.array((sx, sy, p.sim.table_height_m + 0.02 + 0.05 + 0.001)))
    loop.twin.forward()
    loop.run()
    assert loop.twin.scale_reading_kg() == pytest.approx(0.525, rel=0.01)
    assert loop.twin.scale_raw_kg() == pytest.approx(0.525, rel=0.01)


def _squeeze(force_n: float, seconds: float):
    p = load_params(strategy="U")
    c = np.array((-0.5, 0.45, 0.3))
    h = p.sim.object_half_size_m[1]
    faces = np.array((c + (0, h, 0), c - (0, h, 0)))
    inside = force_n / (p.arm.damping_task_n_s_per_m * p.arm.attractor_gain_per_s[1])
    xi = feet_for_attractors(p, faces + ((0, -inside, 0), (0, inside, 0)))
    loop = ClosedLoop(p, FixedPoseOperator(xi, compensate=True), max_time_s=seconds,
                      initial_palms=faces)
    loop.twin.place_object(c)
    loop.twin.forward()
    loop.run()
    return loop.log.as_dict()


@pytest.mark.slow
def test_firm_grasp_holds_the_object_for_10_s():
    log = _squeeze(30.0, 10.0)
    z = log["object_z"]
    # held: the palms' compliance lets it sag ~1 cm (2.6 N on 300 N/m), then it stays
    assert z.min() > 0.3 - 0.02
    assert abs(z[-1] - z[log['t_s'] > 2.0][0]) < 0.003
    late = log["t_s"] > 2.0
    for side in ("left", "right"):
        assert log[f"force_meas_{side}_n"][late].mean() == pytest.approx(30.0, rel=0.1)


def test_weak_grasp_lets_the_object_slip_and_fall():
    log = _squeeze(2.0, 2.0)
    assert log["object_z"][-1] < 0.3 - 0.08  # fell towards the table (centre at 0.15)


def test_fixed_foot_pose_drives_palm_to_eq8_attractor():
    p = load_params(strategy="U")
    # (a left palm at x = -0.37 m would bring its elbow within 2 deg of its limit: a safe stop)
    xi = np.array(((-0.02, 0.01, 0.12, 0, 0), (0.025, -0.02, -0.05, 0, 0)))
    loop = ClosedLoop(p, FixedPoseOperator(xi), max_time_s=5.0, with_object=False)
    loop.run()
    tel = loop.telemetry
    palms = loop.percept().palm_position_m
    # eq. 8 by hand: x_d = Upsilon_p^U xi + x_o (roll and yaw zero: no dead-zone term)
    Y = pose_map_uncoordinated(p.mapping)
    felt = loop.percept().xi
    expected = np.array([Y[:3] @ felt[i] + np.array(p.arm.attractor_offset_m) for i in (0, 1)])
    np.testing.assert_allclose(tel.attractor_m, expected)
    assert np.linalg.norm(palms - expected, axis=1).max() < 0.01
    # and the platforms really hold the commanded pose (within 1 mm / 0.01 rad)
    assert np.abs(loop.percept().xi - xi).max() < 0.01


def test_same_seed_same_trial_bit_for_bit():
    from fourarm.operator.scripted import ScriptedOperator

    def once():
        p = load_params(strategy="C+F")
        loop = ClosedLoop(p, ScriptedOperator(p), seed=3, max_time_s=1.5)
        loop.run()
        return loop.log.data[: loop.log.n].copy()

    a, b = once(), once()
    assert np.array_equal(a, b)


def test_ft_sensor_bias_is_removed_and_the_filter_smooths_noise():
    import dataclasses

    base = load_params(strategy="U")
    sim = dataclasses.replace(base.sim, ft_bias_n=(3.0, -2.0, 5.0), ft_noise_std_n=1.0)
    p = dataclasses.replace(base, sim=sim)
    xi = feet_for_attractors(p, np.array(((-0.5, 0.55, 0.2), (-0.5, 0.35, 0.2))))
    loop = ClosedLoop(p, FixedPoseOperator(xi), max_time_s=2.0, with_object=False)
    loop.run()
    log = loop.log.as_dict()
    f = log["force_meas_left_n"][log["t_s"] > 0.5]
    assert abs(f.mean()) < 0.3  # a 5.8 N bias, removed at start
    assert f.std() < 0.4  # 1 N white noise through F_f = 0.9 F_f + 0.1 F (~0.23 N)
