"""The first pieces of the road to the real set-up (issue 15): ROS 2 message types over Cyclone
DDS on loopback, and trials as MCAP files with ROS 2 schemas."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time

import numpy as np
import pytest

from fourarm.bridge import messages as m
from fourarm.errors import ConfigError

SAMPLES = [
    m.JointState(m.Header(m.stamp(1.25), "lwr_left"), [f"j{k}" for k in range(1, 8)],
                 [0.1 * k for k in range(7)], [0.0] * 7, [1.5] * 7),
    m.WrenchStamped(m.Header(m.stamp(2.0), "palm_left"),
                    m.Wrench(m.Vector3(1.0, -2.0, 3.0), m.Vector3(0.1, 0.2, -0.3))),
    m.PoseStamped(m.Header(m.stamp(3.5), "world"),
                  m.Pose(m.Point(-0.5, 0.45, 0.2), m.Quaternion(0.0, 0.0, 0.7071, 0.7071))),
    m.TwistStamped(m.Header(m.stamp(4.0), "world"),
                   m.Twist(m.Vector3(0.1, 0.0, -0.1), m.Vector3(0.0, 1.0, 0.0))),
    m.Step(m.Header(m.stamp(0.3), "world"), 7, 0.1 + 0.2, [0.3, 0.3, 0.295, 0.3],
           [0.01, -0.02], 2, False),
    m.LogRow(m.Header(m.stamp(0.3), "world"), 7, [0.5, float("inf"), -1e-300], True),
]


def test_ros2_type_names_on_the_wire():
    assert m.JointState.__idl_typename__ == "sensor_msgs::msg::dds_::JointState_"
    assert m.WrenchStamped.__idl_typename__ == "geometry_msgs::msg::dds_::WrenchStamped_"


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda s: type(s).__name__)
def test_a_round_trip_of_each_message_type_on_loopback(msg):
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from fourarm.bridge.dds import participant, ros_topic

    dp = participant(domain_id=91)
    topic = Topic(dp, ros_topic(f"/fourarm/test/{type(msg).__name__}"), type(msg))
    reader, writer = DataReader(dp, topic), DataWriter(dp, topic)
    got = []
    deadline = time.time() + 5.0
    while not got and time.time() < deadline:
        writer.write(msg)
        time.sleep(0.02)
        got = reader.take()
    assert got and got[0] == msg
    assert type(msg).deserialize(msg.serialize()) == msg  # CDR both ways


def test_a_bad_interface_or_domain_is_one_line():
    from fourarm.bridge.dds import domain_config, participant

    with pytest.raises(ConfigError, match="--interface"):
        domain_config("eth 0")
    with pytest.raises(ConfigError, match="--domain-id"):
        participant(domain_id=500)
    with pytest.raises(ConfigError, match="no such network interface"):
        participant(domain_id=3, interface="eth9")
    r = subprocess.run([sys.executable, "-m", "fourarm", "run", "--strategy", "U", "--bridge",
                        "lockstep", "--interface", "eth9"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "eth9" in r.stderr


def test_a_trial_as_mcap_opens_with_every_topic_and_its_values(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from fourarm.bridge.mcap_log import TOPICS

    out = tmp_path / "t"
    r = subprocess.run([sys.executable, "-m", "fourarm", "run", "--strategy", "U+F",
                        "--max-time-s", "1.5", "--mcap", "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-1500:]
    import pyarrow.parquet as pq

    log = pq.read_table(out / "trial.parquet").to_pydict()
    n = len(log["t_s"])
    counts, last = {}, {}
    with open(out / "trial.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile in ("ros2", "")
        for schema, channel, message, ros in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            last[channel.topic] = (message.log_time, ros)
            assert schema.encoding == "ros2msg"
    want = {f"/fourarm/{s}/{t}" for s in ("left", "right") for t in TOPICS}
    assert set(counts) == want and set(counts.values()) == {n}
    t_ns, js = last["/fourarm/right/arm/joint_states"]
    assert t_ns == round(log["t_s"][-1] * 1e9)
    np.testing.assert_allclose(js.position, [log[f"q_right_{k}"][-1] for k in range(1, 8)])
    _, ps = last["/fourarm/left/platform/joint_states"]
    np.testing.assert_allclose(ps.effort, [log[f"tau_m_left_{k}"][-1] for k in range(1, 6)])
    _, w = last["/fourarm/left/arm/wrench_command"]
    np.testing.assert_allclose([w.wrench.force.x, w.wrench.force.y, w.wrench.force.z],
                               [log[f"fc_left_{a}"][-1] for a in "xyz"])
    assert json.loads((out / "manifest.json").read_text())["files"]["trial.mcap"]


# ---------------------------------------------------------------------- the bridge end to end

FOURARM = [sys.executable, "-m", "fourarm"]


def _bridge_args(domain: int, mode: str, max_time_s: float, seed: int = 2,
                 strategy: str = "U+F", **extra) -> list:
    args = ["--strategy", strategy, "--seed", str(seed), "--max-time-s", str(max_time_s),
            "--bridge", mode, "--domain-id", str(domain)]
    for k, v in extra.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    return args


def _start(command: str, args: list, **kw) -> subprocess.Popen:
    return subprocess.Popen([*FOURARM, command, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


@contextlib.contextmanager
def _pair(serve_args: list, control_args: list):
    """A stand-in and a controller as two processes; both gone at the end."""
    procs = (_start("serve", serve_args), _start("control", control_args))
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()


def _wait_serving(serve: subprocess.Popen, timeout_s: float = 900.0) -> None:
    """Until the stand-in says the controller matched (it then starts the trial)."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        line = serve.stderr.readline()
        if "serving" in line:
            return
        if not line and serve.poll() is not None:
            raise AssertionError(f"the stand-in ended: {serve.stderr.read()[-1500:]}")
    raise AssertionError("the stand-in never started serving")


