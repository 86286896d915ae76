"""The MuJoCo digital twin: the model, its sensors and the ports the strategy talks to.

:class:`DigitalTwin` owns ``MjModel`` (constant) and ``MjData`` (state). It exposes
:class:`SimArm` and :class:`SimPlatform`, which implement :mod:`fourarm.ports` exactly as a
hardware driver would, plus the operator's only way to act: :meth:`SimPlatform.apply_foot`,
forces and torques of the foot on the platform joints.
"""

from __future__ import annotations

import weakref

import mujoco
import numpy as np

from fourarm.errors import SimulationError
from fourarm.params.model import Params
from fourarm.ports import ArmReading, PlatformReading
from fourarm.sim.kinematics import TORQUE_LIMITS_NM
from fourarm.sim.model import PLATFORM_JOINTS, SIDES, XI_TO_CHAIN, build_mjcf

GRAVITY_M_S2 = 9.81
_EYE6 = np.eye(6)
_EYE7 = np.eye(7)
SCALE_DISPLAY_TAU_S = 0.2  # display filter of the weighing scale (ours)


def _mat_to_quat(mat9: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, mat9)
    return q


class SimArm:
    """One LWR IV+ with its F/T sensor and palm; implements :class:`fourarm.ports.ArmPort`.

    F/T model (reference-data §1): raw force in the sensor frame, plus an optional constant
    bias and white noise; the processing then removes the tool's weight (tool mass, CoM on the
    tool axis), removes the bias estimated at start (mean of ``ft_bias_samples`` samples), and
    filters ``F_f = (1 - a) F_f + a F`` once per control tick. The result, rotated into the
    world frame and signed as the force the environment applies on the palm, is F_R,m.
    """

    def __init__(self, twin: DigitalTwin, side: str):
        m = twin.model
        self.twin = weakref.proxy(twin)  # no reference cycle: the twin frees with its owner
        self.side = side
        self.joint_ids = [m.joint(f"j{k + 1}_{side}").id for k in range(7)]
        self.qadr = np.array([m.jnt_qposadr[j] for j in self.joint_ids])
        self.dadr = np.array([m.jnt_dofadr[j] for j in self.joint_ids])
        self.act = np.array([m.actuator(f"m{k + 1}_{side}").id for k in range(7)])
        self.palm_site = m.site(f"palm_{side}").id
        self.ft_site = m.site(f"ft_{side}").id
        fs = m.sensor(f"ft_force_{side}")
        self.force_adr = m.sensor_adr[fs.id]
        self.tau_limit = np.array(TORQUE_LIMITS_NM, dtype=float)
        s = twin.params.sim
        self.tool_mass = s.tool_mass_kg
        self.sensor_bias = np.array(s.ft_bias_n, dtype=float)
        self.noise_std = s.ft_noise_std_n
        self.alpha = s.ft_filter_alpha
        self.k_ns = s.nullspace_stiffness_nm_per_rad
        self.d_ns = s.nullspace_damping_nm_s_per_rad
        self.q_rest = np.zeros(7)
        self.bias_estimate = np.zeros(3)
        self.filtered = np.zeros(3)
        self._jp = np.zeros((3, m.nv))
        self._jr = np.zeros((3, m.nv))
        self.jacobian = np.zeros((6, 7))
        self._null_t = np.eye(7)
        self._null_age = 0

    # -- sensor -------------------------------------------------------------

    def _ft_frame(self) -> np.ndarray:
        return self.twin.data.site_xmat[self.ft_site].reshape(3, 3)

    def raw_force_sensor_frame(self) -> np.ndarray:
        """MuJoCo's force sensor (force of the tool on the flange side, sensor frame) with the
        optional bias and noise of the sensor model."""
        d = self.twin.data
        f = d.sensordata[self.force_adr:self.force_adr + 3].copy() + self.sensor_bias
        if self.noise_std > 0:
            f += self.twin.rng.normal(0.0, self.noise_std, 3)
        return f

    def _gravity_free(self, raw: np.ndarray) -> np.ndarray:
        # The sensor carries the tool's weight: raw = -R^T (m g) at rest, no contact.
        g_sensor = self._ft_frame().T @ np.array((0.0, 0.0, -GRAVITY_M_S2 * self.tool_mass))
        return raw + g_sensor

    def calibrate_bias(self, samples: list[np.ndarray]) -> None:
        """Bias = mean of tool-gravity-free samples taken at rest (reference-data §1)."""
        self.bias_estimate = np.mean(samples, axis=0)
        self.filtered = np.zeros(3)

    def sample_force(self) -> np.ndarray:
        """One processed F/T sample (filter advanced by one tick). World frame, N."""
        f = self._gravity_free(self.raw_force_sensor_frame()) - self.bias_estimate
        self.filtered = (1.0 - self.alpha) * self.filtered + self.alpha * f
        # The sensor reads the force the tool pushes on the flange; the environment's force on
        # the palm is the opposite of the load change, hence the sign.
        return -(self._ft_frame() @ self.filtered)

    # -- port ---------------------------------------------------------------

    def _update_jacobian(self) -> None:
        m, d = self.twin.model, self.twin.data
        mujoco.mj_jacSite(m, d, self._jp, self._jr, self.palm_site)
        self.jacobian[:3] = self._jp[:, self.dadr]
        self.jacobian[3:] = self._jr[:, self.dadr]

    def read(self) -> ArmReading:
        d = self.twin.data
        self._update_jacobian()
        qd = d.qvel[self.dadr]
        v = self.jacobian @ qd
        return ArmReading(
            t_s=self.twin.time_s,
            palm_position_m=d.site_xpos[self.palm_site].copy(),
            palm_velocity_m_s=v[:3],
            palm_quat_wxyz=_mat_to_quat(d.site_xmat[self.palm_site]),
            palm_angvel_rad_s=v[3:],
            palm_force_n=self.sample_force(),
            joint_position_rad=d.qpos[self.qadr].copy(),
        )

    def command_wrench(self, force_n: np.ndarray, torque_nm: np.ndarray) -> None:
        """tau = J^T W (§2.1) plus a null-space posture term, clipped to the torque limits.

        Posture term (ours): N^T (K (q_rest - q) - D qdot) with N = I - J^+ J and the damped
        pseudo-inverse J^+ = J^T (J J^T + 1e-4 I)^-1, so the redundant elbow neither drifts
        nor disturbs the palm wrench.
        """
        d = self.twin.data
        J = self.jacobian
        w = np.concatenate((force_n, torque_nm))
        tau = J.T @ w
        q, qd = d.qpos[self.qadr], d.qvel[self.dadr]
        if self._null_age <= 0:  # the projector changes slowly: refresh it every 4 ticks
            pinv = J.T @ np.linalg.inv(J @ J.T + 1e-4 * _EYE6)
            self._null_t = _EYE7 - J.T @ pinv.T
            self._null_age = 4
        self._null_age -= 1
        tau += self._null_t @ (self.k_ns * (self.q_rest - q) - self.d_ns * qd)
        d.ctrl[self.act] = np.clip(tau, -self.tau_limit, self.tau_limit)


