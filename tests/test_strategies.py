import dataclasses
import math

import numpy as np
import pytest

from fourarm.control.telefunction import pose_map_uncoordinated
from fourarm.errors import ConfigError
from fourarm.params import Params, load_params
from fourarm.strategies import SharedControl
from tests.conftest import make_obs

DT = 0.005


def run(sc, obs_seq, state=None):
    state = state or sc.initial_state()
    out = []
    for obs in obs_seq:
        state, cmd, tel = sc.step(state, obs, DT)
        out.append((cmd, tel))
    return state, out


def feet_for(x_left, x_right, p=None):
    """Platform poses whose eq. 8 attractors are the given palm positions."""
    p = p or Params()
    Y = pose_map_uncoordinated(p.mapping)
    xo = np.array(p.arm.attractor_offset_m)
    feet = []
    for x in (x_left, x_right):
        d = np.asarray(x) - xo
        feet.append(np.array([d[1] / Y[1, 0], d[0] / Y[0, 1], d[2] / Y[2, 2], 0, 0]))
    return feet


def test_window_not_full_then_grasped():
    sc = SharedControl(load_params(strategy="U+F"))
    _, out = run(sc, [make_obs(t=k * DT, f_left=30, f_right=30) for k in range(10)])
    assert [tel.grasped for _, tel in out] == [False] * 9 + [True]
    np.testing.assert_allclose(out[-1][1].force_window_mean_n, [30, 30])


def test_exactly_threshold_is_grasped_and_one_arm_is_not():
    sc = SharedControl(load_params(strategy="U"))
    _, out = run(sc, [make_obs(f_left=5.0, f_right=5.0)] * 10)
    assert out[-1][1].grasped
    _, out = run(sc, [make_obs(f_left=4.999, f_right=5.0)] * 10)
    assert not out[-1][1].grasped
    _, out = run(sc, [make_obs(f_left=40.0, f_right=0.0)] * 30)
    assert not any(tel.grasped for _, tel in out)


def test_grasp_lost_for_one_tick_is_filtered():
    sc = SharedControl(load_params(strategy="C"))
    seq = [make_obs(f_left=30, f_right=30)] * 12 + [make_obs(f_left=0, f_right=0)] + \
          [make_obs(f_left=30, f_right=30)] * 3
    _, out = run(sc, seq)
    assert all(tel.grasped for _, tel in out[9:])
    assert all(tel.mode == "coordinated" for _, tel in out[9:])


def test_uf_blocked_robot_pushes_exactly_target_and_renders_error():
    p = load_params(strategy="U+F")
    sc = SharedControl(p)
    xl, xr = (-0.5, 0.5, 0.2), (-0.5, 0.4, 0.2)
    fl, fr = feet_for(xl, xr, p)
    _, out = run(sc, [make_obs(f_left=30, f_right=30, xi_left=fl, xi_right=fr)] * 10)
    cmd, tel = out[-1]
    np.testing.assert_allclose(tel.force_normal_des_n, [30, 30])
    np.testing.assert_allclose(cmd.force_control_n[0], [0, -30, 0], atol=1e-9)  # F_T z_o^L
    np.testing.assert_allclose(cmd.force_control_n[1], [0, 30, 0], atol=1e-9)
    np.testing.assert_allclose(cmd.platform_torque_reflected, 0, atol=1e-9)  # F_m + F_d z_o = 0
    # pressing 10 N harder than the target: the error pushes the feet apart (left foot to -x)
    _, out = run(sc, [make_obs(f_left=40, f_right=40, xi_left=fl, xi_right=fr)] * 10)
    tau = out[-1][0].platform_torque_reflected
    assert tau[0, 0] == pytest.approx(-0.7 * 10) and tau[1, 0] == pytest.approx(0.7 * 10)


def test_u_renders_the_measured_force():
    sc = SharedControl(load_params(strategy="U"))
    _, out = run(sc, [make_obs(f_left=12, f_right=12)] * 10)
    tau = out[-1][0].platform_torque_reflected
    assert tau[0, 0] == pytest.approx(-12) and tau[1, 0] == pytest.approx(12)
    assert out[-1][1].force_normal_des_n.tolist() == [0, 0]


def _grasp_then(sc, tail, x_left=(-0.5, 0.5, 0.2), x_right=(-0.5, 0.4, 0.2)):
    seq = [make_obs(f_left=30, f_right=30, x_left=x_left, x_right=x_right)] * 10 + tail
    return run(sc, seq)


