"""ROS 2 commands into the loop's one command path: goal pose, velocity command, arm, mode.

`RosCommandSource` is the loop's `hardware.interfaces.CommandSource` when ROS 2 commands are
enabled (``[dds] commands = true``). Each `read` first reads the wrapped source (the UDP
command port, `hardware.netproto.UdpCommandSource`), then polls the DDS readers without
blocking (at most ``max_per_read`` samples per topic; the readers keep the newest 10, so a
flood is bounded) and applies every valid message on top, in the order mode, goal pose,
velocity, arm/disarm. Both paths share ONE command state: the fields a ROS message sets are
written into the wrapped source's ``state`` too, so a later UDP datagram that leaves a field
out keeps the value ROS set (and the other way round), exactly as two UDP senders would.

Messages (ROS 2 topics under the bridge's namespace; types as in ROS 2 Humble):

``goal_pose`` (``geometry_msgs/PoseStamped``)
    ``header.frame_id`` must be one of the accepted ENU world frames (``odom`` or ``map``,
    with the bridge's frame prefix; a leading ``/`` is ignored), else dropped (``frame``). The
    position and the yaw of the quaternion (projected on the horizontal plane) become the NED
    goal ``eta_ref = [y_enu, x_enu, pi/2 - yaw_enu]`` (`hardware.ros_frames`); ``z`` is ignored.
``cmd_vel`` (``geometry_msgs/Twist``, body FLU)
    ``nu_ref = [linear.x, -linear.y, -angular.z]`` (body FRD); ``linear.z``, ``angular.x``,
    ``angular.y`` are not actuated and ignored (they must still be finite).
``control/arm`` (``std_msgs/Bool``)
    ``true`` requests arm (honoured by the watchdog only if every check passes), ``false``
    disarms (a disarm in the same tick wins).
``control/mode`` (``std_msgs/String``)
    One of the loop's modes (``LoopConfig.modes``).

Every value passes the same checks as a UDP datagram: finite numbers, the set-point envelope
(`gnc.rt.reference_guard.ReferenceEnvelope.violation` of ``eta_r`` / ``nu_d``; the stack's own
guard checks them again), a known mode. A message is either valid or dropped and counted by
reason in `stats` (port ``"ros"``: ``frame``, ``non_finite``, ``range``, ``value``, ``type``,
``size``, ``internal``; `hardware.portguard.PortStats`); nothing that arrives raises into the
loop.

Only NumPy and the standard library are imported; the DDS side (`hardware.dds`) hands the
decoded samples in through ``poll``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from gnc.errors import ArgumentError
from gnc.hardware.interfaces import Command, CommandSource
from gnc.hardware.portguard import DatagramError, PortStats
from gnc.hardware.ros_frames import yaw_from_quaternion, yaw_ned_from_enu
from gnc.rt.reference_guard import ReferenceEnvelope

__all__ = ["COMMAND_TOPICS", "RosCommandSource", "goal_fields", "velocity_fields"]

log = logging.getLogger(__name__)

#: The command topics, in the order their messages are applied within one tick.
COMMAND_TOPICS = ("mode", "goal", "cmd_vel", "arm")
_MAX_MODE_CHARS = 64


def _finite(*values: float) -> bool:
    return all(isinstance(v, float | int) and math.isfinite(v) for v in values)


def goal_fields(msg: Any, frames: Iterable[str], envelope: ReferenceEnvelope) -> np.ndarray:
    """The NED goal ``eta_ref = [x, y, psi]`` [m, m, rad] of a ``geometry_msgs/PoseStamped``
    given in one of the ENU world ``frames``.

    Raises
    ------
    DatagramError
        With the reason ``frame`` (a frame the node cannot convert), ``non_finite``,
        ``value`` (a zero quaternion) or ``range`` (outside the set-point envelope).
    """
    frame = str(msg.header.frame_id).lstrip("/")
    if frame not in tuple(frames):
        raise DatagramError("frame", f"goal frame_id {frame[:40]!r} is not one of {tuple(frames)}")
    p, q = msg.pose.position, msg.pose.orientation
    if not _finite(p.x, p.y, p.z, q.x, q.y, q.z, q.w):
        raise DatagramError("non_finite", "goal pose has a NaN or inf entry")
    try:
        yaw_enu = yaw_from_quaternion([q.x, q.y, q.z, q.w])
    except ArgumentError as exc:
        raise DatagramError("value", f"goal orientation: {exc}") from None
    eta = np.array([float(p.y), float(p.x), yaw_ned_from_enu(yaw_enu)])
    if envelope.violation("eta_r", eta) is not None:
        raise DatagramError("range", "goal pose outside the set-point envelope")
    return eta


def velocity_fields(msg: Any, envelope: ReferenceEnvelope) -> np.ndarray:
    """The body FRD velocity reference ``nu_ref = [u, v, r]`` [m/s, m/s, rad/s] of a
    ``geometry_msgs/Twist`` in the body FLU frame.

    Raises
    ------
    DatagramError
        ``non_finite`` or ``range`` (outside the envelope's ``nu_max``).
    """
    lin, ang = msg.linear, msg.angular
    if not _finite(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z):
        raise DatagramError("non_finite", "cmd_vel has a NaN or inf entry")
    nu = np.array([float(lin.x), -float(lin.y), -float(ang.z)])
    if envelope.violation("nu_d", nu) is not None:
        raise DatagramError("range", "cmd_vel outside the set-point envelope")
    return nu


class RosCommandSource:
    """`CommandSource`: the wrapped source's commands, then the ROS 2 commands (module
    docstring).

    Parameters
    ----------
    poll : callable
        ``poll(max_per_read)`` -> mapping of topic (`COMMAND_TOPICS`) to the samples received
        since the last call (decoded messages, oldest first); must not block.
    inner : CommandSource, optional
        The UDP command port (or any source); its ``state`` attribute, if it has one, is the
        shared command state.
    initial : Command, optional
        State before the first command (default: ``inner.state`` or ``Command()``).
    envelope : gnc.rt.reference_guard.ReferenceEnvelope, optional
        Admissible goal (``eta_r``) and velocity (``nu_d``); default the basin's.
    modes : sequence of str
        Admissible modes.
    goal_frames : sequence of str
        ENU world frames a goal pose may be given in (``odom`` and ``map``, prefixed).
    max_per_read : int
        Samples taken per topic and tick at most.

    Attributes
    ----------
    stats : hardware.portguard.PortStats
        Messages received, valid, dropped by reason (port ``"ros"``).
    ports : tuple of PortStats
        This port's and the wrapped source's counters (the loop reports each).
    """

    def __init__(
        self,
        poll: Callable[[int], Mapping[str, Sequence[Any]]],
        *,
        inner: CommandSource | None = None,
        initial: Command | None = None,
        envelope: ReferenceEnvelope | None = None,
        modes: Sequence[str] = ("safe", "idle", "dp", "velocity", "manual"),
        goal_frames: Sequence[str] = ("odom", "map"),
        max_per_read: int = 16,
    ) -> None:
        self.poll = poll
        self.inner = inner
        self.state = initial or getattr(inner, "state", None) or Command()
        self.envelope = envelope or ReferenceEnvelope()
        self.modes = tuple(str(m) for m in modes)
        self.goal_frames = tuple(str(f).lstrip("/") for f in goal_frames)
        self.max_per_read = int(max_per_read)
        if self.max_per_read < 1:
            raise ArgumentError(f"max_per_read must be >= 1, got {max_per_read}")
        self.stats = PortStats("ros")

    @property
    def ports(self) -> tuple[PortStats, ...]:
        inner = getattr(self.inner, "stats", None)
        return (self.stats,) if inner is None else (inner, self.stats)

    def _fields(self, topic: str, msg: Any) -> dict[str, object]:
        if topic == "goal":
            return {"eta_ref": goal_fields(msg, self.goal_frames, self.envelope)}
        if topic == "cmd_vel":
            return {"nu_ref": velocity_fields(msg, self.envelope)}
        if topic == "arm":
            if type(msg.data) is not bool:
                raise DatagramError("type", "control/arm must be a std_msgs/Bool")
            return {"arm": True} if msg.data else {"disarm": True}
        if topic == "mode":
            mode = msg.data
            if not isinstance(mode, str):
                raise DatagramError("type", "control/mode must be a std_msgs/String")
            if len(mode) > _MAX_MODE_CHARS:
                raise DatagramError("size", f"mode of {len(mode)} characters")
            if mode not in self.modes:
                raise DatagramError("value", f"mode {mode[:20]!r} not in {self.modes}")
            return {"mode": mode}
        raise ArgumentError(f"unknown ROS command topic {topic!r}; the topics are {COMMAND_TOPICS}")

    def _accept(self, topic: str, msg: Any) -> dict[str, object]:
        try:
            kw = self._fields(topic, msg)
        except DatagramError as exc:
            self.stats.drop(exc.reason, f"{topic}: {exc}")
            return {}
        except Exception:  # untrusted input: a conversion bug must not stop the loop
            log.exception("ros port: %s message failed", topic)
            self.stats.drop("internal")
            return {}
        self.stats.valid()
        return kw

    def _take(self) -> Mapping[str, Sequence[Any]]:
        try:
            return self.poll(self.max_per_read)
        except Exception:  # a reader that fails (a malformed sample) is counted, never raised
            log.exception("ros port: reading the DDS topics failed")
            self.stats.drop("internal")
            return {}

    def read(self, now: float) -> Command | None:
        """The command state after the wrapped source's and every valid ROS message since the
        last call (``arm`` / ``disarm`` true if any asked), or ``None`` if neither had one."""
        got = self.inner.read(now) if self.inner is not None else None
        if got is not None:
            self.state = replace(got, arm=False, disarm=False)
        samples = self._take()
        kw: dict[str, object] = {}
        arm = disarm = False
        for topic in COMMAND_TOPICS:
            for msg in samples.get(topic, ()):
                f = self._accept(topic, msg)
                arm |= bool(f.pop("arm", False))
                disarm |= bool(f.pop("disarm", False))
                kw.update(f)
        if not kw and not arm and not disarm:
            return got
        self.state = replace(self.state, t_rx=now, **kw)
        if kw and getattr(self.inner, "state", None) is not None:
            self.inner.state = replace(self.inner.state, **kw)  # the one shared state
        return replace(
            self.state,
            arm=arm or bool(got is not None and got.arm),
            disarm=disarm or bool(got is not None and got.disarm),
        )

    def close(self) -> None:
        """Close the wrapped source (the DDS readers belong to the bridge)."""
        if self.inner is not None and hasattr(self.inner, "close"):
            self.inner.close()