def _parquet(path):
    import pyarrow.parquet as pq

    return pq.read_table(path)


class _Hostile:
    """A third participant on the bridge's domain that publishes malformed state and
    commands: wrong lengths, oversized sequences, unknown joint names, NaN torques."""

    def __init__(self, domain: int):
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        from fourarm.bridge import link
        from fourarm.bridge.dds import participant, ros_topic

        self.dp = participant(domain)
        q = link.qos("lockstep")
        self.w = {}
        for name in ("/fourarm/left/arm/joint_states", "/fourarm/right/platform/effort_command",
                     "/fourarm/left/platform/joint_states"):
            t = Topic(self.dp, ros_topic(name), m.JointState, qos=q)
            self.w[name] = DataWriter(self.dp, t, qos=q)
        self.bad = [
            ("/fourarm/left/arm/joint_states",
             m.JointState(m.Header(m.stamp(0.0), "x"), [], [0.0] * 3, [0.0] * 3, [])),
            ("/fourarm/left/arm/joint_states",
             m.JointState(m.Header(m.stamp(0.0), "x"), [], [0.0] * 5000, [0.0] * 5000, [])),
            ("/fourarm/left/platform/joint_states",
             m.JointState(m.Header(m.stamp(0.0), "x"), ["a", "b", "c", "d", "e"], [0.0] * 5,
                          [0.0] * 5, [])),
            ("/fourarm/right/platform/effort_command",
             m.JointState(m.Header(m.stamp(0.0), "x"), [], [], [], [float("nan")] * 5)),
        ]

    def send(self) -> None:
        for name, msg in self.bad:
            self.w[name].write(msg)