@pytest.mark.parametrize("strategy", ["C", "C+F"])
def test_release_without_exceeding_eps_d_stays_coordinated(strategy):
    sc = SharedControl(load_params(strategy=strategy))
    open_ = [make_obs(f_left=0, f_right=0, x_left=(-0.5, 0.55, 0.2), x_right=(-0.5, 0.3, 0.2))]
    state, out = _grasp_then(sc, open_ * 15)
    modes = [tel.mode for _, tel in out]
    assert modes[9] == "coordinated"
    assert modes[-1] == "released" and out[-1][1].coordinated
    assert out[-1][1].release_distance_m == pytest.approx(0.1 + 0.2)
    np.testing.assert_allclose(state.distance_latched_m, [0, -0.1, 0])


@pytest.mark.parametrize("strategy", ["C", "C+F"])
def test_release_beyond_eps_d_stops_and_fetches(strategy):
    sc = SharedControl(load_params(strategy=strategy))
    xl, xr = (-0.5, 0.6, 0.2), (-0.5, 0.25, 0.2)  # 0.35 m apart > 0.3
    far = [make_obs(f_left=0, f_right=0, x_left=xl, x_right=xr)]
    state, out = _grasp_then(sc, far * 15)
    cmd, tel = out[-1]
    assert tel.mode == "fetching" and not tel.coordinated
    np.testing.assert_allclose(cmd.palm_velocity_desired_m_s, 0)
    assert np.abs(cmd.platform_torque_reflected).max() > 0  # haptic cue of eq. 23
    # only the left foot fetches its robot: still fetching, left arm follows its foot again
    fl, fr = feet_for(xl, (-0.5, 0.45, 0.2))
    state, out = run(sc, [make_obs(x_left=xl, x_right=xr, xi_left=fl, xi_right=fr)] * 5, state)
    assert out[-1][1].mode == "fetching" and out[-1][1].fetched == (True, False)
    np.testing.assert_allclose(out[-1][0].palm_velocity_desired_m_s[1], 0)
    np.testing.assert_allclose(out[-1][0].platform_torque_reflected[0, :], 0)
    # then the right foot too: individual control again
    fl, fr = feet_for(xl, xr)
    state, out = run(sc, [make_obs(x_left=xl, x_right=xr, xi_left=fl, xi_right=fr)], state)
    assert out[-1][1].mode == "individual"


def test_fetch_cue_points_the_foot_towards_its_robot():
    p = load_params(strategy="C")
    sc = SharedControl(p)
    xl, xr = (-0.5, 0.6, 0.2), (-0.5, 0.25, 0.3)
    state, _ = _grasp_then(sc, [make_obs(x_left=xl, x_right=xr)] * 15)
    # right foot's attractor 10 cm short of the palm in x and 10 cm below it
    fl, fr = feet_for(xl, (-0.6, 0.25, 0.2))
    _, out = run(sc, [make_obs(x_left=xl, x_right=xr, xi_left=fl, xi_right=fr)], state)
    tau = out[-1][0].platform_torque_reflected[1]
    assert tau[1] == pytest.approx(15.0)  # 200 N/m * 0.1 m = 20 N, bounded at 15 N: foot +y
    assert tau[2] == pytest.approx(200 * 0.2 * 0.1)  # toes up: raise the attractor
    assert tau[0] == pytest.approx(0.0)


def test_switch_to_coordination_moves_no_palm():
    """Ideal velocity tracking through the switch (C, feet still): palms move < 3 mm."""
    p = load_params(strategy="C")
    sc = SharedControl(p)
    x = np.array(((-0.5, 0.5, 0.2), (-0.5, 0.4, 0.2)))
    fl, fr = feet_for(x[0] - (0, 0.02, 0), x[1] + (0, 0.02, 0))  # attractors 2 cm inside
    state = sc.initial_state()
    x0, k_switch = None, None
    for k in range(300):
        obs = make_obs(t=k * DT, f_left=30, f_right=30, x_left=x[0], x_right=x[1],
                       xi_left=fl, xi_right=fr)
        state, cmd, tel = sc.step(state, obs, DT)
        if tel.mode == "coordinated" and x0 is None:
            x0, k_switch = x.copy(), k
        if x0 is not None:  # blocked along the grasp axis by the object, free otherwise
            v = cmd.palm_velocity_desired_m_s.copy()
            v[:, 1] = 0.0
            x = x + DT * v
    assert k_switch == 9  # the 10th tick fills eq. 12's window
    assert np.abs(x - x0).max() < 0.003