class SimPlatform:
    """One 5-DoF foot platform; implements :class:`fourarm.ports.PlatformPort`.

    The firmware model adds virtual walls near the joint limits (stiffness from reference-data
    §2, starting ``wall_margin`` inside the limits) to the commanded tau_M,c and clips the sum
    to the motor effort limits.
    """

    def __init__(self, twin: DigitalTwin, side: str):
        m = twin.model
        self.twin = weakref.proxy(twin)  # no reference cycle: the twin frees with its owner
        self.side = side
        chain_joints = [m.joint(f"pf_{jn}_{side}").id for jn in PLATFORM_JOINTS]
        chain_q = np.array([m.jnt_qposadr[j] for j in chain_joints])
        chain_d = np.array([m.jnt_dofadr[j] for j in chain_joints])
        self.qadr = chain_q[list(XI_TO_CHAIN)]  # xi order
        self.dadr = chain_d[list(XI_TO_CHAIN)]
        chain_motor = [m.actuator(f"pm_{jn}_{side}").id for jn in PLATFORM_JOINTS]
        chain_foot = [m.actuator(f"foot_{jn}_{side}").id for jn in PLATFORM_JOINTS]
        self.motor = np.array(chain_motor)[list(XI_TO_CHAIN)]
        self.foot = np.array(chain_foot)[list(XI_TO_CHAIN)]
        pp = twin.params.platform
        self.limit = np.array(pp.joint_limit)
        self.effort = np.array(pp.effort_limit)
        self.wall_k = np.array(pp.wall_stiffness)
        self.wall_start = self.limit - np.array(pp.wall_margin)

    def read(self) -> PlatformReading:
        d = self.twin.data
        return PlatformReading(self.twin.time_s, d.qpos[self.qadr].copy(),
                               d.qvel[self.dadr].copy())

    def wall_torque(self, xi: np.ndarray) -> np.ndarray:
        over = np.abs(xi) - self.wall_start
        return np.where(over > 0, -np.sign(xi) * self.wall_k * over, 0.0)

    def command_torque(self, tau_nm: np.ndarray) -> None:
        d = self.twin.data
        xi = d.qpos[self.qadr]
        tau = np.asarray(tau_nm, dtype=float) + self.wall_torque(xi)
        d.ctrl[self.motor] = np.clip(tau, -self.effort, self.effort)

    def apply_foot(self, tau_foot: np.ndarray) -> None:
        """The operator's forces (x, y: N) and torques (pitch, roll, yaw: N·m) on the joints."""
        self.twin.data.ctrl[self.foot] = tau_foot


