"""The simulated devices as compiled port functions: the arms with their F/T sensors, the foot
platforms with their firmware, the scale, and the physics step.

These functions are the twin's ports. :class:`fourarm.sim.twin.SimArm` and
:class:`~fourarm.sim.twin.SimPlatform` call them from Python (the :mod:`fourarm.ports`
interface a hardware driver implements), and the closed loop (:mod:`fourarm.sim.loop`) calls
the same functions compiled. They work on :class:`TwinArrays`: views of MuJoCo's ``mjData``
arrays, the devices' indices and constants, and their own state (F/T bias estimate and filter,
null-space projector, scale display, clock).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from fourarm.control.spatial import copy2
from fourarm.jit import jit
from fourarm.sim import native
from fourarm.strategies.state import Sensed

GRAVITY_M_S2 = 9.81
SCALE_DISPLAY_TAU_S = 0.2  # display filter of the weighing scale (ours)
NULLSPACE_REFRESH_TICKS = 4  # the posture projector changes slowly: refreshed every 4 ticks
PINV_DAMPING = 1e-4  # damped pseudo-inverse J^T (J J^T + 1e-4 I)^-1 of the posture term
SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


class DeviceState(NamedTuple):
    """The simulated devices' indices into MuJoCo's arrays, constants and own state (held as
    one record: :func:`fourarm.jit.as_record`)."""

    model_ptr: int  # address of the mjModel
    data_ptr: int  # address of the mjData
    lazy_sensors: bool  # sensors only on the last physics step of a tick (tested same)
    substeps: int  # physics steps per control tick
    physics_dt_s: float
    arm_qadr: np.ndarray  # (2, 7) int
    arm_dadr: np.ndarray  # (2, 7) int
    arm_actuator: np.ndarray  # (2, 7) int
    arm_joint: np.ndarray  # (2, 7) int joint ids
    palm_site: np.ndarray  # (2,) int
    ft_site: np.ndarray  # (2,) int
    ft_force_adr: np.ndarray  # (2,) int sensordata address of the F/T force
    torque_limit_nm: np.ndarray  # (2, 7)
    q_rest_rad: np.ndarray  # (2, 7) posture of the null-space term
    ft_sensor_bias_n: np.ndarray  # (2, 3) the sensor model's constant bias
    ft_noise_std_n: float
    tool_mass_kg: float
    ft_filter_alpha: float
    nullspace_k_nm_per_rad: float
    nullspace_d_nm_s_per_rad: float
    ft_bias_estimate_n: np.ndarray  # (2, 3) state: estimated at start (sensor frame)
    ft_filtered_n: np.ndarray  # (2, 3) state: filtered, tool-gravity-free force
    jacobian: np.ndarray  # (2, 6, 7) state: the palm Jacobians of this tick
    null_projector: np.ndarray  # (2, 7, 7) state: N^T
    null_age: np.ndarray  # (2,) int state: ticks until the projector is refreshed
    platform_qadr: np.ndarray  # (2, 5) int, xi order
    platform_dadr: np.ndarray  # (2, 5) int
    platform_motor: np.ndarray  # (2, 5) int
    platform_foot: np.ndarray  # (2, 5) int: the foot's actuators
    platform_effort_limit: np.ndarray  # (5,)
    platform_wall_stiffness: np.ndarray  # (5,)
    platform_wall_start: np.ndarray  # (5,)
    object_body: int  # -1 without an object
    scale_adr: int
    scale_display_kg: float  # state: the scale's filtered display
    scale_alpha: float  # display filter per tick
    clock_s: float  # state: mjData.time, tracked as mj_step advances it
    t0_s: float  # mjData.time at the end of the F/T calibration (trial time 0)
    disturbance_n: np.ndarray  # (3,) the injected force on the object (world), if any
    disturbance_start_s: float  # it may begin at this trial time ...
    disturbance_trigger_z_m: float  # ... once the object's centre is above this height
    disturbance_duration_s: float  # ... and lasts this long (0: none)
    disturbance_t0_s: float  # state: when it began (NaN: not yet)
    # sensors' time stamps and injectable faults ([sim.faults], SensorFaultParams)
    ft_range_n: float  # a raw F/T sample beyond this is dropped by the driver (safety)
    ft_sample_t_s: np.ndarray  # (2,) state: trial time of each F/T's last accepted sample
    ft_fault_side: np.ndarray  # (2,) bool: the F/T faults act on this arm
    ft_spike_n: np.ndarray  # (3,) added to one raw sample ...
    ft_spike_t_s: float  # ... the first at or after this time (< 0: never)
    ft_spike_done: bool  # state
    ft_drift_n_per_s: np.ndarray  # (3,) raw bias drift from trial time 0
    ft_freeze_t_s: float  # the F/T stream repeats its last sample from then on (< 0: never)
    encoder_fault_side: np.ndarray  # (2,) bool: the glitch and drops act on this platform
    encoder_glitch: np.ndarray  # (5,) offset on one platform reading ...
    encoder_glitch_t_s: float  # ... the first at or after this time (< 0: never)
    encoder_glitch_done: bool  # state
    platform_drop_probability: float
    platform_dropped: np.ndarray  # (2,) bool: this tick's platform message is lost (drawn)
    platform_sample_t_s: np.ndarray  # (2,) state: trial time of each platform's last message


class TwinArrays(NamedTuple):
    """Everything the compiled ports read and write: views of MuJoCo's ``mjData`` and the
    devices' record (``dev[0]``, a :class:`DeviceState`)."""

    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    site_xpos: np.ndarray
    site_xmat: np.ndarray
    sensordata: np.ndarray
    xpos: np.ndarray
    xquat: np.ndarray
    xaxis: np.ndarray
    xanchor: np.ndarray
    xfrc_applied: np.ndarray
    disable_flags: np.ndarray  # (1,) int32 view of mjModel.opt.disableflags
    dev: np.recarray  # (1,) DeviceState