def test_cf_targets_nominal_at_rest_and_raise_one_when_moving():
    p = load_params(strategy="C+F")
    sc = SharedControl(p)
    xl, xr = (-0.5, 0.5, 0.2), (-0.5, 0.4, 0.2)
    fl, fr = feet_for(xl, xr)
    state, out = run(sc, [make_obs(f_left=30, f_right=30, xi_left=fl, xi_right=fr)] * 12)
    np.testing.assert_allclose(out[-1][1].force_normal_des_n, [30, 30])
    # dominant (right) foot moves right (+x on the platform): centre moves along -y = n^L
    fr2 = fr + np.array([0.05, 0, 0, 0, 0])
    _, out = run(sc, [make_obs(f_left=30, f_right=30, xi_left=fl, xi_right=fr2)], state)
    f = out[-1][1].force_normal_des_n
    assert f[1] == pytest.approx(30) and f[0] > 45


def test_c_squeezes_with_yaw_and_renders_on_yaw_only():
    sc = SharedControl(load_params(strategy="C"))
    yaw = math.radians(17)
    state, _ = _grasp_then(sc, [])
    _, out = run(sc, [make_obs(f_left=30, f_right=30, xi_right=[0, 0, 0, 0, yaw])], state)
    cmd, tel = out[-1]
    assert tel.squeeze_rate_m_s == pytest.approx(0.3 * 10 / 20)
    tau = cmd.platform_torque_reflected
    assert np.count_nonzero(tau[0]) == 0 and np.count_nonzero(tau[1][:4]) == 0
    assert tau[1][4] == pytest.approx(-5.0)  # -0.2 * 30 = -6 N·m, clipped at 5 N·m
    # eq. 24: the squeeze velocity is along each inward normal
    assert cmd.palm_velocity_desired_m_s[0][1] < 0 < cmd.palm_velocity_desired_m_s[1][1]


@pytest.mark.parametrize("strategy", ["U", "U+F", "C", "C+F"])
def test_bad_input_holds_then_recovers(strategy):
    sc = SharedControl(load_params(strategy=strategy))
    state, _ = run(sc, [make_obs(f_left=30, f_right=30)] * 12)
    bad = make_obs(f_left=float("nan"), f_right=30)
    state2, cmd, tel = sc.step(state, bad, DT)
    assert not tel.input_valid and "palm_force_n" in tel.hold_reason
    for a in (cmd.palm_velocity_desired_m_s, cmd.platform_torque_reflected):
        np.testing.assert_array_equal(a, 0)
    for a in (cmd.force_control_n, cmd.torque_control_nm, cmd.platform_torque_command):
        assert np.isfinite(a).all()
    v = np.full((2, 3), np.inf)
    _, cmd, tel = sc.step(state, make_obs(v=v), DT)
    assert np.isfinite(cmd.force_control_n).all() and not tel.input_valid
    stale = make_obs(t=1.0, sample_t=np.array([1.0, 1.0, 0.5, 1.0]))
    _, _, tel = sc.step(state, stale, DT)
    assert tel.hold_reason == "stale sample"
    _, cmd, tel = sc.step(state2, make_obs(f_left=30, f_right=30), DT)
    assert tel.input_valid and tel.grasped


def test_step_leaves_its_input_state_alone_and_replays_from_it():
    """The state is explicit: ``step`` never changes the state it was given, so stepping
    again from a saved state gives the same continuation (a mutated input would fail)."""
    rng = np.random.default_rng(3)
    seq = [make_obs(t=k * DT, f_left=rng.uniform(0, 40), f_right=rng.uniform(0, 40),
                    xi_right=rng.uniform(-0.05, 0.05, 5)) for k in range(60)]
    sc = SharedControl(load_params(strategy="C+F"))
    mid, _ = run(sc, seq[:30])
    saved = mid.copy()
    end_a, out_a = run(sc, seq[30:], mid)
    for a, b in zip(mid, saved, strict=True):
        np.testing.assert_array_equal(a, b)
    end_b, out_b = run(sc, seq[30:], mid)
    assert {t.mode for _, t in out_a} >= {"coordinated"}
    for (ca, ta), (cb, tb) in zip(out_a, out_b, strict=True):
        np.testing.assert_array_equal(ca.force_control_n, cb.force_control_n)
        assert ta.mode == tb.mode


