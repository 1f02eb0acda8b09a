"""ROS 2 interoperability over DDS without a ROS installation (Cyclone DDS Python).

ROS 2 maps a topic ``/a/b`` to the DDS topic ``rt/a/b`` and a message ``pkg/msg/Name`` to the
DDS type ``pkg::msg::dds_::Name_``; the structs below mirror the ROS 2 IDL field by field
(final extensibility, plain CDR), so ROS 2 nodes on the same domain exchange data with them:

- ``measurement/odom``: ``nav_msgs/Odometry`` (the observer estimate; NED pose, body twist),
- ``control/force/command``: ``geometry_msgs/Wrench`` (commanded ``tau``, body),
- ``thruster/<name>/command``: ``geometry_msgs/Wrench`` (the force a thruster is commanded to
  produce, body frame, after the calibration limits).

`loopback_config` is the ``CYCLONEDDS_URI`` that makes Cyclone discover peers on ``lo`` with
multicast off (needed on these machines); set it before the first participant is created
(`use_loopback`).
"""

# no "from __future__ import annotations": cyclonedds resolves the IDL field types at run time

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct, types
from cyclonedds.idl import annotations as annotate
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

__all__ = [
    "DdsBridge",
    "Header",
    "Odometry",
    "Time",
    "Vector3",
    "Wrench",
    "loopback_config",
    "odometry_from_state",
    "ros_topic",
    "state_from_odometry",
    "use_loopback",
]


@dataclass
@annotate.final
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: types.int32 = 0
    nanosec: types.uint32 = 0


@dataclass
@annotate.final
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
@annotate.final
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0


@dataclass
@annotate.final
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0
    w: types.float64 = 1.0


