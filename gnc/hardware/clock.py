"""Clocks for the fixed-rate loop: the real monotonic clock and a stepped one for
faster-than-real-time runs (hardware-in-the-loop tests).
"""

from __future__ import annotations

import os
import time
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "MonotonicClock", "SteppedClock", "set_realtime_priority"]


@runtime_checkable
class Clock(Protocol):
    """A monotonic time base [s]."""

    def now(self) -> float: ...

    def sleep_until(self, t: float) -> None: ...


class MonotonicClock:
    """``time.monotonic`` with a coarse ``sleep`` followed by a short spin to the deadline.

    Parameters
    ----------
    spin_s : float, optional
        The last ``spin_s`` seconds before a deadline are busy-waited (default 0.5 ms), which
        trades a little CPU for a much smaller wake-up jitter on a non-real-time kernel.
    """

    def __init__(self, *, spin_s: float = 5e-4) -> None:
        self.spin_s = float(spin_s)

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        remaining = t - time.monotonic()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        while time.monotonic() < t:
            pass


class SteppedClock:
    """Virtual time: ``sleep_until(t)`` jumps to ``t`` at once (faster than real time).

    Waiting on network I/O still happens in real time (see ``timeout`` of the sources); only
    the loop's notion of time is virtual.
    """

    def __init__(self, t0: float = 0.0) -> None:
        self._t = float(t0)

    def now(self) -> float:
        return self._t

    def sleep_until(self, t: float) -> None:
        if t > self._t:
            self._t = float(t)

    def advance(self, dt: float) -> None:
        """Move the clock forward by ``dt`` [s] (a test stalling a tick)."""
        self._t += float(dt)


def set_realtime_priority(priority: int | None) -> bool:
    """Run this process under ``SCHED_FIFO`` at ``priority`` (1-99; ``None`` or 0: back to
    ``SCHED_OTHER``). Needs root or ``CAP_SYS_NICE``; returns False (and changes nothing) if
    not permitted or not supported. The loop sleeps most of each period, so a FIFO loop does
    not starve the rest of the machine."""
    if not hasattr(os, "sched_setscheduler"):  # pragma: no cover - not Linux
        return False
    try:
        if priority:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        else:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (PermissionError, OSError):
        return False
    return True
