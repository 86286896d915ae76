"""The MuJoCo digital twin: the model, its sensors and the ports the strategy talks to.

:class:`DigitalTwin` owns ``MjModel`` (constant) and ``MjData`` (state), and the devices'
arrays (:class:`fourarm.sim.devices.TwinArrays`). It exposes :class:`SimArm` and
:class:`SimPlatform`, which implement :mod:`fourarm.ports` exactly as a hardware driver would,
through the same compiled port functions the closed loop calls (:mod:`fourarm.sim.devices`),
plus the operator's only way to act: :meth:`SimPlatform.apply_foot`, forces and torques of the
foot on the platform joints.
"""

from __future__ import annotations

import ctypes
import sys
import weakref

import mujoco
import numpy as np

from fourarm.errors import SimulationError
from fourarm.jit import as_record
from fourarm.params.model import Params
from fourarm.ports import ArmReading, PlatformReading
from fourarm.sim import devices, native
from fourarm.sim.devices import (
    GRAVITY_M_S2,
    PINV_DAMPING,
    SCALE_DISPLAY_TAU_S,
    DeviceState,
    TwinArrays,
)
from fourarm.sim.kinematics import TORQUE_LIMITS_NM
from fourarm.sim.model import PLATFORM_JOINTS, SIDES, XI_TO_CHAIN, build_mjcf
from fourarm.strategies.state import empty_sensed

__all__ = ["DigitalTwin", "SimArm", "SimPlatform", "SCALE_DISPLAY_TAU_S"]


def disable_flags_view(model) -> np.ndarray | None:
    """A one-element int32 view of ``model.opt.disableflags`` inside the mjModel struct, found
    by writing two probe values through the Python binding and looking for the one int that
    follows them; None where it is not found exactly once (then sensors stay on)."""
    span = 16384
    old = int(model.opt.disableflags)
    probes = []
    try:
        for value in (0x2A5A5, 0x11234):
            model.opt.disableflags = value
            probes.append(np.frombuffer(ctypes.string_at(model._address, span), dtype=np.int32))
    finally:
        model.opt.disableflags = old
    if sys.byteorder != "little":
        return None
    hits = np.flatnonzero((probes[0] == 0x2A5A5) & (probes[1] == 0x11234))
    if len(hits) != 1:
        return None
    cell = (ctypes.c_int32 * 1).from_address(model._address + 4 * int(hits[0]))
    view = np.frombuffer(cell, dtype=np.int32)
    return view if int(view[0]) == old else None


class SimArm:
    """One LWR IV+ with its F/T sensor and palm; implements :class:`fourarm.ports.ArmPort`.

    F/T model (reference-data §1): raw force in the sensor frame, plus an optional constant
    bias and white noise; the processing then removes the tool's weight (tool mass, CoM on the
    tool axis), removes the bias estimated at start (mean of ``ft_bias_samples`` samples), and
    filters ``F_f = (1 - a) F_f + a F`` once per control tick (:func:`devices.read_arm`).
    """

    def __init__(self, twin: DigitalTwin, index: int):
        m = twin.model
        self.twin = weakref.proxy(twin)  # no reference cycle: the twin frees with its owner
        self.index = index
        self.side = side = SIDES[index]
        self.joint_ids = [m.joint(f"j{k + 1}_{side}").id for k in range(7)]
        self.qadr = np.array([m.jnt_qposadr[j] for j in self.joint_ids])
        self.dadr = np.array([m.jnt_dofadr[j] for j in self.joint_ids])
        self.act = np.array([m.actuator(f"m{k + 1}_{side}").id for k in range(7)])
        self.palm_site = m.site(f"palm_{side}").id
        self.ft_site = m.site(f"ft_{side}").id
        self.force_adr = m.sensor_adr[m.sensor(f"ft_force_{side}").id]

    @property
    def sensor_bias(self) -> np.ndarray:
        """The sensor model's constant bias (3,), N (a view: writing it changes the sensor)."""
        return self.twin.device.ft_sensor_bias_n[self.index]

    @sensor_bias.setter
    def sensor_bias(self, value) -> None:
        self.twin.device.ft_sensor_bias_n[self.index] = value

    def read(self) -> ArmReading:
        """The port read (advances the F/T filter by one tick)."""
        tw = self.twin
        i = self.index
        x = empty_sensed()[0]
        joints = np.zeros((2, 7))
        noise = tw.rng.standard_normal(3) if tw.device.ft_noise_std_n > 0 else np.zeros(3)
        devices.read_arm(tw.arrays, i, noise, x, joints)
        return ArmReading(tw.time_s, x.palm_position_m[i], x.palm_velocity_m_s[i],
                          x.palm_quat_wxyz[i], x.palm_angvel_rad_s[i], x.palm_force_n[i],
                          joints[i])

    def command_wrench(self, force_n: np.ndarray, torque_nm: np.ndarray) -> None:
        """The port write: tau = J^T W plus the posture term (:func:`devices.command_arm`),
        with the Jacobian of the last :meth:`read`."""
        a = self.twin.arrays
        joints = np.zeros((2, 7))
        joints[self.index] = a.qpos[self.qadr]
        devices.command_arm(a, self.index, np.asarray(force_n, float),
                            np.asarray(torque_nm, float), joints)


