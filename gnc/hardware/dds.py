"""ROS 2 interoperability over DDS without a ROS installation (Cyclone DDS Python).

ROS 2 maps a topic ``/a/b`` to the DDS topic ``rt/a/b`` and a message ``pkg/msg/Name`` to the
DDS type ``pkg::msg::dds_::Name_``; the structs below mirror the ROS 2 Humble IDL field by
field (final extensibility, plain CDR), so ROS 2 nodes on the same domain exchange data with
them. Frames follow REP-103 / REP-105 (conversions: `hardware.ros_frames`): the world frame is
ENU, the body frame ``base_link`` FLU. Published by `DdsBridge` (topics under its namespace
unless absolute):

- ``measurement/odom``: ``nav_msgs/Odometry``, ``header.frame_id`` ``odom``, child
  ``base_link``; ENU pose, FLU body twist, covariances from the EKF (6x6 row-major; heave,
  roll, pitch unobserved: variance 1e6; passive observer: unknown, ``-1`` in element 0);
- ``/tf``: ``tf2_msgs/TFMessage`` ``odom -> base_link`` with the odometry's stamp;
  ``/tf_static``: ``map -> odom`` identity (the basin's motion-capture frame is ``map``; the
  estimate is already globally referenced, so ``odom`` coincides with it), transient local;
- ``control/force/command``: ``geometry_msgs/WrenchStamped`` (commanded ``tau``, ``base_link``);
- ``thruster/<name>/command``: ``geometry_msgs/WrenchStamped`` (the force the thruster is
  commanded to produce after the calibration limits, ``base_link``).

Subscribed when commands are enabled (`DdsBridge.command_source`, `hardware.ros_commands`):
``goal_pose`` (``geometry_msgs/PoseStamped`` in ``odom`` or ``map``), ``cmd_vel``
(``geometry_msgs/Twist``, FLU), ``control/arm`` (``std_msgs/Bool``), ``control/mode``
(``std_msgs/String``). Every message is stamped from the loop's clock: the wall time at the
bridge's first tick plus the tick's loop time. The domain is ``ROS_DOMAIN_ID`` (default 0).

`loopback_config` is the ``CYCLONEDDS_URI`` that makes Cyclone discover peers on ``lo`` with
multicast off (needed on these machines); set it before the first participant is created
(`use_loopback`). Importing this module without the ``cyclonedds`` package raises
`gnc.errors.DependencyError` saying how to get it.
"""

# no "from __future__ import annotations": cyclonedds resolves the IDL field types at run time

import logging
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, DependencyError
from gnc.hardware import ros_frames as rf

try:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct, types
    from cyclonedds.idl import annotations as annotate
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader, InvalidSample
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration
except (ImportError, OSError) as _exc:  # the package, or its C library, is missing
    raise DependencyError(
        f"ROS 2 over DDS needs the cyclonedds package ({type(_exc).__name__}: {_exc}): "
        "pip install 'basin-gnc[dds]' on x86_64; on a Raspberry Pi build it against the ROS 2 "
        "install's Cyclone DDS or a cyclonedds-c build (CYCLONEDDS_HOME=<prefix> pip install "
        "cyclonedds --no-binary cyclonedds), see gnc/hardware/README.md, ROS 2"
    ) from None

__all__ = [
    "Bool",
    "DdsBridge",
    "Header",
    "Odometry",
    "PoseStamped",
    "RosOperator",
    "String",
    "TFMessage",
    "Time",
    "TransformStamped",
    "Twist",
    "Vector3",
    "Wrench",
    "WrenchStamped",
    "bridge_from_config",
    "loopback_config",
    "odometry_from_state",
    "ros_domain_id",
    "ros_topic",
    "stamp_from_seconds",
    "state_from_odometry",
    "tau_from_wrench",
    "transform_from_state",
    "use_loopback",
    "wrench_from_tau",
]

