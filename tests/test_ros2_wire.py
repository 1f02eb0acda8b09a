"""What the bridge publishes, decoded by an independent decoder: the rosbags package's ROS 2
Humble type store deserialises the CDR bytes of Odometry, TFMessage and WrenchStamped (with
its Wrench), and the values are checked against scipy's frame changes. The other way round,
messages serialised by rosbags (as a ROS node sends them) decode with the bridge's types."""

from __future__ import annotations

import math
import os
import time
from types import SimpleNamespace

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from gnc.hardware import dds
from gnc.hardware.ros_commands import RosCommandSource

dds.use_loopback()  # before the first participant of this process
TS = get_typestore(Stores.ROS2_HUMBLE)
W = Rotation.from_rotvec(math.pi * np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0))  # NED -> ENU
B = Rotation.from_rotvec([math.pi, 0.0, 0.0])  # FRD -> FLU

X = np.array([1.5, -0.75, 2.2, 0.3, -0.12, 0.07])  # NED pose, FRD body velocity
P = np.diag([0.01, 0.02, 0.003, 0.004, 0.005, 0.0006])
P[0, 1] = P[1, 0] = 0.004  # x-y correlation
P[1, 2] = P[2, 1] = -0.001  # y-psi
P[4, 5] = P[5, 4] = 0.0002  # v-r
TAU = np.array([1.0, -0.4, 0.25])
PREFIX = f"voyager{os.getpid()}"  # frames of this process's bridge


def _record(t, *, P_hat=P):
    out = SimpleNamespace(x_hat=X, P_hat=P_hat, tau_cmd=TAU)
    frame = SimpleNamespace(angle_rad=np.array([math.nan, 0.5]), force_N=np.array([0.8, -0.6]))
    return SimpleNamespace(t=t, output=out, frame=frame)


def _collect(bridge, keys, timeout=20.0):
    """Every sample of the two ticks on each topic (the two odometries before returning)."""
    got = {k: [] for k in keys}
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not (all(got.values()) and len(got["odom"]) == 2):
        for k in keys:
            got[k] += bridge.take(k)
        # /tf is global: keep this bridge's transforms only (another test process may publish)
        got["tf"] = [
            m for m in got["tf"] if m.transforms[0].child_frame_id == f"{PREFIX}/base_link"
        ]
        time.sleep(0.01)
    assert all(got.values()) and len(got["odom"]) == 2, {k: len(v) for k, v in got.items()}
    return got


def _decode(sample, typename):
    raw = sample.serialize()
    msg = TS.deserialize_cdr(raw, typename)
    assert bytes(TS.serialize_cdr(msg, typename)) == bytes(raw)  # byte for byte the same CDR
    return msg


@pytest.fixture(scope="module")
def published():
    bridge = dds.DdsBridge(
        ["tunnel", "port"], namespace=f"wire_{os.getpid()}", subscribe=True, frame_prefix=PREFIX,
    )  # fmt: skip
    t_before = time.time()
    bridge.on_tick(_record(0.0))
    bridge.on_tick(_record(0.02, P_hat=None))  # a second tick: stamps advance with the loop
    got = _collect(bridge, ["odom", "tf", "force", "thruster/tunnel", "thruster/port"])
    return {k: v[0] for k, v in got.items()}, got["odom"][1], t_before


def _stamp(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def test_odometry_decodes_in_enu_odom_and_flu_base_link(published):
    got, _, t_before = published
    m = _decode(got["odom"], "nav_msgs/msg/Odometry")
    assert m.header.frame_id == f"{PREFIX}/odom" and m.child_frame_id == f"{PREFIX}/base_link"
    assert t_before - 1.0 < _stamp(m) < time.time() + 1.0
    p = m.pose.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], W.apply([X[0], X[1], 0.0]), atol=1e-12)
    q = m.pose.pose.orientation
    oracle = (W * Rotation.from_euler("ZYX", [X[2], 0.0, 0.0]) * B).as_quat()
    assert min(np.linalg.norm([q.x, q.y, q.z, q.w] - s * oracle) for s in (1, -1)) < 1e-12
    tw = m.twist.twist
    np.testing.assert_allclose(
        [tw.linear.x, tw.linear.y, tw.linear.z], B.apply([X[3], X[4], 0.0]), atol=1e-12
    )
    np.testing.assert_allclose(
        [tw.angular.x, tw.angular.y, tw.angular.z], B.apply([0.0, 0.0, X[5]]), atol=1e-12
    )
    # covariances, 6x6 row-major: x_enu = y_ned, y_enu = x_ned, yaw_enu = -psi + const
    C = np.asarray(m.pose.covariance).reshape(6, 6)
    assert C[0, 0] == P[1, 1] and C[1, 1] == P[0, 0] and C[5, 5] == P[2, 2]
    assert C[0, 1] == P[0, 1] and C[0, 5] == -P[1, 2] and C[1, 5] == -P[0, 2]
    assert list(np.diag(C)[2:5]) == [1e6] * 3
    T = np.asarray(m.twist.covariance).reshape(6, 6)
    assert T[0, 0] == P[3, 3] and T[1, 1] == P[4, 4] and T[5, 5] == P[5, 5]
    assert T[1, 5] == P[4, 5] and T[0, 5] == -P[3, 5]  # vy = -v, wz = -r: the signs cancel


