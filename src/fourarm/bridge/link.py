"""The bridge's topics, their QoS, and the two ends of the link (issue 15).

Every topic, its ROS 2 type and who publishes it is listed once here (``TOPICS``);
``docs/interfaces.md`` documents them. ``<side>`` is ``left`` or ``right``; the DDS names carry
ROS 2's ``rt/`` prefix (:func:`fourarm.bridge.dds.ros_topic`).

QoS (both modes volatile, like ROS 2's defaults):

- **lockstep**: reliable, keep all. Every message is used exactly once: the devices wait for
  the controller's commands before they step, the controller for the devices' state.
- **realtime**: the state and the commands best effort, keep last 1 (ROS 2's sensor-data
  profile, with depth 1): only the newest sample matters; a late one is replaced, never
  queued. The two ``step`` topics reliable, keep last 1 (the end of a trial must arrive), the
  devices' ``log_row`` reliable, keep all (a log, not a control signal: none may be lost).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from fourarm.bridge import messages as m
from fourarm.bridge.dds import participant, ros_topic
from fourarm.errors import FourArmError

SIDES = ("left", "right")
MODES = ("lockstep", "realtime")

# topic suffix under /fourarm/<side>/, type, publisher
ARM_STATE = (("arm/joint_states", m.JointState), ("arm/palm_pose", m.PoseStamped),
             ("arm/palm_twist", m.TwistStamped), ("arm/wrench", m.WrenchStamped))
PLATFORM_STATE = (("platform/joint_states", m.JointState),)
COMMANDS = (("arm/wrench_command", m.WrenchStamped), ("arm/twist_desired", m.TwistStamped),
            ("platform/effort_command", m.JointState))
DEVICE_STEP = ("/fourarm/devices/step", m.Step)
DEVICE_LOG = ("/fourarm/devices/log_row", m.LogRow)
CONTROLLER_STEP = ("/fourarm/controller/step", m.Step)


def side_topic(side: str, suffix: str) -> str:
    return f"/fourarm/{side}/{suffix}"


def state_topics() -> list[tuple[str, type]]:
    """The devices' per-tick state, in the order the controller reads it."""
    return [(side_topic(s, suf), t) for s in SIDES for suf, t in ARM_STATE + PLATFORM_STATE]


def command_topics() -> list[tuple[str, type]]:
    return [(side_topic(s, suf), t) for s in SIDES for suf, t in COMMANDS]


TOPICS = (  # (name, ROS 2 type, publisher, rate) for the documentation and the tests
    *((n, t, "devices", "every tick") for n, t in state_topics()),
    (*DEVICE_STEP, "devices", "every tick, after the state"),
    (*DEVICE_LOG, "devices", "every tick, after the commands were applied"),
    *((n, t, "controller", "every tick") for n, t in command_topics()),
    (*CONTROLLER_STEP, "controller", "every tick, after the commands; last with done=true"),
)


def _ros_type(kind: type) -> str:
    """``sensor_msgs::msg::dds_::JointState_`` -> ``sensor_msgs/msg/JointState``."""
    pkg, _, _, name = kind.__idl_typename__.split("::")
    return f"{pkg}/msg/{name.rstrip('_')}"


def markdown_table() -> str:
    """The topics as the table of ``docs/interfaces.md`` (a test keeps it up to date)."""
    lines = ["| topic (DDS name `rt/…`) | type | publisher | when |", "| --- | --- | --- | --- |"]
    lines += [f"| `{n}` | `{_ros_type(t)}` | {who} | {when} |" for n, t, who, when in TOPICS]
    return "\n".join(lines) + "\n"


def qos(mode: str, topic: str = ""):
    """The QoS of ``topic`` in ``mode`` (see the module docstring)."""
    from cyclonedds.core import Policy, Qos

    reliable = Policy.Reliability.Reliable(max_blocking_time=1_000_000_000)
    if mode == "lockstep" or topic == DEVICE_LOG[0]:
        return Qos(reliable, Policy.History.KeepAll, Policy.Durability.Volatile)
    if topic in (DEVICE_STEP[0], CONTROLLER_STEP[0]):
        return Qos(reliable, Policy.History.KeepLast(1), Policy.Durability.Volatile)
    return Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1),
               Policy.Durability.Volatile)


class LinkError(FourArmError, RuntimeError):
    """The other end did not come, or went away."""


