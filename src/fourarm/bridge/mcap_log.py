"""A trial as an MCAP file with ROS 2 schemas (``mcap`` + ``mcap-ros2-support``), so that
Foxglove and ``ros2 bag`` open it. The Parquet log stays the primary record; this is a view of
it, one message per control tick and topic, stamped with the trial time.

Topics (``<side>`` = left, right; frame ``world`` = the right robot's base frame):

- ``/fourarm/<side>/arm/palm_pose``: geometry_msgs/msg/PoseStamped from ``x_*`` and
  ``zo_*`` (orientation: the shortest rotation from +z to the palm normal);
- ``/fourarm/<side>/arm/palm_twist``: geometry_msgs/msg/TwistStamped from ``v_*``, ``w_*``;
- ``/fourarm/<side>/arm/wrench_command``: geometry_msgs/msg/WrenchStamped from ``fc_*``,
  ``tc_*``;
- ``/fourarm/<side>/arm/joint_states``: sensor_msgs/msg/JointState from ``q_*``;
- ``/fourarm/<side>/platform/joint_states``: sensor_msgs/msg/JointState from ``xi_*``,
  ``xid_*`` and ``tau_m_*`` (effort).

The names are those of the live bridge (:mod:`fourarm.bridge.link`), so a recording and a
running set-up look the same in Foxglove.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fourarm.bridge.codec import arm_joint_names, platform_joint_names
from fourarm.bridge.messages import MSGDEFS, stamp
from fourarm.sim.log_schema import SIDES

TOPICS = ("arm/palm_pose", "arm/palm_twist", "arm/wrench_command", "arm/joint_states",
          "platform/joint_states")


def _header(t_s: float, frame: str) -> dict:
    """A std_msgs/Header as the ROS 2 serializer takes it (the stamp of
    :func:`fourarm.bridge.messages.stamp`)."""
    st = stamp(t_s)
    return {"stamp": {"sec": st.sec, "nanosec": st.nanosec}, "frame_id": frame}


def _quat_from_normal(n: np.ndarray) -> dict:
    """The shortest rotation taking +z to the unit vector ``n`` (x, y, z, w)."""
    z = np.array((0.0, 0.0, 1.0))
    n = n / (np.linalg.norm(n) or 1.0)
    axis = np.cross(z, n)
    w = 1.0 + float(z @ n)
    q = np.array((*axis, w))
    if np.linalg.norm(q) < 1e-9:  # opposite: a half turn about x
        q = np.array((1.0, 0.0, 0.0, 0.0))
    q = q / np.linalg.norm(q)
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}


def write_mcap(log: dict, path: Path) -> int:
    """The trial ``log`` (columns of ``fourarm.sim.log_schema``) as ``path``; returns the
    number of messages written."""
    from mcap_ros2.writer import Writer

    def col(name):
        return np.asarray(log[name], dtype=float)

    t = col("t_s")
    n = len(t)
    tmp = Path(path).with_name(Path(path).name + ".tmp")
    count = 0
    with open(tmp, "wb") as f:
        w = Writer(f)
        schemas = {k: w.register_msgdef(k, v) for k, v in MSGDEFS.items()}
        for side in SIDES:
            x = np.array([col(f"x_{side}_{a}") for a in "xyz"]).T
            zo = np.array([col(f"zo_{side}_{a}") for a in "xyz"]).T
            v = np.array([col(f"v_{side}_{a}") for a in "xyz"]).T
            om = np.array([col(f"w_{side}_{a}") for a in "xyz"]).T
            fc = np.array([col(f"fc_{side}_{a}") for a in "xyz"]).T
            tc = np.array([col(f"tc_{side}_{a}") for a in "xyz"]).T
            q = np.array([col(f"q_{side}_{k}") for k in range(1, 8)]).T
            xi = np.array([col(f"xi_{side}_{k}") for k in range(1, 6)]).T
            xid = np.array([col(f"xid_{side}_{k}") for k in range(1, 6)]).T
            tau = np.array([col(f"tau_m_{side}_{k}") for k in range(1, 6)]).T
            arm_joints = arm_joint_names(side)
            plat_joints = platform_joint_names(side)
            base = f"/fourarm/{side}/"
            for k in range(n):
                ns = int(round(t[k] * 1e9))
                hw = _header(float(t[k]), "world")

                def vec(a, kk=k):
                    return {"x": float(a[kk, 0]), "y": float(a[kk, 1]), "z": float(a[kk, 2])}

                msgs = (
                    ("arm/palm_pose", "geometry_msgs/msg/PoseStamped",
                     {"header": hw, "pose": {"position": vec(x),
                                             "orientation": _quat_from_normal(zo[k])}}),
                    ("arm/palm_twist", "geometry_msgs/msg/TwistStamped",
                     {"header": hw, "twist": {"linear": vec(v), "angular": vec(om)}}),
                    ("arm/wrench_command", "geometry_msgs/msg/WrenchStamped",
                     {"header": hw, "wrench": {"force": vec(fc), "torque": vec(tc)}}),
                    ("arm/joint_states", "sensor_msgs/msg/JointState",
                     {"header": _header(float(t[k]), f"lwr_{side}"), "name": arm_joints,
                      "position": q[k].tolist(), "velocity": [], "effort": []}),
                    ("platform/joint_states", "sensor_msgs/msg/JointState",
                     {"header": _header(float(t[k]), f"platform_{side}"),
                      "name": plat_joints, "position": xi[k].tolist(),
                      "velocity": xid[k].tolist(), "effort": tau[k].tolist()}),
                )
                for topic, kind, msg in msgs:
                    w.write_message(base + topic, schemas[kind], msg, log_time=ns,
                                    publish_time=ns)
                    count += 1
        w.finish()
    tmp.replace(path)
    return count
