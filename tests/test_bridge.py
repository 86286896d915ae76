"""The first pieces of the road to the real set-up (issue 15): ROS 2 message types over Cyclone
DDS on loopback, and trials as MCAP files with ROS 2 schemas."""

from __future__ import annotations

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
    t_ns, js = last["/fourarm/right/joint_states"]
    assert t_ns == round(log["t_s"][-1] * 1e9)
    np.testing.assert_allclose(js.position, [log[f"q_right_{k}"][-1] for k in range(1, 8)])
    _, ps = last["/fourarm/left/platform_state"]
    np.testing.assert_allclose(ps.effort, [log[f"tau_m_left_{k}"][-1] for k in range(1, 6)])
    _, w = last["/fourarm/left/wrench_command"]
    np.testing.assert_allclose([w.wrench.force.x, w.wrench.force.y, w.wrench.force.z],
                               [log[f"fc_left_{a}"][-1] for a in "xyz"])
    assert json.loads((out / "manifest.json").read_text())["files"]["trial.mcap"]
