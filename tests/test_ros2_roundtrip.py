"""A round trip through a second DDS participant (another process, loopback): a ROS-2-style
operator publishes goal pose, velocity, mode and arm; the loop's bridge receives them through
the UDP command path into the stack and arms; the operator receives the loop's odometry, TF
and the static map -> odom."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import time

import numpy as np

from gnc.hardware import dds
from gnc.hardware.actuators import RecordingSink
from gnc.hardware.clock import SteppedClock
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.fake import FakeStack, ScriptedPoseSource
from gnc.hardware.interfaces import Command, thrust_matrix_3dof
from gnc.hardware.loop import HardwareLoop, LoopConfig
from gnc.hardware.netproto import UdpCommandSource
from gnc.models import fleet

dds.use_loopback()  # before the first participant of this process
ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1", CYCLONEDDS_URI=dds.loopback_config())
POSE_NED = [1.0, 2.0, 0.3]  # what the motion capture says (x, y [m] NED, psi [rad])

# The operator: commands every 0.1 s (one goal in a frame the vessel cannot convert among
# them), until it has the vessel's odometry, TF and static TF; then reports them as JSON.
PEER = textwrap.dedent(
    """
    import json, sys, time
    from gnc.hardware.dds import RosOperator, state_from_odometry
    op = RosOperator(namespace=sys.argv[1])
    print("ready", flush=True)
    deadline = time.monotonic() + 60.0
    odoms, tfs, static, k, extra = [], [], [], 0, None
    while time.monotonic() < deadline and (extra is None or time.monotonic() < extra):
        if k % 10 == 0:
            op.mode("dp")
            op.goal(5.0, 5.0, 0.0, frame_id="base_link")  # not convertible: dropped, counted
            op.goal(2.0, 1.0, 0.0, frame_id="map")  # ENU 2 m east, 1 m north, facing east
            op.cmd_vel(0.2, 0.05, 0.1)
            op.arm(True)
        odoms += op.take("odom")
        tfs += [t for m in op.take("tf") for t in m.transforms]
        static += [t for m in op.take("tf_static") for t in m.transforms]
        if extra is None and odoms and tfs and static:
            extra = time.monotonic() + 1.0  # a little longer, for the loop to see the commands
        k += 1
        time.sleep(0.01)
    stamps = {(t.header.stamp.sec, t.header.stamp.nanosec): t for t in tfs}
    key = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)
    both = [m for m in odoms if key(m) in stamps]  # odometries whose TF arrived too
    o = both[-1] if both else odoms[-1]
    tf = stamps.get(key(o))
    print(json.dumps({
        "state": state_from_odometry(o).tolist(),
        "frames": [o.header.frame_id, o.child_frame_id],
        "tf": None if tf is None else [tf.header.frame_id, tf.child_frame_id,
                                       tf.transform.translation.x, tf.transform.translation.y],
        "position": [o.pose.pose.position.x, o.pose.pose.position.y],
        "static": [[t.header.frame_id, t.child_frame_id] for t in static],
        "covariance0": o.pose.covariance[0],
        "n": [len(odoms), len(both)],
    }), flush=True)
    """
)


class _RecordingStack(FakeStack):
    """The fake stack, remembering the command each tick was given."""

    def tick(self, t, pose, imu, command):
        self.last_command = command
        return super().tick(t, pose, imu, command)


def test_ros_commands_reach_the_stack_and_odometry_reaches_the_operator():
    ns = f"gnc_rt_{os.getpid()}"
    peer = subprocess.Popen(
        [sys.executable, "-c", PEER, ns], stdout=subprocess.PIPE, text=True, env=ENV
    )
    udp = None
    try:
        assert peer.stdout.readline().strip() == "ready"
        cfg = load_config(default_config_path("voyager"))
        cal = build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))
        bridge = dds.DdsBridge(cal.names, namespace=ns, commands=True)
        udp = UdpCommandSource("127.0.0.1:0", initial=Command(mode="idle"))
        lc = LoopConfig(rate_hz=50.0, stale_pose_s=0.05, arm_on_start=False)
        commands = bridge.command_source(udp, envelope=cfg.envelope, modes=lc.modes)
        stack = _RecordingStack(thrust_matrix_3dof(cal.specs), dt=lc.dt)
        loop = HardwareLoop(
            stack=stack,
            calibration=cal,
            pose_source=ScriptedPoseSource([np.array(POSE_NED)] * 100_000),
            actuator_sink=RecordingSink(cal.n_channels),
            config=lc,
            command_source=commands,
            clock=SteppedClock(),
            initial_command=Command(mode="idle"),
            hooks=[bridge],
        )
        armed_at = None
        deadline = time.monotonic() + 60.0
        while peer.poll() is None and time.monotonic() < deadline:
            rec = loop.step()
            if rec.armed and armed_at is None:
                armed_at = rec.k
            time.sleep(0.005)
        loop.shutdown()
        out, _ = peer.communicate(timeout=30)
        report = json.loads(out.strip().splitlines()[-1])
    finally:
        if peer.poll() is None:
            peer.kill()
            peer.communicate(timeout=10)
        if udp is not None:
            udp.close()
    # the operator's commands reached the stack through the command path, and armed the loop
    assert armed_at is not None, "the ROS arm request never armed the loop"
    cmd = stack.last_command
    assert cmd.mode == "dp" and loop.command.mode == "dp"
    np.testing.assert_allclose(cmd.eta_ref, [1.0, 2.0, math.pi / 2], atol=1e-12)  # NED goal
    np.testing.assert_allclose(cmd.nu_ref, [0.2, -0.05, -0.1], atol=1e-12)  # FRD velocity
    ports = loop.stats.ports
    assert ports["ros"]["valid"] >= 4 and ports["ros"]["dropped"].get("frame", 0) >= 1
    assert set(ports["ros"]["dropped"]) == {"frame"} and "command" in ports
    # the loop's odometry reached the operator in ENU odom / FLU base_link, with its TF
    assert report["frames"] == ["odom", "base_link"]
    np.testing.assert_allclose(report["state"][:3], POSE_NED, atol=1e-9)
    np.testing.assert_allclose(report["position"], [POSE_NED[1], POSE_NED[0]], atol=1e-12)
    assert report["tf"] is not None, "no TF with the odometry's stamp"
    assert report["tf"][:2] == ["odom", "base_link"] and report["tf"][2:] == report["position"]
    assert ["map", "odom"] in report["static"]
    assert report["covariance0"] == -1.0  # the fake stack has no covariance: unknown


def test_hardware_run_takes_ros_commands_through_its_command_port(tmp_path):
    """``gnc hardware run`` with ``[dds] commands = true``: the operator's messages are read
    (the ``ros`` port line of the exit summary) and a goal in an unknown frame is counted."""
    ns = f"gnc_cli_{os.getpid()}"
    argv = [
        sys.executable, "-m", "gnc", "hardware", "run", "--vessel", "voyager", "--stack",
        "fake", "--duration", "4", "--log", str(tmp_path / "log"),
        "--set", 'actuators.sink="udp"', "--set", 'actuators.target="127.0.0.1:9"',
        "--set", 'pose.bind="127.0.0.1:0"', "--set", 'commands.bind="127.0.0.1:0"',
        "--set", "dds.enabled=true", "--set", "dds.commands=true",
        "--set", f'dds.namespace="{ns}"', "--dds-loopback",
    ]  # fmt: skip
    run = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        op = dds.RosOperator(namespace=ns)
        odoms = []
        while run.poll() is None:
            op.mode("dp")
            op.goal(2.0, 1.0, 0.0, frame_id="ned")  # NED data has no place on ROS: dropped
            odoms += op.take("odom")
            time.sleep(0.1)
        out, err = run.communicate(timeout=30)
    finally:
        if run.poll() is None:
            run.kill()
            run.communicate(timeout=10)
    assert run.returncode == 0, err[-2000:]
    line = next(ln for ln in out.splitlines() if ln.startswith("ros port:"))
    valid = int(line.split(",")[1].split()[0])
    assert valid >= 1 and "'frame'" in line, line
    assert "any participant of ROS domain" in err  # the open-domain warning
    assert odoms and odoms[-1].header.frame_id == "odom"