@dataclass
@annotate.final
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
@annotate.final
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: types.array[types.float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
@annotate.final
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0


@dataclass
@annotate.final
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
@annotate.final
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist = field(default_factory=Twist)
    covariance: types.array[types.float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
@annotate.final
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
@annotate.final
class Wrench(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    force: Vector3 = field(default_factory=Vector3)
    torque: Vector3 = field(default_factory=Vector3)


def loopback_config() -> str:
    """Cyclone DDS XML: interface ``lo``, no multicast, unicast peer 127.0.0.1."""
    return (
        "<CycloneDDS><Domain id='any'><General><Interfaces>"
        "<NetworkInterface name='lo'/></Interfaces><AllowMulticast>false</AllowMulticast>"
        "</General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
        "<MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>"
        "<Peers><Peer Address='127.0.0.1'/></Peers></Discovery></Domain></CycloneDDS>"
    )


def use_loopback() -> None:
    """Set ``CYCLONEDDS_URI`` to `loopback_config` unless the environment already sets it."""
    os.environ.setdefault("CYCLONEDDS_URI", loopback_config())


def ros_topic(name: str, namespace: str = "") -> str:
    """DDS topic of a ROS 2 topic: ``ros_topic("measurement/odom", "voyager")`` is
    ``"rt/voyager/measurement/odom"``."""
    parts = [p for p in (namespace.strip("/"), name.strip("/")) if p]
    return "rt/" + "/".join(parts)


def _stamp(t_wall: float) -> Time:
    sec = math.floor(t_wall)
    return Time(sec=int(sec), nanosec=round((t_wall - sec) * 1e9) % 1_000_000_000)


def odometry_from_state(
    x: np.ndarray, *, t_wall: float, frame_id: str = "ned", child_frame_id: str = "body"
) -> Odometry:
    """Odometry of a 3 DOF state ``[x, y, psi, u, v, r]``: NED position, yaw quaternion,
    body-frame twist."""
    psi = float(x[2])
    q = Quaternion(x=0.0, y=0.0, z=math.sin(psi / 2), w=math.cos(psi / 2))
    pose = Pose(position=Point(x=float(x[0]), y=float(x[1]), z=0.0), orientation=q)
    twist = Twist(
        linear=Vector3(x=float(x[3]), y=float(x[4]), z=0.0),
        angular=Vector3(x=0.0, y=0.0, z=float(x[5])),
    )
    return Odometry(
        header=Header(stamp=_stamp(t_wall), frame_id=frame_id),
        child_frame_id=child_frame_id,
        pose=PoseWithCovariance(pose=pose),
        twist=TwistWithCovariance(twist=twist),
    )


def state_from_odometry(msg: Odometry) -> np.ndarray:
    """Inverse of `odometry_from_state` (yaw from the quaternion)."""
    q = msg.pose.pose.orientation
    psi = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    p, tw = msg.pose.pose.position, msg.twist.twist
    return np.array([p.x, p.y, psi, tw.linear.x, tw.linear.y, tw.angular.z])


def wrench_from_tau(tau: np.ndarray) -> Wrench:
    """``[X, Y, N]`` -> Wrench (force x, y; torque z)."""
    return Wrench(
        force=Vector3(x=float(tau[0]), y=float(tau[1]), z=0.0),
        torque=Vector3(x=0.0, y=0.0, z=float(tau[2])),
    )


def ros_qos() -> Qos:
    """The ROS 2 default QoS: reliable, volatile, keep last 10."""
    return Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(10))


class DdsBridge:
    """Publishes the loop's estimate, force command and thruster commands (a `TickHook`), and
    reads the same topics (another process, or a ROS 2 node).

    Parameters
    ----------
    thruster_names : sequence of str
        One ``thruster/<name>/command`` topic each.
    namespace : str, optional
        ROS namespace prefix of every topic.
    domain_id : int, optional
        DDS domain (ROS_DOMAIN_ID), default 0.
    publish_every : int, optional
        Publish on every n-th tick.
    subscribe : bool, optional
        Also create readers for the three kinds of topic.
    """

    def __init__(
        self,
        thruster_names: list[str] | tuple[str, ...],
        *,
        namespace: str = "",
        domain_id: int = 0,
        publish_every: int = 1,
        subscribe: bool = False,
        participant: DomainParticipant | None = None,
    ) -> None:
        self.dp = participant or DomainParticipant(domain_id)
        qos = ros_qos()
        self.names = tuple(thruster_names)
        self.publish_every = int(publish_every)
        self.t_odom = Topic(self.dp, ros_topic("measurement/odom", namespace), Odometry, qos=qos)
        self.t_force = Topic(
            self.dp, ros_topic("control/force/command", namespace), Wrench, qos=qos
        )
        self.t_thr = {
            n: Topic(self.dp, ros_topic(f"thruster/{n}/command", namespace), Wrench, qos=qos)
            for n in self.names
        }
        self.w_odom = DataWriter(self.dp, self.t_odom, qos=qos)
        self.w_force = DataWriter(self.dp, self.t_force, qos=qos)
        self.w_thr = {n: DataWriter(self.dp, t, qos=qos) for n, t in self.t_thr.items()}
        self.readers: dict[str, DataReader[Any]] = {}
        if subscribe:
            self.readers["odom"] = DataReader(self.dp, self.t_odom, qos=qos)
            self.readers["force"] = DataReader(self.dp, self.t_force, qos=qos)
            for n, t in self.t_thr.items():
                self.readers[f"thruster/{n}"] = DataReader(self.dp, t, qos=qos)
        self._k = 0

    def publish(
        self,
        *,
        x_hat: np.ndarray | None,
        tau_cmd: np.ndarray | None,
        thruster_forces: dict[str, np.ndarray] | None = None,
        t_wall: float | None = None,
    ) -> None:
        """Publish what is given (thruster forces as body-frame (Fx, Fy) [N])."""
        tw = time.time() if t_wall is None else t_wall
        if x_hat is not None and np.size(x_hat) >= 6:
            self.w_odom.write(odometry_from_state(np.asarray(x_hat), t_wall=tw))
        if tau_cmd is not None:
            self.w_force.write(wrench_from_tau(tau_cmd))
        for n, fxy in (thruster_forces or {}).items():
            self.w_thr[n].write(Wrench(force=Vector3(x=float(fxy[0]), y=float(fxy[1]), z=0.0)))

    def on_tick(self, record: Any) -> None:
        """`hardware.loop.TickHook`: publish estimate, command and applied thruster forces."""
        self._k += 1
        if (self._k - 1) % self.publish_every:
            return
        out = record.output
        fr = record.frame
        forces = {}
        for i, n in enumerate(self.names):
            a = fr.angle_rad[i]
            F = fr.force_N[i]
            forces[n] = (
                np.array([F, 0.0]) if np.isnan(a) else np.array([F * math.cos(a), F * math.sin(a)])
            )
        self.publish(
            x_hat=None if out is None else out.x_hat,
            tau_cmd=None if out is None else out.tau_cmd,
            thruster_forces=forces,
        )

    def take(self, which: str) -> list[Any]:
        """Samples received on a subscribed topic (``"odom"``, ``"force"``, ``"thruster/<n>"``)."""
        return list(self.readers[which].take(N=100))

    def close(self) -> None:
        # cyclonedds entities are freed with the participant
        self.readers.clear()
