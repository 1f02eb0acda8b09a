"""ROS 2 topics over Cyclone DDS: a round trip between two processes on loopback."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import numpy as np

from gnc.hardware.dds import (
    DdsBridge,
    Odometry,
    WrenchStamped,
    loopback_config,
    odometry_from_state,
    ros_topic,
    state_from_odometry,
    tau_from_wrench,
)

ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1", CYCLONEDDS_URI=loopback_config())

# The peer: subscribes to odometry and answers each new sample with a force command and a
# thruster command computed from it (so the answer proves the payload arrived intact).
PEER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from gnc.hardware.dds import DdsBridge, state_from_odometry
    b = DdsBridge(["tunnel", "port"], namespace=sys.argv[1], subscribe=True)
    print("ready", flush=True)
    deadline = time.monotonic() + 40.0
    answered = 0
    while time.monotonic() < deadline and answered < 3:
        for msg in b.take("odom"):
            x = state_from_odometry(msg)
            b.publish(x_hat=None, tau_cmd=np.array([x[0] + 1, x[1] * 2, -x[2]]),
                      thruster_forces={"port": x[3:5]})
            answered += 1
        time.sleep(0.01)
    time.sleep(0.5)
    """
)


def test_ros_names():
    assert ros_topic("measurement/odom") == "rt/measurement/odom"
    assert (
        ros_topic("/thruster/tunnel/command", "/voyager/") == "rt/voyager/thruster/tunnel/command"
    )
    assert Odometry.__idl_typename__ == "nav_msgs::msg::dds_::Odometry_"
    assert WrenchStamped.__idl_typename__ == "geometry_msgs::msg::dds_::WrenchStamped_"
    x = np.array([1.0, -2.0, 2.5, 0.3, -0.1, 0.05])
    msg = odometry_from_state(x, t_wall=1700000000.25)
    assert msg.header.stamp.sec == 1700000000 and msg.header.stamp.nanosec == 250000000
    np.testing.assert_allclose(state_from_odometry(msg), x, atol=1e-12)
    # CDR round trip of the IDL struct itself
    np.testing.assert_allclose(state_from_odometry(Odometry.deserialize(msg.serialize())), x)


def test_dds_round_trip_between_two_processes(monkeypatch):
    monkeypatch.setenv("CYCLONEDDS_URI", ENV["CYCLONEDDS_URI"])
    ns = f"gnc_test_{os.getpid()}"
    peer = subprocess.Popen(
        [sys.executable, "-c", PEER, ns], stdout=subprocess.PIPE, text=True, env=ENV
    )
    try:
        assert peer.stdout.readline().strip() == "ready"
        b = DdsBridge(["tunnel", "port"], namespace=ns, subscribe=True)
        x = np.array([1.5, -0.5, 0.25, 0.2, -0.1, 0.0])
        force, thr = [], []
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not (force and thr):
            b.publish(x_hat=x, tau_cmd=None)
            time.sleep(0.05)
            force += b.take("force")
            thr += b.take("thruster/port")
        assert force, "no answer over DDS within 30 s"
        np.testing.assert_allclose(tau_from_wrench(force[0]), [2.5, -1.0, -0.25])
        np.testing.assert_allclose(tau_from_wrench(thr[0])[:2], [0.2, -0.1])
    finally:
        peer.kill()
        peer.communicate(timeout=10)
