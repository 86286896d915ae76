"""Between the strategy's records and the ROS 2 messages of :mod:`fourarm.bridge.link`.

The devices' state fills one :class:`fourarm.strategies.state.Sensed` record; the commands
fill the command fields of one :class:`~fourarm.strategies.state.TickOutput`. Every float
travels as a float64, so a value arrives bit for bit as it left. Nothing from the wire is
trusted: :func:`check` says why a message cannot be used (wrong lengths, unknown joint names,
oversized, a non-finite command) and the receiver drops and counts it. A non-finite *reading*
is not dropped here: the strategy's own checks hold on it
(:func:`fourarm.strategies.safety.check_inputs`), as they do on the twin.

Frames: positions, twists and wrenches in the world frame (the right robot's base frame);
quaternions on the wire are ROS's (x, y, z, w), in the records (w, x, y, z).
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.bridge import link
from fourarm.bridge import messages as m
from fourarm.sim.log_schema import DEVICE_COLUMNS

PLATFORM_JOINTS = ("x", "y", "pitch", "roll", "yaw")
MAX_NAME_CHARS = 64  # a joint name longer than this is not one of ours
MAX_SEQUENCE = 64  # no sequence of ours is longer: anything beyond is oversized


def arm_joint_names(side: str) -> list[str]:
    return [f"lwr_{side}_a{k}" for k in range(1, 8)]


def platform_joint_names(side: str) -> list[str]:
    return [f"platform_{side}_{j}" for j in PLATFORM_JOINTS]


def _header(t_s: float, frame: str) -> m.Header:
    return m.Header(m.stamp(t_s), frame)


def _vec(v) -> m.Vector3:
    return m.Vector3(float(v[0]), float(v[1]), float(v[2]))


# ---------------------------------------------------------------------- validation


def _joint_state_problem(msg: m.JointState, names: list[str], need_velocity: bool,
                         need_effort: bool) -> str:
    n = len(names)
    for what in ("name", "position", "velocity", "effort"):
        if len(getattr(msg, what)) > MAX_SEQUENCE:
            return f"oversized {what} ({len(getattr(msg, what))} entries)"
    if msg.name and list(msg.name) != names:
        return f"joint names {list(msg.name)[:3]}... are not {names[0]}..{names[-1]}"
    if need_effort:
        if len(msg.effort) != n:
            return f"effort has {len(msg.effort)} entries, expected {n}"
        if not all(math.isfinite(v) for v in msg.effort):
            return "a non-finite effort"
        return ""
    if len(msg.position) != n:
        return f"position has {len(msg.position)} entries, expected {n}"
    if need_velocity and len(msg.velocity) != n:
        return f"velocity has {len(msg.velocity)} entries, expected {n}"
    return ""


def check(topic: str, msg) -> str:
    """'' when ``msg`` on ``topic`` can be used, else why not (it is then dropped)."""
    if len(msg.header.frame_id) > MAX_NAME_CHARS:
        return "oversized frame_id"
    side = "left" if "/left/" in topic else "right"
    if topic.endswith("arm/joint_states"):
        return _joint_state_problem(msg, arm_joint_names(side), True, False)
    if topic.endswith("platform/joint_states"):
        return _joint_state_problem(msg, platform_joint_names(side), True, False)
    if topic.endswith("platform/effort_command"):
        return _joint_state_problem(msg, platform_joint_names(side), False, True)
    if topic.endswith("arm/wrench_command"):
        w = msg.wrench
        values = (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z)
        return "" if all(math.isfinite(v) for v in values) else "a non-finite wrench"
    if isinstance(msg, m.Step):
        if len(msg.sample_t_s) not in (0, 4) or len(msg.energy_j) not in (0, 2):
            return "sample_t_s needs 4 entries and energy_j 2 (or none)"
        if not all(math.isfinite(v) for v in msg.energy_j):
            return "a non-finite energy packet"
        return ""
    if isinstance(msg, m.LogRow):
        return "" if len(msg.values) == len(DEVICE_COLUMNS) else \
            f"values has {len(msg.values)} entries, expected {len(DEVICE_COLUMNS)}"
    return ""


# ---------------------------------------------------------------------- devices -> controller


def state_messages(x, effort: np.ndarray, tick: int, done: bool = False,
                   clock_offset_s: float = 0.0) -> dict:
    """The devices' messages of one tick from the Sensed record ``x`` (as the ports read
    it) and the torque the platform motors apply now (``effort`` (2, 5)). Header stamps are
    the sample times plus ``clock_offset_s``: 0 gives the trial time (simulated time, as ROS's
    ``/clock`` in lockstep), the wall clock's offset gives ROS time (realtime, as drivers
    stamp); the ``step`` message always holds the exact trial times."""
    msgs = {}
    for i, side in enumerate(link.SIDES):
        t_arm = float(x.sample_t_s[i]) + clock_offset_s
        t_plat = float(x.sample_t_s[2 + i]) + clock_offset_s
        q = x.palm_quat_wxyz[i]
        msgs[link.side_topic(side, "arm/joint_states")] = m.JointState(
            _header(t_arm, f"lwr_{side}"), arm_joint_names(side),
            x.joint_position_rad[i].tolist(), x.joint_velocity_rad_s[i].tolist(), [])
        msgs[link.side_topic(side, "arm/palm_pose")] = m.PoseStamped(
            _header(t_arm, "world"), m.Pose(m.Point(*map(float, x.palm_position_m[i])),
                                             m.Quaternion(float(q[1]), float(q[2]),
                                                          float(q[3]), float(q[0]))))
        msgs[link.side_topic(side, "arm/palm_twist")] = m.TwistStamped(
            _header(t_arm, "world"), m.Twist(_vec(x.palm_velocity_m_s[i]),
                                              _vec(x.palm_angvel_rad_s[i])))
        msgs[link.side_topic(side, "arm/wrench")] = m.WrenchStamped(
            _header(t_arm, "world"), m.Wrench(_vec(x.palm_force_n[i]), m.Vector3()))
        msgs[link.side_topic(side, "platform/joint_states")] = m.JointState(
            _header(t_plat, f"platform_{side}"), platform_joint_names(side),
            x.xi[i].tolist(), x.xi_dot[i].tolist(), effort[i].tolist())
    msgs[link.DEVICE_STEP[0]] = m.Step(
        _header(float(x.t_s) + clock_offset_s, "world"), tick, float(x.t_s), x.sample_t_s.tolist(),
        x.energy_in_j.tolist(), 0, done)
    return msgs


def read_state(msgs: dict, x) -> None:
    """Fill the Sensed record ``x`` from one tick's checked device messages."""
    for i, side in enumerate(link.SIDES):
        js = msgs[link.side_topic(side, "arm/joint_states")]
        x.joint_position_rad[i] = js.position
        x.joint_velocity_rad_s[i] = js.velocity
        pose = msgs[link.side_topic(side, "arm/palm_pose")].pose
        p, o = pose.position, pose.orientation
        x.palm_position_m[i] = (p.x, p.y, p.z)
        x.palm_quat_wxyz[i] = (o.w, o.x, o.y, o.z)
        tw = msgs[link.side_topic(side, "arm/palm_twist")].twist
        x.palm_velocity_m_s[i] = (tw.linear.x, tw.linear.y, tw.linear.z)
        x.palm_angvel_rad_s[i] = (tw.angular.x, tw.angular.y, tw.angular.z)
        f = msgs[link.side_topic(side, "arm/wrench")].wrench.force
        x.palm_force_n[i] = (f.x, f.y, f.z)
        ps = msgs[link.side_topic(side, "platform/joint_states")]
        x.xi[i] = ps.position
        x.xi_dot[i] = ps.velocity
    x.joints_known = True
    step = msgs[link.DEVICE_STEP[0]]
    x.t_s = step.t_s
    x.sample_t_s[:] = step.sample_t_s if step.sample_t_s else step.t_s
    x.energy_in_j[:] = step.energy_j if step.energy_j else 0.0