def test_tf_has_the_odometry_stamp_and_pose(published):
    got, _, _ = published
    odom = _decode(got["odom"], "nav_msgs/msg/Odometry")
    tf = _decode(got["tf"], "tf2_msgs/msg/TFMessage")
    (t,) = tf.transforms
    assert t.header.frame_id == f"{PREFIX}/odom" and t.child_frame_id == f"{PREFIX}/base_link"
    assert (t.header.stamp.sec, t.header.stamp.nanosec) == (
        odom.header.stamp.sec,
        odom.header.stamp.nanosec,
    )
    tr, p = t.transform.translation, odom.pose.pose.position
    assert (tr.x, tr.y, tr.z) == (p.x, p.y, p.z)
    assert t.transform.rotation.z == odom.pose.pose.orientation.z


def test_second_tick_stamp_follows_the_loop_clock_and_passive_covariance_is_unknown(published):
    got, later, _ = published
    first = _decode(got["odom"], "nav_msgs/msg/Odometry")
    second = _decode(later, "nav_msgs/msg/Odometry")
    ns = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in (first, second)]
    assert abs(ns[1] - ns[0] - 20_000_000) < 1000  # 20 ms of loop time (float64 epoch: ~0.2 us)
    for cov in (second.pose.covariance, second.twist.covariance):
        assert cov[0] == -1.0 and not np.any(cov[1:])


def test_wrenches_are_stamped_flu(published):
    got, _, _ = published
    odom = _decode(got["odom"], "nav_msgs/msg/Odometry")
    f = _decode(got["force"], "geometry_msgs/msg/WrenchStamped")
    assert f.header.frame_id == f"{PREFIX}/base_link" and f.header.stamp == odom.header.stamp
    w = f.wrench
    oracle = B.apply([[TAU[0], TAU[1], 0.0], [0.0, 0.0, TAU[2]]])
    np.testing.assert_allclose([w.force.x, w.force.y, w.force.z], oracle[0], atol=1e-15)
    np.testing.assert_allclose([w.torque.x, w.torque.y, w.torque.z], oracle[1], atol=1e-15)
    # the Wrench inside decodes on its own too
    inner = TS.deserialize_cdr(dds.Wrench(**vars(got["force"].wrench)).serialize(),
                               "geometry_msgs/msg/Wrench")  # fmt: skip
    assert inner.force.y == w.force.y
    tunnel = _decode(got["thruster/tunnel"], "geometry_msgs/msg/WrenchStamped").wrench
    np.testing.assert_allclose([tunnel.force.x, tunnel.force.y], [0.8, 0.0], atol=1e-15)
    port = _decode(got["thruster/port"], "geometry_msgs/msg/WrenchStamped").wrench
    fxy = -0.6 * np.array([math.cos(0.5), math.sin(0.5), 0.0])  # FRD force of the azimuth
    np.testing.assert_allclose([port.force.x, port.force.y, port.force.z], B.apply(fxy),
                               atol=1e-15)  # fmt: skip


def test_static_map_to_odom_is_transient_local():
    """A participant that joins after the first publication still receives map -> odom."""
    ns = f"static_{time.monotonic_ns()}"
    bridge = dds.DdsBridge(["tunnel"], namespace=ns)
    bridge.publish(x_hat=X, tau_cmd=None, t_wall=1.0)
    op = dds.RosOperator(namespace=ns)  # joins afterwards
    got, deadline = [], time.monotonic() + 20.0
    while time.monotonic() < deadline and not got:
        got = [t for m in op.take("tf_static") for t in m.transforms if t.child_frame_id == "odom"]
        time.sleep(0.02)
    assert got and got[0].header.frame_id == "map"
    tf = TS.deserialize_cdr(dds.TFMessage(transforms=got).serialize(), "tf2_msgs/msg/TFMessage")
    r = tf.transforms[0].transform.rotation
    assert (r.x, r.y, r.z, r.w) == (0.0, 0.0, 0.0, 1.0)  # identity: odom is the basin frame