class DigitalTwin:
    """The whole set-up. ``control_dt_s`` must be a whole number of physics steps."""

    def __init__(self, params: Params, seed: int = 0, *, with_object: bool = True,
                 extra_bodies: str = ""):
        self.params = params
        dt_c, dt_p = params.timing.control_dt_s, params.sim.physics_dt_s
        ratio = dt_c / dt_p
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise SimulationError(
                f"control period {dt_c} s is not a whole number of physics steps of {dt_p} s")
        self.substeps = int(round(ratio))
        self.model = mujoco.MjModel.from_xml_string(
            build_mjcf(params, with_object=with_object, extra_bodies=extra_bodies))
        self.data = mujoco.MjData(self.model)
        self.rng = np.random.default_rng(seed)
        self.arms = [SimArm(self, s) for s in SIDES]
        self.platforms = [SimPlatform(self, s) for s in SIDES]
        self.has_object = with_object
        if with_object:
            self.object_body = self.model.body("object").id
            self.object_qadr = self.model.jnt_qposadr[self.model.joint("object").id]
        self.scale_adr = self.model.sensor_adr[self.model.sensor("scale").id]
        self._scale_display = 0.0
        self.t0 = 0.0

    @property
    def time_s(self) -> float:
        """Trial time (s), zero once the F/T bias calibration is done."""
        return self.data.time - self.t0

    def set_arm_configuration(self, side_index: int, q: np.ndarray) -> None:
        arm = self.arms[side_index]
        self.data.qpos[arm.qadr] = q
        self.data.qvel[arm.dadr] = 0.0
        arm.q_rest = np.array(q, dtype=float)

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)

    def step_physics(self, n: int | None = None) -> None:
        """Advance one control period (or n physics steps) with the current controls."""
        m, d = self.model, self.data
        for _ in range(self.substeps if n is None else n):
            mujoco.mj_step(m, d)

    def calibrate_sensors(self) -> None:
        """Hold the arms still (pure damping) and estimate each F/T bias, then start t = 0."""
        n = self.params.sim.ft_bias_samples
        samples = ([], [])
        for _ in range(n):
            for i, arm in enumerate(self.arms):
                arm._update_jacobian()
                v = arm.jacobian @ self.data.qvel[arm.dadr]
                arm.command_wrench(-150.0 * v[:3], -2.0 * v[3:])
                samples[i].append(arm._gravity_free(arm.raw_force_sensor_frame()))
            self.step_physics()
        for i, arm in enumerate(self.arms):
            arm.calibrate_bias(samples[i])
        self.t0 = self.data.time

    # -- what a camera or the task monitor sees -----------------------------

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, quat_wxyz) of the object, world frame."""
        d = self.data
        return d.xpos[self.object_body].copy(), d.xquat[self.object_body].copy()

    def scale_raw_kg(self) -> float:
        """Normal force on the scale plate divided by g (instantaneous, flickers as contact
        points come and go)."""
        return float(self.data.sensordata[self.scale_adr]) / GRAVITY_M_S2

    def update_scale(self, dt_s: float) -> None:
        """Advance the scale's display filter (first order, ``SCALE_DISPLAY_TAU_S``)."""
        a = dt_s / (SCALE_DISPLAY_TAU_S + dt_s)
        self._scale_display += a * (self.scale_raw_kg() - self._scale_display)

    def scale_reading_kg(self) -> float:
        """The scale's display: the filtered reading, as a kitchen/lab scale shows it."""
        return self._scale_display

    def apply_object_wrench(self, force_n: np.ndarray, torque_nm: np.ndarray) -> None:
        """The hands' wrench on the object (world frame, at its centre of mass)."""
        self.data.xfrc_applied[self.object_body, :3] = force_n
        self.data.xfrc_applied[self.object_body, 3:] = torque_nm

    def place_object(self, pos: np.ndarray, quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> None:
        a = self.object_qadr
        self.data.qpos[a:a + 3] = pos
        self.data.qpos[a + 3:a + 7] = quat_wxyz
        dof = self.model.jnt_dofadr[self.model.joint("object").id]
        self.data.qvel[dof:dof + 6] = 0.0