class SimPlatform:
    """One 5-DoF foot platform; implements :class:`fourarm.ports.PlatformPort`.

    The firmware model adds virtual walls near the joint limits (stiffness from reference-data
    §2, starting ``wall_margin`` inside the limits) to the commanded tau_M,c and clips the sum
    to the motor effort limits (:func:`devices.command_platform`).
    """

    def __init__(self, twin: DigitalTwin, index: int):
        m = twin.model
        self.twin = weakref.proxy(twin)
        self.index = index
        self.side = side = SIDES[index]
        chain_joints = [m.joint(f"pf_{jn}_{side}").id for jn in PLATFORM_JOINTS]
        chain_q = np.array([m.jnt_qposadr[j] for j in chain_joints])
        chain_d = np.array([m.jnt_dofadr[j] for j in chain_joints])
        self.qadr = chain_q[list(XI_TO_CHAIN)]  # xi order
        self.dadr = chain_d[list(XI_TO_CHAIN)]
        chain_motor = [m.actuator(f"pm_{jn}_{side}").id for jn in PLATFORM_JOINTS]
        chain_foot = [m.actuator(f"foot_{jn}_{side}").id for jn in PLATFORM_JOINTS]
        self.motor = np.array(chain_motor)[list(XI_TO_CHAIN)]
        self.foot = np.array(chain_foot)[list(XI_TO_CHAIN)]

    def read(self) -> PlatformReading:
        x = empty_sensed()[0]
        devices.read_platforms(self.twin.arrays, x)
        return PlatformReading(self.twin.time_s, x.xi[self.index], x.xi_dot[self.index])

    def command_torque(self, tau_nm: np.ndarray) -> None:
        a = self.twin.arrays
        devices.command_platform(a, self.index, a.qpos[self.qadr].copy(),
                                 np.asarray(tau_nm, dtype=float))

    def apply_foot(self, tau_foot: np.ndarray) -> None:
        """The operator's forces (x, y: N) and torques (pitch, roll, yaw: N·m) on the joints."""
        self.twin.data.ctrl[self.foot] = tau_foot


