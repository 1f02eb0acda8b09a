"""The safety watchdog of the hardware loop.

Checked every tick; any of

- ``NO_POSE``: no pose accepted by the observer yet, or the newest accepted one was received
  more than ``stale_pose_s`` ago (poses rejected by the observer's gate do not count as fresh),
- ``POSE_REJECTED``: ``max_rejected_poses`` consecutive poses rejected by the observer,
- ``NON_FINITE``: NaN or inf in the pose, the IMU sample or the stack's outputs,
- ``DEADLINES``: ``max_missed`` consecutive ticks overran their deadline,
- ``STACK_ERROR``: the control stack raised,
- ``OPERATOR``: the operator disarmed,
- ``NOT_ARMED``: never armed since start,
- ``INPUT_ERROR``: reading the pose, IMU or command source raised,
- ``STALL``: a tick stalled and the outputs were zeroed from outside it
  (`hardware.stall_guard.StallGuard`),

latches SAFE: the loop sends zero thrust (ESC neutral) from that tick on, and the stack sees
``mode == "safe"``. Leaving SAFE needs an explicit `Watchdog.rearm` (an ``arm`` command),
which succeeds only when no condition holds at that tick.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gnc.errors import check_positive

__all__ = ["SafetyReason", "Watchdog", "WatchdogConfig"]


class SafetyReason:
    """Bit flags of the reasons for SAFE (logged as an int32 bitmask)."""

    NO_POSE = 1
    NON_FINITE = 2
    DEADLINES = 4
    STACK_ERROR = 8
    OPERATOR = 16
    NOT_ARMED = 32
    INPUT_ERROR = 64
    POSE_REJECTED = 128
    STALL = 256

    NAMES: ClassVar[dict[int, str]] = {
        1: "no_pose",
        2: "non_finite",
        4: "deadlines",
        8: "stack_error",
        16: "operator",
        32: "not_armed",
        64: "input_error",
        128: "pose_rejected",
        256: "stall",
    }

    @classmethod
    def describe(cls, mask: int) -> str:
        """``"no_pose|non_finite"`` for a mask; ``"ok"`` for 0."""
        names = [n for bit, n in cls.NAMES.items() if mask & bit]
        return "|".join(names) or "ok"


@dataclass(frozen=True)
class WatchdogConfig:
    """Thresholds: ``stale_pose_s`` [s] age limit of the newest accepted pose,
    ``max_missed`` consecutive overruns, ``max_rejected_poses`` consecutive poses rejected by
    the observer."""

    stale_pose_s: float = 0.1
    max_missed: int = 5
    max_rejected_poses: int = 10

    def __post_init__(self) -> None:
        check_positive("stale_pose_s", self.stale_pose_s)
        check_positive("max_missed", self.max_missed)
        check_positive("max_rejected_poses", self.max_rejected_poses)


class Watchdog:
    """Latching safety monitor; ``armed`` is False in SAFE.

    Call `check` once per tick with the conditions of that tick; it returns the mask of
    conditions currently violated and latches SAFE if it is non-zero. ``latched`` holds every
    reason seen since the last successful re-arm.
    """

    def __init__(self, config: WatchdogConfig | None = None, *, armed: bool = False) -> None:
        self.config = config or WatchdogConfig()
        self.armed = bool(armed)
        self.latched = 0 if armed else SafetyReason.NOT_ARMED
        self.missed_streak = 0
        self.n_trips = 0
        self.current = 0

    def check(
        self,
        *,
        now: float,
        pose_t_rx: float | None,
        finite: bool,
        overrun: bool,
        stack_error: bool = False,
        rejected_streak: int = 0,
        extra: int = 0,
    ) -> int:
        """Evaluate this tick's conditions; returns the violated mask (0 if all fine).

        ``pose_t_rx`` is the receive time of the newest *accepted* pose, ``rejected_streak``
        the number of consecutive poses the observer rejected, ``extra`` further reasons
        found by the caller (e.g. ``INPUT_ERROR``)."""
        self.missed_streak = self.missed_streak + 1 if overrun else 0
        mask = 0
        if pose_t_rx is None or now - pose_t_rx > self.config.stale_pose_s:
            mask |= SafetyReason.NO_POSE
        if not finite:
            mask |= SafetyReason.NON_FINITE
        if self.missed_streak >= self.config.max_missed:
            mask |= SafetyReason.DEADLINES
        if stack_error:
            mask |= SafetyReason.STACK_ERROR
        if rejected_streak >= self.config.max_rejected_poses:
            mask |= SafetyReason.POSE_REJECTED
        mask |= int(extra)
        self.current = mask
        if mask:
            self.trip(mask)
        return mask

    def trip(self, mask: int) -> None:
        """Enter SAFE for the given reasons."""
        if self.armed:
            self.n_trips += 1
        self.armed = False
        self.latched |= mask

    def rearm(self) -> bool:
        """Leave SAFE if the last `check` found nothing wrong; returns whether armed."""
        if self.current == 0:
            self.armed = True
            self.latched = 0
            self.missed_streak = 0
        return self.armed


def all_finite(*arrays: object) -> bool:
    """True if no array holds NaN or inf (``None`` entries are skipped)."""
    return all(a is None or bool(np.all(np.isfinite(a))) for a in arrays)