@jit
def palm_jacobian(tw: TwinArrays, i: int) -> None:
    """The palm Jacobian ``jacobian[i]`` (of the devices' record) of the serial hinge chain
    from the joint axes and anchors of the same forward pass as the site pose:
    J_p = a x (p - anchor), J_r = a (what mj_jacSite computes, in another summation order)."""
    dv = tw.dev[0]
    xaxis, xanchor, site_xpos, joint = tw.xaxis, tw.xanchor, tw.site_xpos, dv.arm_joint
    ps = dv.palm_site[i]
    J = dv.jacobian[i]
    for c in range(7):
        jn = joint[i, c]
        ax, ay, az = xaxis[jn, 0], xaxis[jn, 1], xaxis[jn, 2]
        dx = site_xpos[ps, 0] - xanchor[jn, 0]
        dy = site_xpos[ps, 1] - xanchor[jn, 1]
        dz = site_xpos[ps, 2] - xanchor[jn, 2]
        J[0, c] = ay * dz - az * dy
        J[1, c] = az * dx - ax * dz
        J[2, c] = ax * dy - ay * dx
        J[3, c], J[4, c], J[5, c] = ax, ay, az


@jit
def read_arm(tw: TwinArrays, i: int, ft_noise: np.ndarray, x: Sensed,
             joints_rad: np.ndarray) -> None:
    """Arm ``i``'s port read: palm pose and twist (world frame), the processed F/T sample
    F_R,m (raw + sensor bias (+ noise ``ft_noise`` (3,) standard normals), minus the tool's
    weight and the estimated bias, filtered ``F_f = (1 - a) F_f + a F`` once per tick, rotated
    into the world frame and signed as the force on the palm), the joint angles and speeds,
    and the sample's time stamp (``x.sample_t_s[i]``: that of the F/T sample, the older
    source). Like a driver, it drops a raw F/T sample beyond the sensor's range (the filter
    and the time stamp keep their last values). The injected faults of ``[sim.faults]`` act
    here: a spike, a bias drift, a frozen stream (no new sample, the stamp stops)."""
    dv = tw.dev[0]
    t = trial_time_s(tw)
    palm_jacobian(tw, i)
    J = dv.jacobian[i]
    qpos, qvel, qadr, dadr = tw.qpos, tw.qvel, dv.arm_qadr, dv.arm_dadr
    vel, angvel, pos = x.palm_velocity_m_s, x.palm_angvel_rad_s, x.palm_position_m
    site_xpos, site_xmat, sensordata = tw.site_xpos, tw.site_xmat, tw.sensordata
    qd = np.empty(7)
    jv = x.joint_velocity_rad_s
    for c in range(7):
        qd[c] = qvel[dadr[i, c]]
        jv[i, c] = qd[c]
        joints_rad[i, c] = qpos[qadr[i, c]]
    x.joints_known = True
    for r in range(6):
        s = 0.0
        for c in range(7):
            s += J[r, c] * qd[c]
        if r < 3:
            vel[i, r] = s
        else:
            angvel[i, r - 3] = s
    ps = dv.palm_site[i]
    for r in range(3):
        pos[i, r] = site_xpos[ps, r]
    native.mat_to_quat(x.palm_quat_wxyz[i], site_xmat, ps)
    fs, fa = dv.ft_site[i], dv.ft_force_adr[i]
    mg = -GRAVITY_M_S2 * dv.tool_mass_kg
    alpha = dv.ft_filter_alpha
    noise_std = dv.ft_noise_std_n
    bias, bias_est = dv.ft_sensor_bias_n, dv.ft_bias_estimate_n
    filt = dv.ft_filtered_n[i]
    faulty = dv.ft_fault_side[i]
    if faulty and 0.0 <= dv.ft_freeze_t_s <= t:
        x.sample_t_s[i] = dv.ft_sample_t_s[i]
        return  # frozen: the last sample again (the processed force as it was)
    spike = faulty and not dv.ft_spike_done and 0.0 <= dv.ft_spike_t_s <= t
    raw = np.empty(3)
    for r in range(3):
        raw[r] = sensordata[fa + r] + bias[i, r]
        if noise_std > 0:
            raw[r] += noise_std * ft_noise[r]
        if faulty:
            raw[r] += dv.ft_drift_n_per_s[r] * max(t, 0.0)
            if spike:
                raw[r] += dv.ft_spike_n[r]
    if spike and (i == 1 or not dv.ft_fault_side[1]):
        dv.ft_spike_done = True  # one sample (of each faulty sensor)
    if math.sqrt(raw[0] ** 2 + raw[1] ** 2 + raw[2] ** 2) > dv.ft_range_n:
        x.sample_t_s[i] = dv.ft_sample_t_s[i]
        return  # beyond the sensor's range: not a measurement, dropped
    for r in range(3):
        g_sensor = site_xmat[fs, 6 + r] * mg  # R^T (0, 0, -m g)
        filt[r] = (1.0 - alpha) * filt[r] + alpha * (raw[r] + g_sensor - bias_est[i, r])
    dv.ft_sample_t_s[i] = t
    x.sample_t_s[i] = t
    force = x.palm_force_n
    for r in range(3):
        force[i, r] = -(site_xmat[fs, 3 * r] * filt[0] + site_xmat[fs, 3 * r + 1] * filt[1]
                        + site_xmat[fs, 3 * r + 2] * filt[2])