log = logging.getLogger(__name__)

#: Largest ROS_DOMAIN_ID (the DDS port mapping allows 0..232).
MAX_DOMAIN_ID = 232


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
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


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


@dataclass
@annotate.final
class WrenchStamped(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    header: Header = field(default_factory=Header)
    wrench: Wrench = field(default_factory=Wrench)


@dataclass
@annotate.final
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
@annotate.final
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
@annotate.final
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: types.sequence[TransformStamped] = field(default_factory=list)


@dataclass
@annotate.final
class Bool(IdlStruct, typename="std_msgs::msg::dds_::Bool_"):
    data: bool = False


@dataclass
@annotate.final
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str = ""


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


def ros_domain_id(env: Mapping[str, str] | None = None) -> int:
    """The DDS domain of ``ROS_DOMAIN_ID`` (default 0 when unset or empty).

    Raises
    ------
    ArgumentError
        The variable is not an integer in ``0..232``.
    """
    text = (os.environ if env is None else env).get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    try:
        value = int(text, 10)
    except ValueError:
        raise ArgumentError(
            f"ROS_DOMAIN_ID must be an integer 0..{MAX_DOMAIN_ID}, got {text[:20]!r}"
        ) from None
    if not 0 <= value <= MAX_DOMAIN_ID:
        raise ArgumentError(f"ROS_DOMAIN_ID must be in 0..{MAX_DOMAIN_ID}, got {value}")
    return value


def ros_topic(name: str, namespace: str = "") -> str:
    """DDS topic of a ROS 2 topic: ``ros_topic("measurement/odom", "voyager")`` is
    ``"rt/voyager/measurement/odom"``."""
    parts = [p for p in (namespace.strip("/"), name.strip("/")) if p]
    return "rt/" + "/".join(parts)


def stamp_from_seconds(t: float) -> Time:
    """``builtin_interfaces/Time`` of ``t`` [s] since the epoch (nanoseconds rounded)."""
    sec = math.floor(float(t))
    ns = round((float(t) - sec) * 1e9)  # the fraction alone: no rounding of the seconds
    return Time(sec=int(sec) + ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _quat(q: np.ndarray) -> Quaternion:
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _vec(v: np.ndarray) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _covariances(P: np.ndarray | None) -> tuple[list[float], list[float]]:
    if P is None:
        unknown = rf.unknown_covariance().ravel().tolist()
        return unknown, list(unknown)
    P = np.asarray(P, dtype=float)
    return (
        rf.pose_covariance_enu(P[:3, :3]).ravel().tolist(),
        rf.twist_covariance_flu(P[3:6, 3:6]).ravel().tolist(),
    )


def odometry_from_state(
    x: np.ndarray,
    *,
    t_wall: float,
    P: np.ndarray | None = None,
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
) -> Odometry:
    """Odometry (REP-105) of a 3 DOF state ``[x, y, psi, u, v, r]`` (NED, body FRD).

    Parameters
    ----------
    x : array_like, shape (6,)
        The estimate [m, m, rad, m/s, m/s, rad/s].
    t_wall : float
        Stamp [s since the epoch].
    P : array_like, shape (6, 6), optional
        Covariance of ``x`` (EKF); None: unknown (``-1`` in element 0 of both covariances).
    frame_id, child_frame_id : str
        The ENU world frame and the FLU body frame.

    Returns
    -------
    Odometry
        ENU position ``(y, x, 0)``, attitude of yaw ``pi/2 - psi``, FLU twist ``(u, -v, 0)``,
        ``(0, 0, -r)``; covariances `hardware.ros_frames.pose_covariance_enu` /
        `twist_covariance_flu`.
    """
    x = np.asarray(x, dtype=float)
    pose_cov, twist_cov = _covariances(P)
    p_enu = rf.enu_from_ned([x[0], x[1], 0.0])
    pose = Pose(
        position=Point(x=float(p_enu[0]), y=float(p_enu[1]), z=float(p_enu[2])),
        orientation=_quat(rf.vessel_quaternion_enu_flu(0.0, 0.0, x[2])),
    )
    twist = Twist(
        linear=_vec(rf.flu_from_frd([x[3], x[4], 0.0])),
        angular=_vec(rf.flu_from_frd([0.0, 0.0, x[5]])),
    )
    return Odometry(
        header=Header(stamp=stamp_from_seconds(t_wall), frame_id=frame_id),
        child_frame_id=child_frame_id,
        pose=PoseWithCovariance(pose=pose, covariance=pose_cov),
        twist=TwistWithCovariance(twist=twist, covariance=twist_cov),
    )


def state_from_odometry(msg: Any) -> np.ndarray:
    """Inverse of `odometry_from_state`: the NED/FRD state ``[x, y, psi, u, v, r]``."""
    p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    psi = rf.yaw_ned_from_enu(rf.yaw_from_quaternion([q.x, q.y, q.z, q.w]))
    return np.array([p.y, p.x, psi, tw.linear.x, -tw.linear.y, -tw.angular.z])


def transform_from_state(
    x: np.ndarray, *, t_wall: float, frame_id: str = "odom", child_frame_id: str = "base_link"
) -> TransformStamped:
    """The TF ``frame_id -> child_frame_id`` of a 3 DOF NED state (the odometry's pose)."""
    x = np.asarray(x, dtype=float)
    return TransformStamped(
        header=Header(stamp=stamp_from_seconds(t_wall), frame_id=frame_id),
        child_frame_id=child_frame_id,
        transform=Transform(
            translation=_vec(rf.enu_from_ned([x[0], x[1], 0.0])),
            rotation=_quat(rf.vessel_quaternion_enu_flu(0.0, 0.0, x[2])),
        ),
    )


def wrench_from_tau(
    tau: np.ndarray, *, t_wall: float = 0.0, frame_id: str = "base_link"
) -> WrenchStamped:
    """Body load ``[X, Y, N]`` (FRD) [N, N, N m] -> WrenchStamped in the FLU body frame:
    force ``(X, -Y, 0)``, torque ``(0, 0, -N)``."""
    tau = np.asarray(tau, dtype=float).reshape(-1)
    return WrenchStamped(
        header=Header(stamp=stamp_from_seconds(t_wall), frame_id=frame_id),
        wrench=Wrench(
            force=_vec(rf.flu_from_frd([tau[0], tau[1], 0.0])),
            torque=_vec(rf.flu_from_frd([0.0, 0.0, tau[2]])),
        ),
    )


def tau_from_wrench(msg: Any) -> np.ndarray:
    """Inverse of `wrench_from_tau`: ``[X, Y, N]`` (FRD) of a (stamped) wrench in FLU."""
    w = getattr(msg, "wrench", msg)
    return np.array([w.force.x, -w.force.y, -w.torque.z])


def ros_qos() -> Qos:
    """The ROS 2 default QoS: reliable, volatile, keep last 10."""
    return Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(10))


def static_qos() -> Qos:
    """The QoS of ``/tf_static`` (tf2's static broadcaster): reliable, transient local, keep
    last 1, so a listener that joins later still receives the static transforms."""
    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1),
    )


