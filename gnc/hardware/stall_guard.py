"""A deadman on the actuator outputs that runs outside the loop's thread.

The loop writes every frame through `StallGuard.write`. A timer thread watches the time of
the last write (real time, `time.monotonic`): if the last frame sent was armed and no new frame
follows within ``timeout_s`` (the tick stalled: in the compiled call, a driver, anything in
the loop body), the thread writes the neutral frame (zero thrust) through the same sink and
counts a stall. When the loop comes back, a stall that lasted ``latch_s`` or longer is a
fault: the loop trips SAFE (`SafetyReason.STALL`) before its next write, so a frame computed
by the stalled tick never reaches the sink, and re-arming needs an explicit ``arm`` as for
every other trip. A shorter stall (a scheduling hiccup of a few periods) only cost the
outputs that time; it is counted in ``n_short`` and the loop goes on armed.

The guard cannot help when the sink itself hangs (an I2C transfer that never returns holds
the write lock): the ESC's own signal-loss failsafe is the last line there; the guard logs it
and counts it in ``n_blocked``.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from gnc.errors import check_positive
from gnc.hardware.interfaces import ActuatorSink

__all__ = ["StallGuard"]

log = logging.getLogger(__name__)


class StallGuard:
    """Output deadman (module docstring).

    Parameters
    ----------
    sink : ActuatorSink
        Where the frames go.
    neutral_us : array_like, shape (n_channels,)
        The neutral (zero-thrust) frame [us].
    timeout_s : float
        Real seconds after the last armed frame at which the outputs are zeroed.
    latch_s : float, optional
        A stall at least this long [s] latches SAFE (default: ``timeout_s``, every stall).

    Attributes
    ----------
    n_stalls : int
        Stalls detected (neutral frame written by the guard).
    n_short : int
        Stalls shorter than ``latch_s`` (outputs zeroed, SAFE not latched).
    reactions_s : list of float
        For each stall, real seconds from the last armed frame to the guard's neutral frame.
    n_blocked : int
        Stalls where the sink itself was busy (the guard could not write).
    """

    def __init__(
        self,
        sink: ActuatorSink,
        neutral_us: np.ndarray,
        *,
        timeout_s: float,
        latch_s: float | None = None,
    ) -> None:
        self.sink = sink
        self.neutral_us = np.array(neutral_us, dtype=float)
        self.timeout_s = check_positive("timeout_s", timeout_s)
        self.latch_s = self.timeout_s if latch_s is None else check_positive("latch_s", latch_s)
        self.lock = threading.Lock()
        self.n_stalls = 0
        self.n_short = 0
        self.n_blocked = 0
        self.reactions_s: list[float] = []
        self._pending = False
        self._last: float | None = None
        self._last_armed = False
        self._t = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- the loop's side --------------------------------------------------------------------
    def _latched(self) -> bool:
        """(lock held) Whether a pending stall is a fault; a short one is cleared."""
        if not self._pending:
            return False
        if self._last is not None and time.monotonic() - self._last >= self.latch_s:
            return True
        self._pending = False
        self.n_short += 1
        return False

    def write(self, t: float, pulses_us: np.ndarray, *, armed: bool) -> bool:
        """Write a frame; returns False (and writes the neutral frame) if a latching stall is
        pending, i.e. the frame comes from a tick the guard declared stalled."""
        with self.lock:
            ok = not self._latched()
            if not ok:
                pulses_us, armed = self.neutral_us, False
            self.sink.write(t, pulses_us, armed=armed)
            self._last = time.monotonic()
            self._last_armed = bool(armed)
            self._t = t
        return ok

    def consume(self) -> bool:
        """Whether a stall of ``latch_s`` or longer happened since the last call (clears it)."""
        with self.lock:
            latched = self._latched()
            self._pending = False
        return latched

    # -- the timer thread -------------------------------------------------------------------
    def start(self) -> None:
        """Start the timer thread (idempotent)."""
        if self._thread is not None and self._thread.is_alive():
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="gnc-stall-guard", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the timer thread (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None

    def _run(self) -> None:
        idle = min(0.05, self.timeout_s)
        while not self._stop.is_set():
            last, armed = self._last, self._last_armed
            if last is None or not armed:
                self._stop.wait(idle)
                continue
            remaining = last + self.timeout_s - time.monotonic()
            if remaining > 0.0:
                self._stop.wait(remaining)
                continue
            if not self.lock.acquire(timeout=self.timeout_s):
                self.n_blocked += 1
                log.error("stall guard: the actuator sink is blocked; outputs cannot be zeroed")
                continue
            try:
                if self._last != last or not self._last_armed:
                    continue  # the loop wrote in the meantime
                self.sink.write(self._t, self.neutral_us, armed=False)
                self._last_armed = False
                self._pending = True
                self.n_stalls += 1
                self.reactions_s.append(time.monotonic() - last)
            finally:
                self.lock.release()
            log.error(
                "tick stalled: no frame for %.3f s, outputs zeroed from the guard thread",
                self.reactions_s[-1],
            )