# ---------------------------------------------------------------------- controller -> devices


def command_messages(out, mode: int, tick: int, t_s: float, done: bool = False) -> dict:
    """The controller's messages answering the devices' tick ``tick`` (trial time ``t_s``):
    the wrench of eqs. 3-4, the desired twist (for logging), tau_M,c of eq. 6, the robots'
    energy packets and the mode."""
    msgs = {}
    for i, side in enumerate(link.SIDES):
        msgs[link.side_topic(side, "arm/wrench_command")] = m.WrenchStamped(
            _header(t_s, "world"), m.Wrench(_vec(out.force_control_n[i]),
                                             _vec(out.torque_control_nm[i])))
        msgs[link.side_topic(side, "arm/twist_desired")] = m.TwistStamped(
            _header(t_s, "world"), m.Twist(_vec(out.palm_velocity_desired_m_s[i]),
                                            _vec(out.palm_angvel_desired_rad_s[i])))
        msgs[link.side_topic(side, "platform/effort_command")] = m.JointState(
            _header(t_s, f"platform_{side}"), platform_joint_names(side), [], [],
            out.platform_torque_command[i].tolist())
    msgs[link.CONTROLLER_STEP[0]] = m.Step(_header(t_s, "world"), tick, t_s, [],
                                           out.energy_out_j.tolist(), int(mode), done)
    return msgs


def read_commands(msgs: dict, out) -> int:
    """Fill the command fields of the TickOutput record ``out`` (wrench, platform torques,
    energy packets) from checked controller messages; returns the controller's mode."""
    for i, side in enumerate(link.SIDES):
        w = msgs[link.side_topic(side, "arm/wrench_command")].wrench
        out.force_control_n[i] = (w.force.x, w.force.y, w.force.z)
        out.torque_control_nm[i] = (w.torque.x, w.torque.y, w.torque.z)
        out.platform_torque_command[i] = msgs[
            link.side_topic(side, "platform/effort_command")].effort
    step = msgs[link.CONTROLLER_STEP[0]]
    out.energy_out_j[:] = step.energy_j if step.energy_j else 0.0
    return int(step.mode)