@dataclass(frozen=True)
class _Frames:
    map: str
    odom: str
    base: str

    @classmethod
    def of(cls, prefix: str) -> "_Frames":
        p = prefix.strip("/")
        p = f"{p}/" if p else ""
        return cls(map="map", odom=f"{p}odom", base=f"{p}base_link")


#: ROS topic and message type of each command the bridge subscribes to.
_COMMAND_TOPICS = {
    "goal": ("goal_pose", PoseStamped),
    "cmd_vel": ("cmd_vel", Twist),
    "arm": ("control/arm", Bool),
    "mode": ("control/mode", String),
}


class DdsBridge:
    """Publishes the loop's estimate, TF, force and thruster commands (a `TickHook`) and,
    with ``commands``, receives goal pose, velocity, arm and mode commands (module docstring).

    Parameters
    ----------
    thruster_names : sequence of str
        One ``thruster/<name>/command`` topic each.
    namespace : str, optional
        ROS namespace prefix of every topic except ``/tf`` and ``/tf_static``.
    domain_id : int, optional
        DDS domain; default ``ROS_DOMAIN_ID`` (`ros_domain_id`).
    publish_every : int, optional
        Publish on every n-th tick.
    frame_prefix : str, optional
        Prefix of the vessel's frames (``"voyager"``: ``voyager/odom``, ``voyager/base_link``;
        ``map`` is shared).
    subscribe : bool, optional
        Also read the published topics back (`take`; tests, peers).
    commands : bool, optional
        Subscribe to the command topics (`command_source`).
    participant : cyclonedds.domain.DomainParticipant, optional
        An existing participant to use (its domain; ``domain_id`` is ignored).
    """

    def __init__(
        self,
        thruster_names: Sequence[str],
        *,
        namespace: str = "",
        domain_id: int | None = None,
        publish_every: int = 1,
        frame_prefix: str = "",
        subscribe: bool = False,
        commands: bool = False,
        participant: Any = None,
    ) -> None:
        if int(publish_every) < 1:
            raise ArgumentError(f"publish_every must be >= 1, got {publish_every}")
        if participant is not None:
            self.dp, self.domain_id = participant, int(participant.get_domain_id())
        else:
            self.domain_id = ros_domain_id() if domain_id is None else int(domain_id)
            self.dp = DomainParticipant(self.domain_id)
        qos = ros_qos()
        self.names = tuple(thruster_names)
        self.publish_every = int(publish_every)
        self.frames = _Frames.of(frame_prefix)
        ns = namespace

        def topic(name: str, kind: type, q: Qos = qos) -> Any:
            # "/tf", "/tf_static": global names, outside the namespace
            return Topic(self.dp, ros_topic(name, "" if name.startswith("/") else ns), kind, qos=q)

        self._topics = {
            "odom": topic("measurement/odom", Odometry),
            "tf": topic("/tf", TFMessage),
            "force": topic("control/force/command", WrenchStamped),
            **{f"thruster/{n}": topic(f"thruster/{n}/command", WrenchStamped) for n in self.names},
        }
        self._writers = {k: DataWriter(self.dp, t, qos=qos) for k, t in self._topics.items()}
        sq = static_qos()
        self._t_static = topic("/tf_static", TFMessage, sq)
        self._w_static = DataWriter(self.dp, self._t_static, qos=sq)
        self.readers: dict[str, Any] = {}
        if subscribe:
            self.readers = {k: DataReader(self.dp, t, qos=qos) for k, t in self._topics.items()}
        self.command_readers: dict[str, Any] = {}
        if commands:
            for key, (name, kind) in _COMMAND_TOPICS.items():
                self.command_readers[key] = DataReader(self.dp, topic(name, kind), qos=qos)
        self._k = 0
        self.n_errors = 0
        self._epoch: float | None = None
        self._static_sent = False

    # -- publishing -------------------------------------------------------------------------
    def _publish_static(self, t_wall: float) -> None:
        tf = TransformStamped(
            header=Header(stamp=stamp_from_seconds(t_wall), frame_id=self.frames.map),
            child_frame_id=self.frames.odom,
        )
        self._w_static.write(TFMessage(transforms=[tf]))
        self._static_sent = True

    def publish(
        self,
        *,
        x_hat: np.ndarray | None,
        tau_cmd: np.ndarray | None,
        P_hat: np.ndarray | None = None,
        thruster_forces: Mapping[str, np.ndarray] | None = None,
        t_wall: float | None = None,
    ) -> None:
        """Publish what is given, all with the stamp ``t_wall`` [s since the epoch; default
        now]: odometry and TF of ``x_hat`` (with covariance ``P_hat``, (6, 6), or unknown),
        the force command ``tau_cmd``, thruster forces as body FRD ``(Fx, Fy)`` [N]."""
        tw = time.time() if t_wall is None else float(t_wall)
        if not self._static_sent:
            self._publish_static(tw)
        fr = self.frames
        w = self._writers
        if x_hat is not None and np.size(x_hat) >= 6:
            x = np.asarray(x_hat, dtype=float)
            w["odom"].write(
                odometry_from_state(x, t_wall=tw, P=P_hat, frame_id=fr.odom, child_frame_id=fr.base)
            )
            tf = transform_from_state(x, t_wall=tw, frame_id=fr.odom, child_frame_id=fr.base)
            w["tf"].write(TFMessage(transforms=[tf]))
        if tau_cmd is not None:
            w["force"].write(wrench_from_tau(tau_cmd, t_wall=tw, frame_id=fr.base))
        for n, fxy in (thruster_forces or {}).items():
            f = np.asarray(fxy, dtype=float)
            w[f"thruster/{n}"].write(
                wrench_from_tau([f[0], f[1], 0.0], t_wall=tw, frame_id=fr.base)
            )

    def stamp(self, t_loop: float) -> float:
        """Stamp [s since the epoch] of the tick at loop time ``t_loop`` [s]: the wall time at
        the first tick plus the loop time, so stamps advance with the loop's clock."""
        if self._epoch is None:
            self._epoch = time.time() - float(t_loop)
        return self._epoch + float(t_loop)

    def on_tick(self, record: Any) -> None:
        """`hardware.loop.TickHook`: publish estimate, TF, command and applied thruster forces.

        Telemetry never stops the loop: a failing publication is logged and counted in
        ``n_errors``, and the tick goes on."""
        try:
            self._on_tick(record)
        except Exception:
            self.n_errors += 1
            if self.n_errors & (self.n_errors - 1) == 0:  # 1, 2, 4, ...: a flood stays quiet
                log.exception("DDS bridge: publishing failed (%d so far)", self.n_errors)

    def _on_tick(self, record: Any) -> None:
        self._k += 1
        stamp = self.stamp(record.t)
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
            P_hat=None if out is None else getattr(out, "P_hat", None),
            tau_cmd=None if out is None else out.tau_cmd,
            thruster_forces=forces,
            t_wall=stamp,
        )

    # -- receiving --------------------------------------------------------------------------
    def poll_commands(self, max_per_topic: int = 16) -> dict[str, list[Any]]:
        """The command samples received since the last call, per topic (non-blocking); the
        instance-state notifications DDS interleaves (a writer that left) are skipped."""
        return {k: _valid(r.take(N=int(max_per_topic))) for k, r in self.command_readers.items()}

    def command_source(self, inner: Any = None, **kwargs: Any) -> Any:
        """A `hardware.ros_commands.RosCommandSource` reading this bridge's command topics on
        top of ``inner`` (the UDP command port); goals in ``map`` or ``odom`` are accepted.

        Raises
        ------
        ArgumentError
            The bridge was made without ``commands=True``.
        """
        from gnc.hardware.ros_commands import RosCommandSource

        if not self.command_readers:
            raise ArgumentError(
                "the DDS bridge has no command readers: create it with commands=True"
            )
        kwargs.setdefault("goal_frames", (self.frames.odom, self.frames.map))
        return RosCommandSource(self.poll_commands, inner=inner, **kwargs)

    def take(self, which: str) -> list[Any]:
        """Samples received on a subscribed topic (``"odom"``, ``"tf"``, ``"force"``,
        ``"thruster/<n>"``)."""
        return _valid(self.readers[which].take(N=100))

    def close(self) -> None:
        # cyclonedds entities are freed with the participant
        self.readers.clear()
        self.command_readers.clear()


