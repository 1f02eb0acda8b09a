"""ROS 2 topics in the MCAP export (``gnc log export LOG --to mcap --ros2``).

Beside the JSON channels, the MCAP file then holds the messages the DDS bridge
(`gnc.hardware.dds`) publishes on the vessel, CDR-encoded with ``ros2msg`` schemas, so that
Foxglove's 3D panel and ROS 2 tools take a gnc run like one of the lab's bags:

- ``/gnc/ros2/odom``: ``nav_msgs/msg/Odometry`` of the estimate ``x_hat`` (``odom`` ->
  ``base_link``; ENU / FLU per REP-103/105, `gnc.hardware.dds.odometry_from_state`);
- ``/gnc/ros2/odom_true``: the same of the true state ``x`` where the log has it
  (``odom`` -> ``base_link_true``);
- ``/tf``: ``tf2_msgs/msg/TFMessage`` ``odom -> base_link`` of the estimate;
- ``/gnc/ros2/force_command``: ``geometry_msgs/msg/WrenchStamped`` of ``tau_cmd`` (FLU).

Each message is stamped ``epoch + t`` (the MCAP log time). Only 3 DOF logs (``x_hat`` of 6
entries) get the odometry. Needs cyclonedds (the ``dds`` extra), whose IDL structs give the
CDR bytes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from gnc.errors import DependencyError
from gnc.rt.log_mcap import McapLogWriter
from gnc.rt.runlog import RunLog

__all__ = ["MSGDEFS", "add_ros2_topics"]

_SEP = "=" * 80 + "\n"
_DEFS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "geometry_msgs/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    "geometry_msgs/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/TwistWithCovariance": "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/Wrench": "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n",
    "geometry_msgs/Transform": (
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
    ),
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
    ),
    "nav_msgs/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
    ),
    "geometry_msgs/WrenchStamped": "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
}


def _msgdef(name: str) -> str:
    """``ros2msg`` text: the type's fields, then each dependency once (depth first)."""
    order: list[str] = []

    def visit(n: str) -> None:
        for line in _DEFS[n].splitlines():
            dep = line.split()[0].split("[")[0]
            if "/" in dep and dep not in order:
                order.append(dep)
                visit(dep)

    visit(name)
    return _DEFS[name] + "".join(f"{_SEP}MSG: {d}\n{_DEFS[d]}" for d in order)


#: ``ros2msg`` schema text of each type the export writes (``pkg/msg/Name`` -> text).
MSGDEFS = {
    f"{n.split('/')[0]}/msg/{n.split('/')[1]}": _msgdef(n)
    for n in ("nav_msgs/Odometry", "tf2_msgs/TFMessage", "geometry_msgs/WrenchStamped")
}


def _dds() -> Any:
    try:
        from gnc.hardware import dds
    except ModuleNotFoundError as exc:  # cyclonedds is the dds extra
        raise DependencyError(
            f"ROS 2 topics need cyclonedds ({exc.name} is missing): pip install 'basin-gnc[dds]'"
        ) from exc
    return dds


def _topics(log: RunLog, dds: Any) -> list[tuple[str, str, Callable[[float, int], Any]]]:
    """(topic, type, message of sample i at wall time t [s]) for what the log has."""
    out: list[tuple[str, str, Callable[[float, int], Any]]] = []
    if "x_hat" in log and log["x_hat"].shape[1:] == (6,):
        xh = log["x_hat"]

        def odom(t: float, i: int) -> Any:
            return dds.odometry_from_state(xh[i], t_wall=t)

        def tf(t: float, i: int) -> Any:
            return dds.TFMessage(transforms=[dds.transform_from_state(xh[i], t_wall=t)])

        out += [("/gnc/ros2/odom", "nav_msgs/msg/Odometry", odom)]
        out += [("/tf", "tf2_msgs/msg/TFMessage", tf)]
    if "x" in log and log["x"].shape[1:] == (6,):
        x = log["x"]

        def odom_true(t: float, i: int) -> Any:
            return dds.odometry_from_state(x[i], t_wall=t, child_frame_id="base_link_true")

        out += [("/gnc/ros2/odom_true", "nav_msgs/msg/Odometry", odom_true)]
    if "tau_cmd" in log and log["tau_cmd"].shape[1:] == (3,):
        tau = log["tau_cmd"]

        def wrench(t: float, i: int) -> Any:
            return dds.wrench_from_tau(tau[i], t_wall=t)

        out += [("/gnc/ros2/force_command", "geometry_msgs/msg/WrenchStamped", wrench)]
    return out


def add_ros2_topics(writer: McapLogWriter, log: RunLog, epoch_ns: int) -> list[str]:
    """Write the ROS 2 topics of ``log`` (module docstring) into ``writer``; returns the
    topics written (header stamps: the log time as float seconds, sub-microsecond).

    Raises
    ------
    DependencyError
        cyclonedds (the ``dds`` extra) is not installed.
    """
    dds = _dds()
    t = np.asarray(log["t"], dtype=float)
    stamps = [epoch_ns + round(v * 1e9) for v in t.tolist()]
    written = []
    for topic, typ, make in _topics(log, dds):
        cid = writer.add_channel(
            topic, schema_name=typ, schema_encoding="ros2msg", schema=MSGDEFS[typ].encode(),
            message_encoding="cdr",
        )  # fmt: skip
        with np.errstate(invalid="ignore", over="ignore"):  # a non-finite state stays so
            for i, stamp in enumerate(stamps):
                msg = make(stamp * 1e-9, i)
                writer.add_message(cid, stamp, msg.serialize(), sequence=i)
        written.append(topic)
    return written