def test_orientation_pd_closed_form():
    """Eq. 4 with Appendix B by hand: the left palm turned by theta about the world x axis
    from its desired normal (0, -1, 0). Then zeta~ = -theta x (the rotation back), the
    quaternion construction gives omega_d,zeta = k_omega sin(|zeta| / 2) zeta / |zeta|
    exactly, and at rest T_c = K_o zeta~ + D_o omega_d."""
    p = load_params(strategy="U")
    sc = SharedControl(p)
    theta = 0.2
    q_tilt = np.array((math.cos(theta / 2), math.sin(theta / 2), 0.0, 0.0))
    s_half = math.sqrt(0.5)
    q_left = np.array((s_half * q_tilt[0] - s_half * q_tilt[1],
                       s_half * q_tilt[1] + s_half * q_tilt[0], 0.0, 0.0))  # q_tilt * Q_LEFT
    o = make_obs()
    obs = dataclasses.replace(o, palm_quat_wxyz=np.array((q_left, o.palm_quat_wxyz[1])))
    _, cmd, _ = sc.step(sc.initial_state(), obs, DT)
    a = p.arm
    zeta = np.array((-theta, 0.0, 0.0))
    omega_d = a.orientation_gain_k_omega_per_s * math.sin(theta / 2) * np.array((-1.0, 0, 0))
    np.testing.assert_allclose(cmd.palm_angvel_desired_rad_s[0], omega_d, atol=1e-12)
    want = np.array(a.orientation_stiffness_nm_per_rad) * zeta + \
        np.array(a.orientation_damping_nm_s_per_rad) * omega_d
    np.testing.assert_allclose(cmd.torque_control_nm[0], want, atol=1e-12)
    np.testing.assert_allclose(cmd.torque_control_nm[1], 0.0, atol=1e-12)  # right: aligned


def _grasp_in_c(sc, p, xl, xr):
    """Ten ticks pressing 30 N with the feet on the palms: the grasp (eq. 12) and the switch
    to coordination. Returns the state and the feet (left, right)."""
    feet = feet_for(xl, xr, p)
    state, out = run(sc, [make_obs(f_left=30, f_right=30, x_left=xl, x_right=xr,
                                   xi_left=feet[0], xi_right=feet[1])] * 10)
    assert out[-1][1].mode == "coordinated"
    return state, feet


def test_coordinated_dynamics_closed_form():
    """Eqs. 14-19, 21, 24 by hand for C right after the grasp, the dominant (right) foot
    moved by dy on the platform (foot y -> robot x): x_d^C moves by Upsilon[0, 1] dy along
    x, so xdot_d^C = A_C (Upsilon[0, 1] dy, 0, 0); the distance is held at x_0^D, so both
    palms get xdot_d^C (no squeeze, no target force in C)."""
    p = load_params(strategy="C")
    sc = SharedControl(p)
    xl, xr = (-0.5, 0.5, 0.2), (-0.5, 0.4, 0.2)
    state, (fl, fr) = _grasp_in_c(sc, p, xl, xr)
    np.testing.assert_allclose(state.distance_latched_m, (0.0, -0.1, 0.0))  # P x^D, eq. 19
    dy = 0.02
    moved = fr + np.array((0.0, dy, 0.0, 0.0, 0.0))
    _, cmd, tel = sc.step(state, make_obs(f_left=30, f_right=30, x_left=xl, x_right=xr,
                                          xi_left=fl, xi_right=moved), DT)
    Y = pose_map_uncoordinated(p.mapping)
    v_c = np.array(p.coordination.center_gain_per_s) * np.array((Y[0, 1] * dy, 0.0, 0.0))
    np.testing.assert_allclose(cmd.palm_velocity_desired_m_s, [v_c, v_c], atol=1e-12)
    np.testing.assert_allclose(tel.palm_normal_desired, [(0, -1, 0), (0, 1, 0)])  # eq. 18
    np.testing.assert_allclose(tel.force_normal_des_n, 0.0)


@pytest.mark.parametrize("latch, expected", [("projected", (0.0, -0.1, 0.0)),
                                             ("measured", (0.01, -0.1, -0.015))])
def test_eq19_distance_latched_at_the_grasp_projected_or_as_measured(latch, expected):
    """x_0^D = P x^D (lab code, default) or x^D as measured (coordination.distance_latch),
    with the palms offset across the grasp axis (x^D = x^R - x^L)."""
    p = load_params(strategy="C")
    p = dataclasses.replace(p, coordination=dataclasses.replace(p.coordination,
                                                                distance_latch=latch))
    state, _ = _grasp_in_c(SharedControl(p), p, (-0.5, 0.5, 0.215), (-0.49, 0.4, 0.2))
    np.testing.assert_allclose(state.distance_latched_m, expected, atol=1e-12)