def _valid(samples: Sequence[Any]) -> list[Any]:
    """The data samples of a ``take`` (without DDS instance-state notifications)."""
    return [s for s in samples if not isinstance(s, InvalidSample)]


def bridge_from_config(
    section: Mapping[str, Any], thruster_names: Sequence[str], *, loopback: bool = False
) -> DdsBridge:
    """The `DdsBridge` of a hardware configuration's ``[dds]`` table (`hardware.config`);
    ``loopback`` sets `use_loopback` first. With ``commands = true`` it warns that any
    participant of the domain may command the vessel (DDS has no authentication here)."""
    if loopback:
        use_loopback()
    bridge = DdsBridge(
        thruster_names,
        namespace=str(section["namespace"]),
        publish_every=int(section["publish_every"]),
        frame_prefix=str(section["frame_prefix"]),
        commands=bool(section["commands"]),
    )
    if bridge.command_readers:
        log.warning(
            "[dds] commands = true: any participant of ROS domain %d may send goal_pose, "
            "cmd_vel, control/arm and control/mode (isolate the domain or the network)",
            bridge.domain_id,
        )
    return bridge


class RosOperator:
    """A second participant that drives a `DdsBridge` as a ROS 2 tool would: publishes goal
    poses, velocity, arm and mode commands and reads odometry and TF (tests, operator scripts
    without ROS).

    Parameters
    ----------
    namespace : str, optional
        The bridge's namespace.
    domain_id : int, optional
        Default ``ROS_DOMAIN_ID``.
    """

    def __init__(self, *, namespace: str = "", domain_id: int | None = None) -> None:
        self.dp = DomainParticipant(ros_domain_id() if domain_id is None else int(domain_id))
        qos = ros_qos()
        self.writers = {
            key: DataWriter(
                self.dp, Topic(self.dp, ros_topic(name, namespace), kind, qos=qos), qos=qos
            )
            for key, (name, kind) in _COMMAND_TOPICS.items()
        }
        self.readers = {
            "odom": DataReader(
                self.dp,
                Topic(self.dp, ros_topic("measurement/odom", namespace), Odometry, qos=qos),
                qos=qos,
            ),
            "tf": DataReader(
                self.dp, Topic(self.dp, ros_topic("/tf"), TFMessage, qos=qos), qos=qos
            ),
        }
        sq = static_qos()
        self.readers["tf_static"] = DataReader(
            self.dp, Topic(self.dp, ros_topic("/tf_static"), TFMessage, qos=sq), qos=sq
        )

    def goal(self, x_enu: float, y_enu: float, yaw_enu: float, *, frame_id: str = "map") -> None:
        """Publish a goal pose (ENU position [m], yaw [rad] about z up)."""
        q = rf.quaternion_from_yaw(yaw_enu)
        self.writers["goal"].write(
            PoseStamped(
                header=Header(stamp=stamp_from_seconds(time.time()), frame_id=frame_id),
                pose=Pose(position=Point(x=float(x_enu), y=float(y_enu)), orientation=_quat(q)),
            )
        )

    def cmd_vel(self, vx: float, vy: float, wz: float) -> None:
        """Publish a body FLU velocity command [m/s, m/s, rad/s]."""
        self.writers["cmd_vel"].write(
            Twist(linear=Vector3(x=float(vx), y=float(vy)), angular=Vector3(z=float(wz)))
        )

    def arm(self, on: bool = True) -> None:
        """Publish an arm (True) or disarm (False) request."""
        self.writers["arm"].write(Bool(data=bool(on)))

    def mode(self, mode: str) -> None:
        """Publish a mode request."""
        self.writers["mode"].write(String(data=str(mode)))

    def take(self, which: str) -> list[Any]:
        """Samples received on ``"odom"``, ``"tf"`` or ``"tf_static"``."""
        return _valid(self.readers[which].take(N=100))