@jit
def command_arm(tw: TwinArrays, i: int, force_n: np.ndarray, torque_nm: np.ndarray,
                joints_rad: np.ndarray) -> None:
    """Arm ``i``'s port write: tau = J^T W (§2.1) plus a null-space posture term, clipped to
    the torque limits. Posture term (ours): N^T (K (q_rest - q) - D qdot) with N = I - J^+ J
    and the damped pseudo-inverse J^+ = J^T (J J^T + 1e-4 I)^-1, so the redundant elbow
    neither drifts nor disturbs the palm wrench. ``joints_rad`` (2, 7) are this tick's
    angles; the Jacobian is the one of this tick's read."""
    dv = tw.dev[0]
    J = dv.jacobian[i]
    null_age, projector = dv.null_age, dv.null_projector
    if null_age[i] <= 0:
        jjt = J @ J.T
        for r in range(6):
            jjt[r, r] += PINV_DAMPING
        pinv = J.T @ np.linalg.inv(jjt)
        copy2(projector[i], np.eye(7) - J.T @ pinv.T)
        null_age[i] = NULLSPACE_REFRESH_TICKS
    null_age[i] -= 1
    N = projector[i]
    qvel, dadr, q_rest = tw.qvel, dv.arm_dadr, dv.q_rest_rad
    ctrl, act, limit = tw.ctrl, dv.arm_actuator, dv.torque_limit_nm
    k_ns, d_ns = dv.nullspace_k_nm_per_rad, dv.nullspace_d_nm_s_per_rad
    posture = np.empty(7)
    for c in range(7):
        posture[c] = k_ns * (q_rest[i, c] - joints_rad[i, c]) - d_ns * qvel[dadr[i, c]]
    for c in range(7):
        tau = 0.0
        for r in range(3):
            tau += J[r, c] * force_n[r] + J[3 + r, c] * torque_nm[r]
        for k in range(7):
            tau += N[c, k] * posture[k]
        lim = limit[i, c]
        ctrl[act[i, c]] = min(max(tau, -lim), lim)


