"""ROS 2 message types on the wire, without ROS: IDL structs with ROS 2's type names
(``<pkg>::msg::dds_::<Type>_``) so that an existing ROS 2 graph (rmw_cyclonedds or any RTPS
implementation) sees the same types, and a pure-Python reader/writer needs nothing installed
but the ``cyclonedds`` wheel. Field names and order follow the ROS 2 ``.msg`` definitions
(``MSGDEFS`` holds them for MCAP files).
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32, uint64


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


@dataclass
class Wrench(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    force: Vector3 = field(default_factory=Vector3)
    torque: Vector3 = field(default_factory=Vector3)


@dataclass
class WrenchStamped(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    header: Header = field(default_factory=Header)
    wrench: Wrench = field(default_factory=Wrench)


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class Step(IdlStruct, typename="fourarm_msgs::msg::dds_::Step_"):
    """Ours: one control step's clock and energy port, where no ROS type fits. The devices
    send it after a tick's state, the controller after its commands (the last message of each
    side's tick). ``t_s`` is the exact trial time (the header stamp is it rounded to ns, which
    would break a bit-for-bit replay); ``sample_t_s`` when each source was sampled (arm L, R,
    platform L, R; s); ``energy_j`` the energy packets for the other side's tanks (L, R; J);
    ``mode`` the controller's mode of Figure 4 (the mode display; the devices send 0);
    ``done``: the sender ends the trial after this step (the participant is done)."""

    header: Header = field(default_factory=Header)
    tick: uint64 = 0
    t_s: float64 = 0.0
    sample_t_s: sequence[float64] = field(default_factory=list)
    energy_j: sequence[float64] = field(default_factory=list)
    mode: int32 = 0
    done: bool = False


@dataclass
class LogRow(IdlStruct, typename="fourarm_msgs::msg::dds_::LogRow_"):
    """Ours: what only the stand-in knows of one log row (the object, the scale, the
    operator's hands and feet, the platforms as they are): ``values`` are the columns
    ``fourarm.sim.log_schema.DEVICE_COLUMNS``, in that order, of tick ``tick``. A lab's
    motion capture and scale nodes would publish the same."""

    header: Header = field(default_factory=Header)
    tick: uint64 = 0
    values: sequence[float64] = field(default_factory=list)
    done: bool = False


MESSAGE_TYPES = (Time, Header, Vector3, Point, Quaternion, Pose, PoseStamped, Twist,
                 TwistStamped, Wrench, WrenchStamped, JointState, Step, LogRow)


def stamp(t_s: float) -> Time:
    """A ROS time from seconds (trial time)."""
    sec = int(t_s // 1)
    return Time(sec=sec, nanosec=int(round((t_s - sec) * 1e9)) % 1_000_000_000)


def seconds(t: Time) -> float:
    return t.sec + t.nanosec * 1e-9


# ROS 2 message definitions (the .msg files, dependencies after a line of '='), as MCAP
# schemas with encoding ros2msg (Foxglove and ros2 bag read them)
_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_VECTOR3 = "float64 x\nfloat64 y\nfloat64 z\n"


def _defs(main: str, *deps: tuple[str, str]) -> str:
    text = main
    for name, body in deps:
        text += "=" * 80 + f"\nMSG: {name}\n{body}"
    return text


MSGDEFS = {
    "sensor_msgs/msg/JointState": _defs(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort\n", ("std_msgs/Header", _HEADER), ("builtin_interfaces/Time", _TIME)),
    "geometry_msgs/msg/WrenchStamped": _defs(
        "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n",
        ("std_msgs/Header", _HEADER), ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Wrench", "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n"),
        ("geometry_msgs/Vector3", _VECTOR3)),
    "geometry_msgs/msg/PoseStamped": _defs(
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
        ("std_msgs/Header", _HEADER), ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Pose", "geometry_msgs/Point position\ngeometry_msgs/Quaternion "
         "orientation\n"),
        ("geometry_msgs/Point", _VECTOR3),
        ("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n")),
    "fourarm_msgs/msg/Step": _defs(
        "std_msgs/Header header\nuint64 tick\nfloat64 t_s\nfloat64[] sample_t_s\n"
        "float64[] energy_j\nint32 mode\nbool done\n",
        ("std_msgs/Header", _HEADER), ("builtin_interfaces/Time", _TIME)),
    "fourarm_msgs/msg/LogRow": _defs(
        "std_msgs/Header header\nuint64 tick\nfloat64[] values\nbool done\n",
        ("std_msgs/Header", _HEADER), ("builtin_interfaces/Time", _TIME)),
    "geometry_msgs/msg/TwistStamped": _defs(
        "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
        ("std_msgs/Header", _HEADER), ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Twist", "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 "
         "angular\n"),
        ("geometry_msgs/Vector3", _VECTOR3)),
}