def test_a_lockstep_trial_over_the_bridge_is_the_in_process_trial_bit_for_bit(tmp_path):
    """Two processes on loopback, every sample through DDS as CDR: the same trial.parquet as
    ``fourarm run`` with the same seed (C+F through contact, grasp and coordination, with the
    energy tanks and a 20 ms simulated link, so the energy packets cross the bridge too),
    although a third participant keeps sending malformed messages on the bridge's topics
    (each dropped and counted, none trusted)."""
    ref, out, cfg = tmp_path / "ref", tmp_path / "bridge", tmp_path / "tanks.toml"
    cfg.write_text("[passivity]\nenergy_tanks = true\n[delay]\nplatform_to_robot_s = 0.02\n"
                   "robot_to_platform_s = 0.02\n")
    common = ["--strategy", "C+F", "--seed", "2", "--max-time-s", "12", "--config", str(cfg)]
    r = subprocess.run([*FOURARM, "run", *common, "--out", str(ref), "--quiet"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-1500:]
    domain = 161
    hostile = _Hostile(domain)
    run = _start("run", [*common, "--bridge", "lockstep", "--domain-id", str(domain), "--out",
                         str(out), "--quiet"])
    deadline = time.time() + 600
    while run.poll() is None and time.time() < deadline:
        hostile.send()
        time.sleep(0.05)
    stdout, stderr = run.communicate(timeout=60)
    assert run.returncode == 0, stderr[-2000:]
    a, b = _parquet(ref / "trial.parquet"), _parquet(out / "trial.parquet")
    assert a.num_rows == b.num_rows == 2400
    assert a.schema.names == b.schema.names
    assert [c for c in a.schema.names if not a[c].equals(b[c])] == []
    log = a.to_pydict()
    assert sum(log["grasped"]) > 100 and "coordinated" in set(log["mode"])
    assert max(log["tank_platform_left_j"]) != min(log["tank_platform_left_j"])
    ma = json.loads((ref / "metrics.json").read_text())
    mb = json.loads((out / "metrics.json").read_text())
    for key in ("subtasks_completed", "falls", "success", "holds", "workload_proxies",
                "control_energy_j", "participant"):
        assert ma[key] == mb[key], key
    dropped = {**mb["bridge"]["dropped"], **mb["bridge"]["devices"]["dropped"]}
    assert dropped.get("/fourarm/left/arm/joint_states", 0) >= 2
    assert dropped.get("/fourarm/left/platform/joint_states", 0) >= 1
    assert dropped.get("/fourarm/right/platform/effort_command", 0) >= 1
    za, zb = np.load(ref / "replay.npz"), np.load(out / "replay.npz")  # the devices' record
    assert za.files == zb.files
    for k in za.files:
        assert np.array_equal(za[k], zb[k]), k
    from fourarm.trial.folder import verify_trial

    assert verify_trial(out) == ""


def test_a_realtime_trial_holds_200_hz_and_reports_its_timing(tmp_path):
    out = tmp_path / "rt"
    r = subprocess.run([*FOURARM, "run", *_bridge_args(162, "realtime", 2), "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "tick period p50" in r.stdout
    m_ = json.loads((out / "metrics.json").read_text())
    b = m_["bridge"]
    assert b["mode"] == "realtime" and b["rate_hz"] == 200
    assert 4.0 < b["period"]["period_p50_ms"] < 6.0  # the devices' clock sets the pace
    assert b["devices"]["period"]["ticks"] >= 390
    rt = b["devices"]["round_trip_ms"]
    assert 0 < rt["p50"] <= rt["p99"] <= rt["max"]
    log = _parquet(out / "trial.parquet").to_pydict()
    assert 390 <= len(log["t_s"]) <= 401
    assert np.isfinite(log["object_x"]).mean() > 0.99  # the devices' columns arrived


def test_the_watchdog_logs_a_paused_stand_in_and_holds_for_a_paused_controller(tmp_path):
    """SIGSTOP the stand-in: the controller logs the silence and its end, the trial goes on.
    SIGSTOP the controller: the devices hold the arms with damping and free the platforms
    until commands come back."""
    import signal

    domain, out, report = 163, tmp_path / "wd", tmp_path / "devices.json"
    with _pair(_bridge_args(domain, "realtime", 7) + ["--report", str(report)],
               _bridge_args(domain, "realtime", 7) + ["--out", str(out)]) as (serve, control):
        _wait_serving(serve)
        time.sleep(1.0)
        serve.send_signal(signal.SIGSTOP)
        time.sleep(0.6)
        serve.send_signal(signal.SIGCONT)
        time.sleep(1.0)
        control.send_signal(signal.SIGSTOP)
        time.sleep(0.6)
        control.send_signal(signal.SIGCONT)
        _, c_err = control.communicate(timeout=120)
        serve.communicate(timeout=60)
    assert control.returncode == 0, c_err[-2000:]
    m_ = json.loads((out / "metrics.json").read_text())
    events = [e["event"] for e in m_["bridge"]["events"]]
    assert events[:2] == ["device state lost", "device state back"], events
    lost = m_["bridge"]["events"][0]
    assert lost["silent_s"] >= 0.05  # tripped after 10 periods, not before
    dev = json.loads(report.read_text())
    dev_events = [e["event"] for e in dev["events"]]
    assert "commands lost" in dev_events and "commands back" in dev_events, dev_events
    assert dev["held_ticks"] >= 50  # ~0.6 s at 200 Hz, minus the 10 periods' grace


def test_killing_the_stand_in_ends_the_controller_with_a_clear_message(tmp_path):
    domain, out = 164, tmp_path / "kill"
    with _pair(_bridge_args(domain, "realtime", 30),
               _bridge_args(domain, "realtime", 30, give_up_s=1.5) + ["--out", str(out)]
               ) as (serve, control):
        _wait_serving(serve)
        time.sleep(1.0)
        serve.kill()
        t_kill = time.time()
        _, err = control.communicate(timeout=60)
        ended_after_s = time.time() - t_kill
    assert control.returncode == 4
    assert "no state from the devices for 1.5 s" in err
    assert ended_after_s < 10
    m_ = json.loads((out / "metrics.json").read_text())
    assert "written up to there" in m_["ended"]
    assert m_["bridge"]["events"][0]["event"] == "device state lost"


def test_nothing_is_selected_beyond_loopback_by_default(tmp_path):
    """The configuration Cyclone DDS has in force (its own trace): the loopback interface
    only, its own address 127.0.0.1; and every socket the participant bound to an address is
    bound to 127.0.0.1. (Cyclone binds its receive sockets to INADDR_ANY whatever the
    configuration; docs/interfaces.md says so and how to firewall them.)"""
    import os

    from fourarm.bridge.dds import participant

    trace = tmp_path / "cyclone.log"
    dp = participant(165, trace_file=str(trace))
    time.sleep(0.2)
    text = trace.read_text()
    selected = [ln for ln in text.splitlines() if "selected interfaces:" in ln]
    assert selected and all(" lo " in ln + " " for ln in selected), selected
    assert "ownip: udp/127.0.0.1" in text
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    bound = []
    for line in open("/proc/net/udp").read().splitlines()[1:]:
        parts = line.split()
        if parts[9] in inodes:
            bound.append(parts[1].split(":")[0])
    assert bound and all(a in ("0100007F", "00000000") for a in bound), bound
    assert "0100007F" in bound  # what it sends from
    del dp


def test_the_documented_topics_are_the_bridge_s():
    from pathlib import Path

    from fourarm.bridge.link import markdown_table

    doc = (Path(__file__).parents[1] / "docs" / "interfaces.md").read_text()
    assert markdown_table() in doc, "docs/interfaces.md: regenerate the topic table"


def test_the_controller_runs_on_header_stamps_alone_as_with_plain_ros_drivers(tmp_path):
    """``--clock stamps``: no step messages used; the controller ticks on its own 200 Hz
    clock and judges each sample's age from its header stamp."""
    domain, out = 166, tmp_path / "stamps"
    with _pair(_bridge_args(domain, "realtime", 3),
               _bridge_args(domain, "realtime", 3) + ["--clock", "stamps", "--out", str(out)]
               ) as (serve, control):
        _, err = control.communicate(timeout=600)
        serve.communicate(timeout=60)
    assert control.returncode == 0, err[-2000:]
    log = _parquet(out / "trial.parquet").to_pydict()
    assert len(log["t_s"]) == 600
    assert np.mean(log["input_valid"]) > 0.95  # the samples' ages from their stamps: fresh
    assert np.isnan(log["object_x"]).all()  # no device rows without the devices' clock
    period = json.loads((out / "metrics.json").read_text())["bridge"]["period"]
    assert 4.5 < period["period_p50_ms"] < 5.5


def test_stamps_need_realtime():
    r = subprocess.run([*FOURARM, "control", "--strategy", "U", "--clock", "stamps"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--clock stamps needs --bridge realtime" in r.stderr


def test_the_scripted_operator_over_the_bridge_is_its_in_process_trial(tmp_path):
    """The stand-in's other operator path (an operator acting from Python each tick)."""
    ref, out = tmp_path / "ref", tmp_path / "bridge"
    common = ["--strategy", "C", "--participant", "scripted", "--max-time-s", "3", "--quiet",
              "--mcap"]
    r = subprocess.run([*FOURARM, "run", *common, "--out", str(ref)], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-1500:]
    r = subprocess.run([*FOURARM, "run", *common, "--out", str(out), "--bridge", "lockstep",
                        "--domain-id", "167"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-1500:]
    a, b = _parquet(ref / "trial.parquet"), _parquet(out / "trial.parquet")
    assert a.num_rows == b.num_rows == 600
    assert [c for c in a.schema.names if not a[c].equals(b[c])] == []
    from mcap.reader import make_reader

    def topic_counts(path):  # the bridge's MCAP: the same topics and messages as run's
        with open(path, "rb") as f:
            stats = make_reader(f).get_summary().statistics
        return dict(stats.channel_message_counts), stats.message_count

    assert topic_counts(out / "trial.mcap") == topic_counts(ref / "trial.mcap")
    assert topic_counts(out / "trial.mcap")[1] == 10 * 600


def test_a_stand_in_whose_controller_is_killed_ends_with_a_clear_message(tmp_path):
    domain = 168
    with _pair(_bridge_args(domain, "realtime", 30, give_up_s=1.5),
               _bridge_args(domain, "realtime", 30) + ["--out", str(tmp_path / "c")]
               ) as (serve, control):
        _wait_serving(serve)
        time.sleep(1.0)
        control.kill()
        _, err = serve.communicate(timeout=60)
    assert serve.returncode == 4
    assert "no commands from the controller for 1.5 s" in err


def test_bench_bridge_quick_reports_every_key(capsys):
    from fourarm.cli import main

    assert main(["bench", "--bridge", "--quick", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["lockstep_over_in_process_ratio"] > 1  # the same trial, with the messages
    for rate in (200, 1000):
        v = r[f"realtime_{rate}hz"]
        for k in ("period_p50_ms", "period_p99_ms", "period_max_ms", "controller_missed",
                  "devices_missed", "late_commands", "round_trip_p50_ms", "round_trip_p99_ms",
                  "round_trip_max_ms", "watchdog_events"):
            assert v[k] is not None, (rate, k)
        assert v["period_p50_ms"] == pytest.approx(1000.0 / rate, rel=0.2)