@jit
def read_platforms(tw: TwinArrays, x: Sensed) -> None:
    """Both platforms' port read: xi and xi_dot (x, y, pitch, roll, yaw; m, rad) and their
    time stamps (``x.sample_t_s[2 + i]``). Injected faults: a lost message (``x`` keeps the
    last one, with its stamp) and a one-sample encoder glitch."""
    dv = tw.dev[0]
    t = trial_time_s(tw)
    qpos, qvel, qadr, dadr = tw.qpos, tw.qvel, dv.platform_qadr, dv.platform_dadr
    xi, xi_dot = x.xi, x.xi_dot
    glitch = not dv.encoder_glitch_done and 0.0 <= dv.encoder_glitch_t_s <= t
    for i in range(2):
        faulty = dv.encoder_fault_side[i]
        if faulty and dv.platform_dropped[i]:
            x.sample_t_s[2 + i] = dv.platform_sample_t_s[i]
            continue
        for r in range(5):
            xi[i, r] = qpos[qadr[i, r]]
            xi_dot[i, r] = qvel[dadr[i, r]]
            if faulty and glitch:
                xi[i, r] += dv.encoder_glitch[r]
        dv.platform_sample_t_s[i] = t
        x.sample_t_s[2 + i] = t
    if glitch:
        dv.encoder_glitch_done = True


@jit
def command_platform(tw: TwinArrays, i: int, xi: np.ndarray, tau_nm: np.ndarray) -> None:
    """Platform ``i``'s port write: tau_M,c plus the firmware's virtual walls near the joint
    limits (``xi`` (5,) the pose they act on), clipped to the motors' effort limits."""
    dv = tw.dev[0]
    start, stiffness, effort = (dv.platform_wall_start, dv.platform_wall_stiffness,
                                dv.platform_effort_limit)
    ctrl, motor = tw.ctrl, dv.platform_motor
    for r in range(5):
        xv = xi[r]
        over = abs(xv) - start[r]
        sign = 1.0 if xv > 0 else (-1.0 if xv < 0 else 0.0)
        wall = -sign * stiffness[r] * over if over > 0 else 0.0
        lim = effort[r]
        ctrl[motor[i, r]] = min(max(tau_nm[r] + wall, -lim), lim)


@jit
def apply_feet(tw: TwinArrays, foot: np.ndarray) -> None:
    """The operator's forces (x, y: N) and torques (pitch, roll, yaw: N·m) on the platform
    joints (2, 5); a non-finite value counts as 0 (and is written back as 0)."""
    dv = tw.dev[0]
    ctrl, actuator = tw.ctrl, dv.platform_foot
    for i in range(2):
        for r in range(5):
            if not math.isfinite(foot[i, r]):
                foot[i, r] = 0.0
            ctrl[actuator[i, r]] = foot[i, r]


@jit
def apply_object_wrench(tw: TwinArrays, wrench: np.ndarray) -> None:
    """The hands' force (N) and torque (N·m) on the object, world frame, at its centre of
    mass; a non-finite value counts as 0. The injected disturbance (``sim.disturbance_*``)
    adds its force while it acts."""
    dv = tw.dev[0]
    obj = dv.object_body
    if obj >= 0:
        xfrc = tw.xfrc_applied
        for r in range(6):
            xfrc[obj, r] = wrench[r] if math.isfinite(wrench[r]) else 0.0
        if dv.disturbance_duration_s > 0:
            t = trial_time_s(tw)
            if math.isnan(dv.disturbance_t0_s) and t >= dv.disturbance_start_s and \
                    tw.xpos[obj, 2] > dv.disturbance_trigger_z_m:
                dv.disturbance_t0_s = t
            if t - dv.disturbance_t0_s < dv.disturbance_duration_s:  # False while NaN
                for r in range(3):
                    xfrc[obj, r] += dv.disturbance_n[r]


@jit
def step_physics(tw: TwinArrays) -> None:
    """One control period: ``substeps`` mj_step calls with the controls held, then the scale's
    display filter. With ``lazy_sensors`` the sensors (the F/T sensors' extra
    post-constraint pass, the scale) are computed only on the last step, the only one whose
    readings a control tick uses; sensors never act on the dynamics, so the trajectory is the
    same (tested)."""
    dv = tw.dev[0]
    flags = tw.disable_flags
    base = flags[0]
    n, lazy, dt = dv.substeps, dv.lazy_sensors, dv.physics_dt_s
    model, data = dv.model_ptr, dv.data_ptr
    for s in range(n):
        if lazy:
            flags[0] = base if s == n - 1 else base | SENSOR_OFF
        native.mj_step(model, data)
        dv.clock_s += dt  # what mj_step does to mjData.time
    flags[0] = base
    raw = tw.sensordata[dv.scale_adr] / GRAVITY_M_S2
    dv.scale_display_kg += dv.scale_alpha * (raw - dv.scale_display_kg)


@jit
def trial_time_s(tw: TwinArrays) -> float:
    """Trial time (s): zero once the F/T bias calibration is done."""
    dv = tw.dev[0]
    return dv.clock_s - dv.t0_s