def _side_mask(side: str) -> np.ndarray:
    """(2,) bool: 'left', 'right' or 'both'."""
    return np.array((side in ("left", "both"), side in ("right", "both")), dtype=np.bool_)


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
        self.model = m = mujoco.MjModel.from_xml_string(
            build_mjcf(params, with_object=with_object, extra_bodies=extra_bodies))
        self.data = d = mujoco.MjData(self.model)
        native.ensure_loaded()
        self._native = native.register(m, d)
        self.rng = np.random.default_rng(seed)
        self.arms = [SimArm(self, i) for i in range(2)]
        self.platforms = [SimPlatform(self, i) for i in range(2)]
        self.has_object = with_object
        self.object_body = m.body("object").id if with_object else -1
        if with_object:
            self.object_qadr = m.jnt_qposadr[m.joint("object").id]
        self.scale_adr = m.sensor_adr[m.sensor("scale").id]
        flags = disable_flags_view(m)
        s, pp = params.sim, params.platform
        fl = s.faults
        limit = np.array(pp.joint_limit, dtype=float)
        arms, plats = self.arms, self.platforms
        device = DeviceState(
            model_ptr=m._address, data_ptr=d._address,
            lazy_sensors=flags is not None, substeps=self.substeps,
            physics_dt_s=float(m.opt.timestep),
            arm_qadr=np.array([a.qadr for a in arms], dtype=np.int64),
            arm_dadr=np.array([a.dadr for a in arms], dtype=np.int64),
            arm_actuator=np.array([a.act for a in arms], dtype=np.int64),
            arm_joint=np.array([a.joint_ids for a in arms], dtype=np.int64),
            palm_site=np.array([a.palm_site for a in arms], dtype=np.int64),
            ft_site=np.array([a.ft_site for a in arms], dtype=np.int64),
            ft_force_adr=np.array([a.force_adr for a in arms], dtype=np.int64),
            torque_limit_nm=np.tile(np.array(TORQUE_LIMITS_NM, dtype=float), (2, 1)),
            q_rest_rad=np.zeros((2, 7)),
            ft_sensor_bias_n=np.tile(np.array(s.ft_bias_n, dtype=float), (2, 1)),
            ft_noise_std_n=float(s.ft_noise_std_n), tool_mass_kg=float(s.tool_mass_kg),
            ft_filter_alpha=float(s.ft_filter_alpha),
            nullspace_k_nm_per_rad=float(s.nullspace_stiffness_nm_per_rad),
            nullspace_d_nm_s_per_rad=float(s.nullspace_damping_nm_s_per_rad),
            ft_bias_estimate_n=np.zeros((2, 3)), ft_filtered_n=np.zeros((2, 3)),
            jacobian=np.zeros((2, 6, 7)), null_projector=np.tile(np.eye(7), (2, 1, 1)),
            null_age=np.zeros(2, dtype=np.int64),
            platform_qadr=np.array([pf.qadr for pf in plats], dtype=np.int64),
            platform_dadr=np.array([pf.dadr for pf in plats], dtype=np.int64),
            platform_motor=np.array([pf.motor for pf in plats], dtype=np.int64),
            platform_foot=np.array([pf.foot for pf in plats], dtype=np.int64),
            platform_effort_limit=np.array(pp.effort_limit, dtype=float),
            platform_wall_stiffness=np.array(pp.wall_stiffness, dtype=float),
            platform_wall_start=limit - np.array(pp.wall_margin, dtype=float),
            object_body=int(self.object_body), scale_adr=int(self.scale_adr),
            scale_display_kg=0.0, scale_alpha=dt_c / (SCALE_DISPLAY_TAU_S + dt_c),
            clock_s=d.time, t0_s=0.0,
            disturbance_n=np.array(s.disturbance_force_n, dtype=float),
            disturbance_start_s=s.disturbance_start_s,
            disturbance_trigger_z_m=(  # above the object's start height (resting on the table)
                s.table_height_m + s.object_half_size_m[2] + s.disturbance_min_height_m
                if s.disturbance_min_height_m > 0 else -np.inf),
            disturbance_duration_s=s.disturbance_duration_s, disturbance_t0_s=np.nan,
            ft_range_n=float(params.safety.force_sensor_range_n),
            ft_sample_t_s=np.full(2, -np.inf),
            ft_fault_side=_side_mask(fl.ft_side), ft_spike_n=np.array(fl.ft_spike_n, float),
            ft_spike_t_s=float(fl.ft_spike_t_s), ft_spike_done=False,
            ft_drift_n_per_s=np.array(fl.ft_drift_n_per_s, float),
            ft_freeze_t_s=float(fl.ft_freeze_t_s),
            encoder_fault_side=_side_mask(fl.encoder_side),
            encoder_glitch=np.array(fl.encoder_glitch, float),
            encoder_glitch_t_s=float(fl.encoder_glitch_t_s), encoder_glitch_done=False,
            platform_drop_probability=float(fl.platform_drop_probability),
            platform_dropped=np.zeros(2, dtype=np.bool_),
            platform_sample_t_s=np.full(2, -np.inf))
        self.arrays = TwinArrays(
            qpos=d.qpos, qvel=d.qvel, ctrl=d.ctrl, site_xpos=d.site_xpos, site_xmat=d.site_xmat,
            sensordata=d.sensordata, xpos=d.xpos, xquat=d.xquat, xaxis=d.xaxis,
            xanchor=d.xanchor, xfrc_applied=d.xfrc_applied,
            disable_flags=flags if flags is not None else np.zeros(1, dtype=np.int32),
            dev=as_record(device))
        self.device = self.arrays.dev[0]  # the devices' record (fields by attribute)

    @property
    def time_s(self) -> float:
        """Trial time (s), zero once the F/T bias calibration is done."""
        return float(devices.trial_time_s(self.arrays))

    def set_arm_configuration(self, side_index: int, q: np.ndarray) -> None:
        arm = self.arms[side_index]
        self.data.qpos[arm.qadr] = q
        self.data.qvel[arm.dadr] = 0.0
        self.device.q_rest_rad[side_index] = q

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)

    def step_physics(self) -> None:
        """Advance one control period with the current controls (and the scale display)."""
        devices.step_physics(self.arrays)

    def calibrate_sensors(self) -> None:
        """Hold the arms still (pure damping) and estimate each F/T bias, then start t = 0.

        Start-up only: this hold computes its torques with MuJoCo's ``mj_jacSite`` and numpy
        (J^T W + the same posture term as :func:`devices.command_arm`, projector refreshed
        every 4 ticks), the arithmetic every trial so far began with; the compiled ports would
        move the initial state by rounding and, through contacts, every later sample."""
        a = self.device
        m, d = self.model, self.data
        n = self.params.sim.ft_bias_samples
        samples = ([], [])
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        eye6, eye7 = np.eye(6), np.eye(7)
        age = [0, 0]
        null_t = [np.eye(7), np.eye(7)]
        for _ in range(n):
            for i, arm in enumerate(self.arms):
                mujoco.mj_jacSite(m, d, jp, jr, arm.palm_site)
                J = np.vstack((jp[:, arm.dadr], jr[:, arm.dadr]))
                v = J @ d.qvel[arm.dadr]
                w = np.concatenate((-150.0 * v[:3], -2.0 * v[3:]))
                tau = J.T @ w
                if age[i] <= 0:
                    pinv = J.T @ np.linalg.inv(J @ J.T + PINV_DAMPING * eye6)
                    null_t[i] = eye7 - J.T @ pinv.T
                    age[i] = 4
                age[i] -= 1
                q, qd = d.qpos[arm.qadr], d.qvel[arm.dadr]
                tau += null_t[i] @ (a.nullspace_k_nm_per_rad * (a.q_rest_rad[i] - q)
                                    - a.nullspace_d_nm_s_per_rad * qd)
                d.ctrl[arm.act] = np.clip(tau, -a.torque_limit_nm[i], a.torque_limit_nm[i])
                raw = d.sensordata[arm.force_adr:arm.force_adr + 3].copy() + \
                    a.ft_sensor_bias_n[i]
                if a.ft_noise_std_n > 0:
                    raw += self.rng.normal(0.0, a.ft_noise_std_n, 3)
                R = d.site_xmat[arm.ft_site].reshape(3, 3)
                samples[i].append(raw + R.T @ np.array(
                    (0.0, 0.0, -GRAVITY_M_S2 * a.tool_mass_kg)))
            for _ in range(self.substeps):
                mujoco.mj_step(m, d)
        for i in range(2):
            a.ft_bias_estimate_n[i] = np.mean(samples[i], axis=0)
            a.ft_filtered_n[i] = 0.0
            a.null_projector[i] = null_t[i]
            a.null_age[i] = age[i]
        a.clock_s = d.time
        a.t0_s = d.time

    # -- what a camera or the task monitor sees -----------------------------

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, quat_wxyz) of the object, world frame."""
        d = self.data
        return d.xpos[self.object_body].copy(), d.xquat[self.object_body].copy()

    def scale_raw_kg(self) -> float:
        """Normal force on the scale plate divided by g (instantaneous, flickers as contact
        points come and go)."""
        return float(self.data.sensordata[self.scale_adr]) / GRAVITY_M_S2

    def scale_reading_kg(self) -> float:
        """The scale's display: the filtered reading, as a kitchen/lab scale shows it."""
        return float(self.device.scale_display_kg)

    def apply_object_wrench(self, force_n: np.ndarray, torque_nm: np.ndarray) -> None:
        """The hands' wrench on the object (world frame, at its centre of mass)."""
        devices.apply_object_wrench(self.arrays, np.concatenate((force_n, torque_nm)))

    def place_object(self, pos: np.ndarray, quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> None:
        a = self.object_qadr
        self.data.qpos[a:a + 3] = pos
        self.data.qpos[a + 3:a + 7] = quat_wxyz
        dof = self.model.jnt_dofadr[self.model.joint("object").id]
        self.data.qvel[dof:dof + 6] = 0.0