def _rosbags(typename, **fields):
    """A message built and serialised by rosbags (what a ROS 2 node sends)."""
    return TS.serialize_cdr(_build(typename, fields), typename)


def _build(typename, fields):
    cls = TS.types[typename]
    return cls(**fields)


def test_messages_serialised_by_rosbags_decode_with_the_bridge_types():
    Time, Header = TS.types["builtin_interfaces/msg/Time"], TS.types["std_msgs/msg/Header"]
    Point, Quat = TS.types["geometry_msgs/msg/Point"], TS.types["geometry_msgs/msg/Quaternion"]
    Pose, Vec = TS.types["geometry_msgs/msg/Pose"], TS.types["geometry_msgs/msg/Vector3"]
    yaw = 0.4
    pose = _rosbags(
        "geometry_msgs/msg/PoseStamped",
        header=Header(stamp=Time(sec=5, nanosec=7), frame_id="map"),
        pose=Pose(position=Point(x=2.0, y=1.0, z=0.0),
                  orientation=Quat(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))),
    )  # fmt: skip
    twist = _rosbags(
        "geometry_msgs/msg/Twist",
        linear=Vec(x=0.2, y=0.05, z=0.0),
        angular=Vec(x=0.0, y=0.0, z=0.1),
    )
    msgs = {
        "goal": [dds.PoseStamped.deserialize(bytes(pose))],
        "cmd_vel": [dds.Twist.deserialize(bytes(twist))],
        "arm": [dds.Bool.deserialize(bytes(_rosbags("std_msgs/msg/Bool", data=True)))],
        "mode": [dds.String.deserialize(bytes(_rosbags("std_msgs/msg/String", data="dp")))],
    }
    cmd = RosCommandSource(lambda n: msgs).read(0.0)
    # the goal's NED pose is the scipy frame change of the ENU pose
    ned = W.inv().apply([2.0, 1.0, 0.0])
    heading = (W.inv() * Rotation.from_euler("z", yaw) * B.inv()).as_euler("ZYX")[0]
    np.testing.assert_allclose(cmd.eta_ref, [ned[0], ned[1], heading], atol=1e-12)
    np.testing.assert_allclose(cmd.nu_ref, B.inv().apply([0.2, 0.05, 0.0]) * [1, 1, 0]
                               + B.inv().apply([0.0, 0.0, 0.1]) * [0, 0, 1])  # fmt: skip
    assert cmd.arm and cmd.mode == "dp"


def test_ros_domain_id_from_the_environment():
    assert dds.ros_domain_id({}) == 0 and dds.ros_domain_id({"ROS_DOMAIN_ID": " 42 "}) == 42
    with pytest.raises(dds.ArgumentError, match="ROS_DOMAIN_ID must be an integer"):
        dds.ros_domain_id({"ROS_DOMAIN_ID": "seven"})
    with pytest.raises(dds.ArgumentError, match=r"0\.\.232"):
        dds.ros_domain_id({"ROS_DOMAIN_ID": "300"})


def test_bridge_joins_the_domain_of_ros_domain_id(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "17")
    bridge = dds.DdsBridge(["tunnel"])
    assert bridge.domain_id == 17 and bridge.dp.get_domain_id() == 17
    monkeypatch.setenv("ROS_DOMAIN_ID", "x")
    with pytest.raises(dds.ArgumentError, match="ROS_DOMAIN_ID"):
        dds.DdsBridge(["tunnel"])


def test_a_failing_publication_never_stops_the_loop(caplog):
    bridge = dds.DdsBridge(["tunnel", "port"], namespace=f"fail_{time.monotonic_ns()}")

    class _Broken:
        def write(self, sample):
            raise RuntimeError("writer gone")

    bridge._writers["odom"] = _Broken()
    bridge.on_tick(_record(0.0))
    bridge.on_tick(_record(0.02))
    assert bridge.n_errors == 2 and "publishing failed" in caplog.text