@dataclass
class Link:
    """One end of the bridge: writers for what it publishes, readers for what it takes, and
    the count of messages it dropped as malformed. ``readers``/``writers`` map topic names
    to DDS entities."""

    dp: object
    mode: str
    readers: dict = field(default_factory=dict)
    writers: dict = field(default_factory=dict)
    dropped: dict = field(default_factory=dict)  # topic -> count of malformed messages
    _waitsets: dict = field(default_factory=dict)

    @classmethod
    def open(cls, mode: str, publish, take, domain_id: int = 0, interface: str = "lo"):
        """A participant on ``domain_id`` limited to ``interface`` with writers for the
        ``(name, type)`` pairs ``publish`` and readers for ``take``."""
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        if mode not in MODES:
            raise LinkError(f"--bridge {mode!r}: expected one of {', '.join(MODES)}")
        dp = participant(domain_id, interface)
        link = cls(dp, mode)
        for name, kind in publish:
            q = qos(mode, name)
            link.writers[name] = DataWriter(dp, Topic(dp, ros_topic(name), kind, qos=q), qos=q)
        for name, kind in take:
            q = qos(mode, name)
            link.readers[name] = DataReader(dp, Topic(dp, ros_topic(name), kind, qos=q), qos=q)
        return link

    def wait_matched(self, timeout_s: float, what: str) -> None:
        """Until every writer has a reader and every reader a writer (a message written
        before that would be lost), or LinkError after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if all(w.get_publication_matched_status().current_count > 0
                   for w in self.writers.values()) and all(
                    r.get_subscription_matched_status().current_count > 0
                    for r in self.readers.values()):
                return
            time.sleep(0.01)
        missing = [n for n, w in self.writers.items()
                   if w.get_publication_matched_status().current_count == 0]
        missing += [n for n, r in self.readers.items()
                    if r.get_subscription_matched_status().current_count == 0]
        raise LinkError(f"no {what} after {timeout_s:.0f} s (unmatched: "
                        f"{', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''})")

    def publish(self, name: str, msg) -> None:
        self.writers[name].write(msg)

    def take_one(self, name: str, newest: bool = False, check=None):
        """The oldest waiting sample of ``name`` (the newest with ``newest``), or None. A
        sample that does not deserialize, or that ``check(name, msg)`` finds unusable (a
        non-empty reason), is dropped and counted."""
        from cyclonedds.internal import InvalidSample

        reader = self.readers[name]
        best = None
        while True:
            try:
                got = reader.take(1)
            except Exception:  # noqa: BLE001 - malformed CDR: dropped, counted, not trusted
                self.count_dropped(name)
                continue
            if not got:
                return best
            msg = got[0]
            if isinstance(msg, InvalidSample):  # a writer's state change, not data
                continue
            if check is not None and check(name, msg):
                self.count_dropped(name)
                continue
            if not newest:
                return msg
            best = msg

    def gather(self, names, timeout_s: float, newest: bool = False, check=None,
               stop=None, complete=None) -> dict:
        """One usable sample of each topic of ``names`` (the oldest waiting, or the newest),
        waiting up to ``timeout_s``; returns what it has then (maybe fewer). ``stop(got)``
        ends the wait early when it returns True; ``complete(got)`` says when what it has is
        enough (default: a sample of every topic)."""
        waitset = self._waitset_for(tuple(names))
        got: dict = {}
        deadline = time.monotonic() + timeout_s
        while True:
            for n in names:
                if n not in got or newest:
                    msg = self.take_one(n, newest, check)
                    if msg is not None:
                        got[n] = msg
            done = complete(got) if complete is not None else len(got) == len(names)
            if done or (stop is not None and stop(got)):
                return got
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return got
            waitset.wait(int(min(remaining, 0.002) * 1e9))

    def wait(self, names, timeout_s: float) -> None:
        """Until a sample of one of ``names`` waits (or ``timeout_s``), taking nothing."""
        self._waitset_for(tuple(names)).wait(int(max(timeout_s, 0.0) * 1e9))

    def _waitset_for(self, names: tuple):
        """A WaitSet on the readers of ``names`` (one per set of names, kept)."""
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet

        ws = self._waitsets.get(names)
        if ws is None:
            ws = self._waitsets[names] = WaitSet(self.dp)
            for n in names:
                ws.attach(ReadCondition(self.readers[n],
                                        SampleState.Any | ViewState.Any | InstanceState.Any))
        return ws

    def count_dropped(self, name: str) -> None:
        self.dropped[name] = self.dropped.get(name, 0) + 1

    def close(self) -> None:
        self.readers.clear()
        self.writers.clear()
        self._waitsets.clear()
        self.dp = None
