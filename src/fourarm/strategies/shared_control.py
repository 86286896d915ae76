"""The four shared-control strategies U, U+F, C, C+F (§2.4-2.7, Figure 4).

One class serves all four: two flags, force assistance (U+F, C+F) and coordination assistance
(C, C+F), as in the authors' code. A :class:`SharedControl` holds only constants (parameters and
the matrices built from them); every tick is ``step(state, observation, dt_s)`` ->
``(new_state, command, telemetry)`` with the state passed in and out explicitly, so the same
inputs give the same outputs bit for bit, on the digital twin or on hardware.

Mode machine (Figure 4; U and U+F stay ``individual``)::

    individual --grasped--> coordinated --not grasped--> released --||x^D|| > eps_D--> fetching
                                 ^                          |                            |
                                 +-------grasped------------+     every foot within eps_x |
    individual <-------------------------------------------------------------------------+
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.control import laws
from fourarm.control.spatial import deadzone, dot3, norm3, palm_normal
from fourarm.control.telefunction import (
    fetch_map,
    force_map_coordinated,
    force_map_uncoordinated,
    pose_map_coordinated,
    pose_map_uncoordinated,
)
from fourarm.params.model import Params
from fourarm.strategies import kernel as _kernel
from fourarm.strategies.grasp import is_grasped, normal_forces, update_window
from fourarm.strategies.types import (
    LEFT,
    RIGHT,
    Command,
    Observation,
    StrategyState,
    Telemetry,
)

_OBS_FIELDS = ("palm_position_m", "palm_velocity_m_s", "palm_quat_wxyz", "palm_angvel_rad_s",
               "palm_force_n", "xi", "xi_dot")


class SharedControl:
    """Constants of one strategy; ``step`` is a pure function of (state, observation, dt)."""

    def __init__(self, params: Params):
        self.params = p = params
        self.force_assistance = p.force_assistance
        self.coordination = p.coordination_assistance
        m, a, g, c = p.mapping, p.arm, p.grasp, p.coordination
        self.Yp_u = pose_map_uncoordinated(m)
        self.Yp_c = pose_map_coordinated(m)
        self.YF_u = force_map_uncoordinated(m, p.feedback_alpha_individual())
        self.YF_c = force_map_coordinated(m, p.feedback_alpha_coordinated(), c.dominant_foot)
        self.Omega = fetch_map(m)
        self.j = RIGHT if c.dominant_foot == "right" else LEFT
        self.A = np.array(a.attractor_gain_per_s)
        self.A_c = np.array(c.center_gain_per_s)
        self.A_d = np.array(c.distance_gain_per_s)
        self.P = np.array(c.distance_projection)
        self.x_o = np.array(a.attractor_offset_m)
        self.z_od = np.array((a.palm_normal_desired_left, a.palm_normal_desired_right))
        self.k_o = np.array(a.orientation_stiffness_nm_per_rad)
        self.d_o = np.array(a.orientation_damping_nm_s_per_rad)
        self.d1 = a.damping_task_n_s_per_m
        self.d2 = a.damping_orthogonal_n_s_per_m
        self.k_m = np.array(p.platform.stiffness_si())
        self.d_m = np.array(p.platform.damping_si())
        self.haptic_limit = np.array(p.platform.haptic_limit)
        self.effort_limit = np.array(p.platform.effort_limit)
        self.roll_dz = math.radians(m.roll_deadzone_deg)
        self.yaw_dz = math.radians(m.yaw_deadzone_deg)
        self.omega_lim = c.self_rotation_limit_rad_s
        self.squeeze_lim = c.squeeze_speed_limit_m_s
        self.window_ticks = g.window_ticks
        cst = np.zeros(_kernel.N_CONST)
        cst[_kernel.D1], cst[_kernel.D2] = self.d1, self.d2
        cst[_kernel.K_OMEGA] = a.orientation_gain_k_omega_per_s
        cst[_kernel.CLIP] = a.orientation_error_clip_rad
        cst[_kernel.MIN_H] = a.min_height_m
        cst[_kernel.SPEED_IND] = a.speed_limit_individual_m_per_s
        cst[_kernel.SPEED_COORD] = a.speed_limit_coordinated_m_per_s
        cst[_kernel.EPS_F] = g.threshold_n
        cst[_kernel.FT_U] = g.target_force_uncoordinated_n
        cst[_kernel.FT_C] = g.target_force_coordinated_n
        cst[_kernel.MOD_A], cst[_kernel.MOD_B] = g.modulation_a_n, g.modulation_b_n
        cst[_kernel.MIN_SEP] = g.min_palm_separation_m
        cst[_kernel.REL_MARGIN] = c.release_margin_m
        cst[_kernel.FETCH_TOL] = c.fetch_tolerance_m
        cst[_kernel.FETCH_LIM] = m.fetch_cue_limit_n
        cst[_kernel.ROLL_DZ], cst[_kernel.YAW_DZ] = self.roll_dz, self.yaw_dz
        cst[_kernel.OMEGA_LIM], cst[_kernel.SQUEEZE_LIM] = self.omega_lim, self.squeeze_lim
        cst[_kernel.BASIS_MIN] = a.damping_basis_min_speed_m_per_s
        cst[_kernel.FORCE_ON] = float(self.force_assistance)
        cst[_kernel.COORD_ON] = float(self.coordination)
        cst[_kernel.J] = float(self.j)
        cst[_kernel.LATCH] = float(c.latch_center_offset)
        self._cst = cst
        self._vec = np.array((self.k_o, self.d_o, self.A, self.A_c, self.A_d, self.P,
                              self.x_o), dtype=float)

    # ------------------------------------------------------------------ state

    def initial_state(self) -> StrategyState:
        """State before the first tick: individual control, empty grasp window."""
        return StrategyState(
            mode="individual",
            window_n=np.zeros((2, self.window_ticks)),
            damping_dir=self.z_od.copy(),
        )

    # ------------------------------------------------------------------ helpers

    def _shaped(self, xi: np.ndarray) -> np.ndarray:
        """Platform pose with the lab code's dead zones on roll and yaw."""
        s = xi.copy()
        s[3] = deadzone(xi[3], self.roll_dz)
        s[4] = deadzone(xi[4], self.yaw_dz)
        return s

    def foot_attractor(self, xi: np.ndarray) -> tuple[np.ndarray, float]:
        """Eq. 8: (x_d^i, omega_h^i) of one foot (the min height applied to x_d)."""
        out = self.Yp_u @ self._shaped(xi)
        x_d = out[:3] + self.x_o
        if x_d[2] < self.params.arm.min_height_m:
            x_d[2] = self.params.arm.min_height_m
        omega_h = min(max(out[3], -self.omega_lim), self.omega_lim)
        return x_d, omega_h

    def _center_command(self, xi_j: np.ndarray, x0_d: np.ndarray) -> tuple[np.ndarray, float,
                                                                             float]:
        """Eq. 21: (x_d^C without the latched offset, xdot_h, omega_h) from foot j.

        x_o^C = x_o^R - x_0^D / 2 (Appendix B; x_o^L + x_0^D / 2 when j = L).
        """
        out = self.Yp_c @ self._shaped(xi_j)
        half = 0.5 * x0_d
        x_oc = self.x_o - half if self.j == RIGHT else self.x_o + half
        xdot_h = min(max(out[3], -self.squeeze_lim), self.squeeze_lim)
        omega_h = min(max(out[4], -self.omega_lim), self.omega_lim)
        return out[:3] + x_oc, xdot_h, omega_h

    # ------------------------------------------------------------------ validity

    def _invalid_reason(self, obs: Observation) -> str:
        """'' when the observation is usable, else why not (missing, non-finite, stale,
        non-unit quaternion). One reduction per array: a NaN or inf anywhere makes the sum
        non-finite."""
        arrays = (obs.palm_position_m, obs.palm_velocity_m_s, obs.palm_quat_wxyz,
                  obs.palm_angvel_rad_s, obs.palm_force_n, obs.xi, obs.xi_dot)
        for name, arr in zip(_OBS_FIELDS, arrays, strict=True):
            if arr is None:
                return f"missing {name}"
            if not math.isfinite(float(np.sum(arr))):
                return f"non-finite {name}"
        if not math.isfinite(obs.t_s):
            return "non-finite t_s"
        if obs.sample_t_s is not None:
            age = obs.t_s - np.asarray(obs.sample_t_s, dtype=float)
            if not np.isfinite(age).all() or (age > self.params.timing.sensor_max_age_s).any():
                return "stale sample"
        for q in obs.palm_quat_wxyz:
            n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
            if abs(n2 - 1.0) > 2e-3:
                return "non-unit palm_quat_wxyz"
        return ""

    def _hold(self, state: StrategyState, obs: Observation, reason: str):
        """Zero desired velocity and reflected torque; only damping on finite feedback."""
        def finite_or_zero(a, shape):
            if a is None:
                return np.zeros(shape)
            a = np.asarray(a, dtype=float)
            return np.where(np.isfinite(a), a, 0.0)

        v = finite_or_zero(obs.palm_velocity_m_s, (2, 3))
        w = finite_or_zero(obs.palm_angvel_rad_s, (2, 3))
        xi_dot = finite_or_zero(obs.xi_dot, (2, 5))
        force = -self.d2 * v
        torque = -self.d_o * w
        plat = laws.clip_symmetric(-self.d_m * xi_dot, self.effort_limit)
        cmd = Command(np.zeros((2, 3)), np.zeros((2, 3)), force, torque, np.zeros((2, 5)), plat)
        tel = Telemetry(
            mode=state.mode, grasped=False, coordinated=state.mode in ("coordinated", "released"),
            input_valid=False, hold_reason=reason, force_normal_meas_n=np.full(2, np.nan),
            force_normal_des_n=np.zeros(2), force_window_mean_n=np.full(2, np.nan),
            attractor_m=np.full((2, 3), np.nan), palm_normal_desired=self.z_od.copy(),
            squeeze_rate_m_s=0.0, self_rotation_rad_s=np.zeros(2), distance_norm_m=float("nan"),
            release_distance_m=float("nan"), fetched=state.fetched)
        return state, cmd, tel

    # ------------------------------------------------------------------ the tick

    def step(self, state: StrategyState, obs: Observation, dt_s: float):
        """One control tick. Returns (new_state, Command, Telemetry).

        Runs the compiled kernel (:mod:`fourarm.strategies.kernel`); ``step_reference`` is the
        same tick in readable numpy, the specification the kernel is tested against."""
        if obs.sample_t_s is not None or any(a is None for a in (
                obs.palm_position_m, obs.palm_velocity_m_s, obs.palm_quat_wxyz,
                obs.palm_angvel_rad_s, obs.palm_force_n, obs.xi, obs.xi_dot)):
            reason = self._invalid_reason(obs)
            if reason:
                return self._hold(state, obs, reason)
        win = state.window_n.copy()
        e = state.damping_dir.copy()
        x0d = state.distance_latched_m.copy()
        off = state.center_offset_m.copy()
        fetched = np.array((float(state.fetched[0]), float(state.fetched[1])))
        vd, wd, f, t = (np.empty((2, 3)) for _ in range(4))
        taud, taum = np.empty((2, 5)), np.empty((2, 5))
        fn, fd, mu, whtel = np.empty(2), np.empty(2), np.empty(2), np.empty(2)
        attr, zod = np.empty((2, 3)), np.empty((2, 3))
        misc = np.empty(3)
        mode, count, index, once, grasped = _kernel.tick(
            self._cst, self._vec, self.z_od, self.k_m, self.d_m, self.haptic_limit,
            self.effort_limit, self.Yp_u, self.Yp_c, self.YF_u, self.YF_c, self.Omega,
            _kernel.MODE_CODES[state.mode], win, state.window_count, state.window_index, e,
            x0d, off, fetched, state.has_grasped_once,
            obs.palm_position_m, obs.palm_velocity_m_s, obs.palm_quat_wxyz,
            obs.palm_angvel_rad_s, obs.palm_force_n, obs.xi, obs.xi_dot, dt_s,
            vd, wd, f, t, taud, taum, fn, fd, mu, attr, zod, whtel, misc)
        if mode < 0:  # non-finite input or non-unit quaternion: say which, and hold
            return self._hold(state, obs, self._invalid_reason(obs) or "invalid input")
        mode_name = _kernel.MODE_NAMES[mode]
        fetched_t = (bool(fetched[0]), bool(fetched[1]))
        new_state = StrategyState(
            mode=mode_name, window_n=win, window_count=count, window_index=index,
            damping_dir=e, distance_latched_m=x0d, center_offset_m=off, fetched=fetched_t,
            has_grasped_once=once)
        cmd = Command(vd, wd, f, t, taud, taum)
        tel = Telemetry(
            mode=mode_name, grasped=grasped, coordinated=mode in (1, 2), input_valid=True,
            hold_reason="", force_normal_meas_n=fn, force_normal_des_n=fd,
            force_window_mean_n=mu, attractor_m=attr, palm_normal_desired=zod,
            squeeze_rate_m_s=float(misc[0]), self_rotation_rad_s=whtel,
            distance_norm_m=float(misc[1]),
            release_distance_m=float(misc[2]) if once else float("nan"), fetched=fetched_t)
        return new_state, cmd, tel

    def step_reference(self, state: StrategyState, obs: Observation, dt_s: float):
        """One control tick in readable numpy (the specification of ``step``)."""
        reason = self._invalid_reason(obs)
        if reason:
            return self._hold(state, obs, reason)
        p = self.params
        x = obs.palm_position_m
        q = obs.palm_quat_wxyz
        z_o = np.array((palm_normal(q[LEFT]), palm_normal(q[RIGHT])))

        # Eq. 12: grasp detection on the measured normal forces.
        f_n = normal_forces(obs.palm_force_n, z_o)
        window, count, index, mu = update_window(
            state.window_n, state.window_count, state.window_index, f_n)
        grasped = is_grasped(mu, p.grasp.threshold_n)

        # Eq. 8 for both feet.
        xd_l, wh_l = self.foot_attractor(obs.xi[LEFT])
        xd_r, wh_r = self.foot_attractor(obs.xi[RIGHT])
        xd_feet = np.array((xd_l, xd_r))
        omega_h_feet = (wh_l, wh_r)

        x_D = x[RIGHT] - x[LEFT]  # eq. 14
        dist = norm3(x_D)
        mode = state.mode
        x0_d = state.distance_latched_m
        offset = state.center_offset_m
        fetched = state.fetched
        once = state.has_grasped_once

        # Figure 4: transitions (coordination strategies only).
        if self.coordination:
            latch = False
            if mode == "individual" and grasped:
                mode, latch = "coordinated", True
            elif mode == "coordinated" and not grasped:
                mode = "released"
            elif mode == "released":
                if grasped:
                    mode, latch = "coordinated", True
                elif dist > norm3(x0_d) + p.coordination.release_margin_m:
                    mode, fetched = "fetching", (False, False)
            if mode == "fetching":
                fetched = tuple(
                    fetched[i] or norm3(xd_feet[i] - x[i]) < p.coordination.fetch_tolerance_m
                    for i in (LEFT, RIGHT))
                if fetched[0] and fetched[1]:
                    mode, fetched = "individual", (False, False)
            if latch:
                once = True
                x0_d = self.P * x_D  # x_0^D, with the x and z components zeroed (lab code)
                if p.coordination.latch_center_offset:
                    xc_cmd, _, _ = self._center_command(obs.xi[self.j], x0_d)
                    offset = 0.5 * (x[LEFT] + x[RIGHT]) - xc_cmd
                else:
                    offset = np.zeros(3)

        if mode in ("coordinated", "released"):
            v_d, z_od, w_h, f_d, tau_d, attractor, xdot_h = self._coordinated(
                obs, x, z_o, x_D, x0_d, offset, grasped and mode == "coordinated")
            speed_lim = p.arm.speed_limit_coordinated_m_per_s
        elif mode == "fetching":
            v_d, z_od, w_h, f_d, tau_d, attractor = self._fetching(
                obs, x, xd_feet, omega_h_feet, z_o, fetched)
            xdot_h = 0.0
            speed_lim = p.arm.speed_limit_individual_m_per_s
        else:
            v_d, z_od, w_h, f_d, tau_d = self._individual(
                obs, x, xd_feet, omega_h_feet, z_o, x_D, grasped)
            attractor = xd_feet
            xdot_h = 0.0
            speed_lim = p.arm.speed_limit_individual_m_per_s

        # Saturations, then eq. 3 and eq. 4 for each arm.
        e = state.damping_dir.copy()
        force = np.empty((2, 3))
        torque = np.empty((2, 3))
        omega_d = np.empty((2, 3))
        for i in (LEFT, RIGHT):
            v = laws.saturate_speed(v_d[i], speed_lim)
            v = laws.limit_descent(v, x[i][2], p.arm.min_height_m, dt_s)
            v_d[i] = v
            e[i] = laws.damping_direction(e[i], v, p.arm.damping_basis_min_speed_m_per_s)
            force[i] = laws.ds_impedance_force(v, obs.palm_velocity_m_s[i], e[i], self.d1,
                                               self.d2)
            torque[i], omega_d[i] = laws.orientation_command(
                q[i], z_od[i], w_h[i], obs.palm_angvel_rad_s[i], self.k_o, self.d_o,
                p.arm.orientation_gain_k_omega_per_s, p.arm.orientation_error_clip_rad)

        tau_d = laws.clip_symmetric(tau_d, self.haptic_limit)
        tau_m = np.array([
            laws.clip_symmetric(
                laws.platform_torque(tau_d[i], obs.xi[i], obs.xi_dot[i], self.k_m, self.d_m),
                self.effort_limit)
            for i in (LEFT, RIGHT)])

        new_state = StrategyState(
            mode=mode, window_n=window, window_count=count, window_index=index,
            damping_dir=e, distance_latched_m=x0_d, center_offset_m=offset, fetched=fetched,
            has_grasped_once=once)
        cmd = Command(v_d, omega_d, force, torque, tau_d, tau_m)
        omega_h_tel = (np.array(omega_h_feet) if mode in ("individual", "fetching")
                       else np.array((w_h[LEFT] @ z_od[LEFT], w_h[RIGHT] @ z_od[RIGHT])))
        tel = Telemetry(
            mode=mode, grasped=grasped, coordinated=mode in ("coordinated", "released"),
            input_valid=True, hold_reason="", force_normal_meas_n=f_n, force_normal_des_n=f_d,
            force_window_mean_n=mu, attractor_m=attractor, palm_normal_desired=z_od,
            squeeze_rate_m_s=xdot_h, self_rotation_rad_s=omega_h_tel, distance_norm_m=dist,
            release_distance_m=(norm3(x0_d) + p.coordination.release_margin_m) if once
            else float("nan"),
            fetched=fetched)
        return new_state, cmd, tel

    # ------------------------------------------------------------------ modes

    def _separated(self, x_D: np.ndarray, n: np.ndarray) -> bool:
        return abs(dot3(x_D, n)) > self.params.grasp.min_palm_separation_m

    def _individual(self, obs, x, xd_feet, omega_h_feet, z_o, x_D, grasped):
        """U (eqs. 7-9) or U+F (eqs. 10-13); also the pre-grasp phase of C and C+F."""
        f_t = self.params.grasp.target_force_uncoordinated_n
        use_force = (self.force_assistance and not self.coordination and grasped
                     and self._separated(x_D, self.z_od[RIGHT]))
        v_d = np.empty((2, 3))
        w_h = np.empty((2, 3))
        f_d = np.zeros(2)
        tau_d = np.empty((2, 5))
        for i in (LEFT, RIGHT):
            v = laws.linear_ds(self.A, xd_feet[i], x[i])  # eq. 7
            if use_force:
                f_d[i] = f_t  # eq. 11
                v = v + (f_t / self.d1) * z_o[i]  # eq. 10
            v_d[i] = v
            w_h[i] = omega_h_feet[i] * z_o[i]  # omega_d,h = omega_h^i z_o^i (Appendix B)
            tau_d[i] = self.YF_u @ (obs.palm_force_n[i] + f_d[i] * z_o[i])  # eq. 9 / 13
        return v_d, self.z_od.copy(), w_h, f_d, tau_d

    def _coordinated(self, obs, x, z_o, x_D, x0_d, offset, grasped):
        """C+F (eqs. 14-23) or C (eqs. 24-25) while the robots are coordinated."""
        p = self.params
        xc_cmd, xdot_h, omega_h = self._center_command(obs.xi[self.j], x0_d)
        x_dc = xc_cmd + offset  # eq. 21 (+ the latched offset, reading 8)
        if x_dc[2] < p.arm.min_height_m:
            x_dc[2] = p.arm.min_height_m
        x_dd = x0_d if grasped else self.P * x_D  # eq. 19
        nd = norm3(x_dd)
        n_l = x_dd / nd if nd > 1e-9 else self.z_od[LEFT].copy()  # eq. 18
        n = np.array((n_l, -n_l))
        x_c = 0.5 * (x[LEFT] + x[RIGHT])  # eq. 14
        v_c = laws.linear_ds(self.A_c, x_dc, x_c)  # eq. 16
        v_dd = laws.linear_ds(self.A_d, x_dd, x_D)
        # Squeeze only while the palms are apart (lab code).
        if xdot_h > 0.0 and not self._separated(x_D, n_l):
            xdot_h = 0.0
        f_d = np.zeros(2)
        if self.force_assistance and grasped and self._separated(x_D, n_l):
            f_tl, f_tr = laws.modulated_target_forces(
                v_c, n[LEFT], n[RIGHT], self.d1, self.d1, p.grasp.target_force_coordinated_n,
                p.grasp.modulation_a_n, p.grasp.modulation_b_n)
            f_d[:] = (f_tl, f_tr)  # eq. 20
        v_d = np.empty((2, 3))
        v_d[LEFT] = v_c - 0.5 * v_dd + (f_d[LEFT] / self.d1 + xdot_h) * n[LEFT]  # eq. 17 / 24
        v_d[RIGHT] = v_c + 0.5 * v_dd + (f_d[RIGHT] / self.d1 + xdot_h) * n[RIGHT]
        w = omega_h * n[self.j]  # omega_d,h = omega_h n^j (Appendix B)
        w_h = np.array((w, w))
        tau_d = np.zeros((2, 5))
        j = self.j
        tau_d[j] = self.YF_c @ (obs.palm_force_n[j] + f_d[j] * n[j])  # eq. 22 / 25
        attractor = np.array((x_dc - 0.5 * x_dd, x_dc + 0.5 * x_dd))
        return v_d, n, w_h, f_d, tau_d, attractor, xdot_h

    def _fetching(self, obs, x, xd_feet, omega_h_feet, z_o, fetched):
        """Both robots hold still until each foot has fetched its own (eq. 23)."""
        lim = self.params.mapping.fetch_cue_limit_n
        v_d = np.zeros((2, 3))
        w_h = np.zeros((2, 3))
        tau_d = np.zeros((2, 5))
        for i in (LEFT, RIGHT):
            if fetched[i]:  # this foot holds its robot again: individual law, no force
                v_d[i] = laws.linear_ds(self.A, xd_feet[i], x[i])
                w_h[i] = omega_h_feet[i] * z_o[i]
                tau_d[i] = self.YF_u @ obs.palm_force_n[i]
            else:
                cue = self.Omega @ (x[i] - xd_feet[i])  # eq. 23
                tau_d[i] = np.minimum(np.maximum(cue, -lim), lim)
        return v_d, self.z_od.copy(), w_h, np.zeros(2), tau_d, xd_feet
