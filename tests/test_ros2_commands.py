"""ROS 2 commands into the loop's command path (no DDS: decoded messages handed in): frame
conversion, the set-point envelope, counted drops, one command state shared with the UDP port."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from gnc.hardware.interfaces import Command
from gnc.hardware.netproto import UdpCommandSender, UdpCommandSource
from gnc.hardware.ros_commands import RosCommandSource
from gnc.rt.reference_guard import ReferenceEnvelope

NS = SimpleNamespace  # a decoded message: attributes only


def pose_stamped(x, y, yaw, frame="map", z=0.0):
    return NS(
        header=NS(frame_id=frame, stamp=NS(sec=0, nanosec=0)),
        pose=NS(
            position=NS(x=x, y=y, z=z),
            orientation=NS(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
        ),
    )


def twist(vx, vy, wz, **other):
    lin = NS(x=vx, y=vy, z=other.get("vz", 0.0))
    ang = NS(x=other.get("wx", 0.0), y=0.0, z=wz)
    return NS(linear=lin, angular=ang)


class Inbox:
    """The ``poll`` of a bridge: messages queued per topic, taken at the next read."""

    def __init__(self):
        self.q: dict[str, list] = {}

    def put(self, topic, msg):
        self.q.setdefault(topic, []).append(msg)

    def __call__(self, n):
        out = {k: v[:n] for k, v in self.q.items()}
        self.q = {k: v[n:] for k, v in self.q.items() if v[n:]}
        return out


def _source(**kw):
    inbox = Inbox()
    return inbox, RosCommandSource(inbox, **kw)


def test_goal_pose_in_map_or_odom_becomes_the_ned_goal():
    inbox, src = _source()
    assert src.read(0.0) is None
    # ENU (x east 2, y north 1), yaw 0 (facing east) -> NED (1, 2), heading 90 deg
    inbox.put("goal", pose_stamped(2.0, 1.0, 0.0, frame="/map", z=5.0))
    cmd = src.read(1.0)
    np.testing.assert_allclose(cmd.eta_ref, [1.0, 2.0, math.pi / 2], atol=1e-12)
    assert cmd.t_rx == 1.0 and not cmd.arm and not cmd.disarm
    inbox.put("goal", pose_stamped(-3.0, 0.5, math.pi / 2, frame="odom"))  # facing north
    np.testing.assert_allclose(src.read(2.0).eta_ref, [0.5, -3.0, 0.0], atol=1e-12)
    assert src.stats.n_valid == 2 and src.stats.n_dropped == 0


def test_cmd_vel_flu_becomes_the_frd_velocity_reference():
    inbox, src = _source()
    inbox.put("cmd_vel", twist(0.3, 0.1, 0.2))  # forward, to port (left), turning left
    np.testing.assert_allclose(src.read(0.0).nu_ref, [0.3, -0.1, -0.2])


def test_arm_mode_and_disarm_wins():
    inbox, src = _source(modes=("safe", "idle", "dp", "velocity"))
    inbox.put("mode", NS(data="velocity"))
    inbox.put("arm", NS(data=True))
    cmd = src.read(0.0)
    assert cmd.mode == "velocity" and cmd.arm and not cmd.disarm
    assert src.read(0.1) is None  # arm is one-shot
    inbox.put("arm", NS(data=True))
    inbox.put("arm", NS(data=False))
    cmd = src.read(0.2)
    assert cmd.disarm  # the loop trips on disarm before it looks at arm
    assert src.state.mode == "velocity" and not src.state.arm


@pytest.mark.parametrize(
    ("topic", "msg", "reason"),
    [
        ("goal", pose_stamped(1.0, 1.0, 0.0, frame="base_link"), "frame"),
        ("goal", pose_stamped(1.0, 1.0, 0.0, frame="ned"), "frame"),
        ("goal", pose_stamped(math.nan, 1.0, 0.0), "non_finite"),
        ("goal", pose_stamped(1.0, 1.0, 0.0, z=math.inf), "non_finite"),
        ("goal", pose_stamped(0.0, 100.0, 0.0), "range"),  # 100 m north: outside the basin
        ("goal", pose_stamped(1e300, 0.0, 0.0), "range"),
        ("cmd_vel", twist(5.0, 0.0, 0.0), "range"),
        ("cmd_vel", twist(0.1, 0.0, 0.0, wx=math.nan), "non_finite"),
        ("cmd_vel", twist("fast", 0.0, 0.0), "non_finite"),
        ("mode", NS(data="warp"), "value"),
        ("mode", NS(data="x" * 1000), "size"),
        ("mode", NS(data=3), "type"),
        ("arm", NS(data=1), "type"),
        ("goal", NS(header=None), "internal"),  # a malformed sample: counted, never raised
    ],
)
def test_hostile_messages_are_dropped_and_counted(topic, msg, reason, caplog):
    inbox, src = _source()
    before = src.state
    inbox.put(topic, msg)
    assert src.read(0.0) is None
    assert src.stats.dropped == {reason: 1} and src.stats.n_valid == 0
    assert src.state is before


def test_zero_quaternion_is_a_value_error():
    inbox, src = _source()
    msg = pose_stamped(1.0, 1.0, 0.0)
    msg.pose.orientation = NS(x=0.0, y=0.0, z=0.0, w=0.0)
    inbox.put("goal", msg)
    assert src.read(0.0) is None and src.stats.dropped == {"value": 1}


def test_the_envelope_is_the_configured_one():
    env = ReferenceEnvelope(x_range=(-1.0, 1.0), y_range=(-1.0, 1.0), nu_max=(0.1, 0.1, 0.1))
    inbox, src = _source(envelope=env)
    inbox.put("goal", pose_stamped(0.5, 1.5, 0.0))  # NED x = 1.5: outside this envelope
    inbox.put("cmd_vel", twist(0.2, 0.0, 0.0))
    assert src.read(0.0) is None and src.stats.dropped == {"range": 2}


def test_a_failing_poll_is_counted_not_raised():
    def poll(n):
        raise RuntimeError("reader gone")

    src = RosCommandSource(poll)
    assert src.read(0.0) is None and src.stats.dropped == {"internal": 1}


def test_one_command_state_shared_with_the_udp_port():
    udp = UdpCommandSource("127.0.0.1:0", initial=Command(mode="idle"))
    sender = UdpCommandSender(f"127.0.0.1:{udp.address[1]}")
    inbox = Inbox()
    src = RosCommandSource(inbox, inner=udp)
    try:
        inbox.put("goal", pose_stamped(2.0, 1.0, 0.0))
        np.testing.assert_allclose(src.read(0.0).eta_ref, [1.0, 2.0, math.pi / 2])
        # a later UDP datagram without eta_ref keeps the goal ROS set ...
        sender.send(mode="dp", arm=True)
        cmd = _wait(src)
        assert cmd.mode == "dp" and cmd.arm
        np.testing.assert_allclose(cmd.eta_ref, [1.0, 2.0, math.pi / 2])
        # ... and a UDP goal replaces it, which a ROS mode change then keeps
        sender.send(eta_ref=[0.5, 0.5, 0.0])
        np.testing.assert_allclose(_wait(src).eta_ref, [0.5, 0.5, 0.0])
        inbox.put("mode", NS(data="velocity"))
        cmd = src.read(3.0)
        assert cmd.mode == "velocity" and not cmd.arm
        np.testing.assert_allclose(cmd.eta_ref, [0.5, 0.5, 0.0])
        sender.send(nu_ref=[0.1, 0.0, 0.0])
        cmd = _wait(src)
        assert cmd.mode == "velocity"  # the UDP state kept the mode ROS set
        ports = {p.port: p.summary() for p in src.ports}
        assert ports["command"]["valid"] == 3 and ports["ros"]["valid"] == 2
    finally:
        sender.close()
        src.close()


def _wait(src, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        cmd = src.read(time.monotonic())
        if cmd is not None:
            return cmd
        time.sleep(0.005)
    raise AssertionError("no command within 5 s")