def test_uf_speed_clip_after_the_force_term_scales_the_assisted_force():
    """Lab code order (docs/readings.md, speed clip): the per-arm speed clip acts on the sum
    of the attractor term (eq. 7) and the force term (eq. 10, F_T / d1 along the normal). An
    attractor term of 0.5 m/s at right angles to the normal scales the whole command by
    0.3 / |(0.5, 0.2)|, so the assisted force (d1 times the normal speed, palm at rest, d1 = d2)
    drops from F_T to 0.557 F_T."""
    p = load_params(strategy="U+F")
    sc = SharedControl(p)
    xl, xr = np.array((-0.5, 0.5, 0.2)), np.array((-0.5, 0.4, 0.2))
    d1, f_t = p.arm.damping_task_n_s_per_m, p.grasp.target_force_uncoordinated_n
    normal_force = []
    for ahead in (0.0, 0.5 / p.arm.attractor_gain_per_s[0]):  # 0 or 0.5 m/s along +x
        fl, fr = feet_for(xl + (ahead, 0, 0), xr + (ahead, 0, 0), p)
        _, out = run(sc, [make_obs(f_left=30, f_right=30, x_left=xl, x_right=xr,
                                   xi_left=fl, xi_right=fr)] * 12)
        cmd = out[-1][0]
        normal_force.append(cmd.force_control_n[1] @ np.array((0.0, 1.0, 0.0)))
    assert normal_force[0] == pytest.approx(f_t)
    v_normal = f_t / d1
    assert normal_force[1] == pytest.approx(f_t * 0.3 / math.hypot(0.5, v_normal))
    assert normal_force[1] / f_t == pytest.approx(0.557, abs=1e-3)


def test_a_fifth_strategy_is_one_registered_module_and_runs_in_the_compiled_loop():
    """A toy variant, U with the attractor gain A doubled, registered by name: its trial
    runs through the same compiled loop and its palm converges twice as fast."""
    from fourarm.operator.scripted import FixedPoseOperator
    from fourarm.sim.loop import ClosedLoop
    from fourarm.strategies import registry

    registry.register("U-toy", base="U", doc="U with A doubled", adapt=lambda k: k._replace(
        attractor_gain_per_s=2.0 * k.attractor_gain_per_s))
    assert "U-toy" in registry.names()
    p = load_params(strategy="U")
    from fourarm.params.geometry import rest_palm_positions

    p = load_params(strategy="U")
    rest = rest_palm_positions(p)
    xi = np.array(feet_for(rest[0] + (0, 0.03, 0), rest[1], p))  # left attractor 3 cm out
    gain = {}
    for name in ("U", "U-toy"):
        loop = ClosedLoop(p, FixedPoseOperator(xi), max_time_s=1.0, with_object=False,
                          variant=name)
        loop.run()
        log = loop.log.as_dict()
        err = log["xd_left_y"] - log["x_left_y"]
        v = log["vd_left_y"]
        free = (np.abs(err) > 0.005) & (np.linalg.norm(
            [log[f"vd_left_{a}"] for a in "xyz"], axis=0) < 0.29)  # below the speed limit
        assert free.sum() > 20
        gain[name] = v[free] / err[free]  # eq. 7: xdot_d = A (x_d - x), every such tick
    a = p.arm.attractor_gain_per_s[1]
    np.testing.assert_allclose(gain["U"], a, rtol=1e-9)
    np.testing.assert_allclose(gain["U-toy"], 2 * a, rtol=1e-9)
    with pytest.raises(ConfigError, match="builds on"):
        SharedControl(load_params(strategy="C"), "U-toy")


def test_speed_and_height_limits_hold_whatever_the_input():
    sc = SharedControl(load_params(strategy="U"))
    far = make_obs(xi_left=[0.09, -0.09, -0.45, 0, 0], xi_right=[-0.09, 0.09, -0.45, 0, 0],
                   x_left=(-0.5, 0.5, 0.15), x_right=(-0.5, 0.4, 0.15))
    _, cmd, tel = sc.step(sc.initial_state(), far, DT)
    v = cmd.palm_velocity_desired_m_s
    assert np.linalg.norm(v, axis=1).max() <= 0.3 + 1e-12
    assert (v[:, 2] >= 0).all() and (tel.attractor_m[:, 2] >= 0.15).all()
    assert (np.abs(cmd.platform_torque_command) <= np.array([30, 23.5, 7, 7, 7])).all()


def test_pure_layers_do_not_import_the_simulator():
    import subprocess
    import sys

    code = ("import sys, fourarm.control.laws, fourarm.strategies, fourarm.task.monitor, "
            "fourarm.task.metrics, fourarm.operator.participant, fourarm.params; "
            "print('mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"
