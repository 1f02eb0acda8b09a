"""Goal sequencing for DP set-point tests: reach a pose within tolerances, hold it, go on.

NumPy only (the hardware loop runs it on the vessel). The sequencer judges "reached" on the
pose it is given (the state estimate on hardware); the verification metrics recompute the
legs on the true pose from the log.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gnc.errors import ArgumentError, check_shape
from gnc.rt.angles import wrap_float

__all__ = ["GoalSequencer", "LegResult"]


@dataclass(frozen=True)
class LegResult:
    """Outcome of one leg: index, start and end times [s], and whether it completed."""

    index: int
    t_start: float
    t_end: float
    passed: bool


class GoalSequencer:
    """Step through DP goals.

    Parameters
    ----------
    poses : array_like, shape (n, 3)
        Goal poses ``[x, y, psi]`` [m, m, rad], NED.
    pos_tol_m, yaw_tol_rad, hold_s, timeout_s : array_like, shape (n,)
        Per-leg tolerances [m], [rad], hold time [s] and timeout [s].
    pos_margin_m, yaw_margin_rad : float
        Confidence margins [m], [rad]: the pose counts as inside only when it is within the
        tolerance shrunk by the margin, so that a decision taken on an estimate (error of
        the order of the margin) also holds for the true pose.

    Notes
    -----
    A leg completes once the pose has stayed within both tolerances for ``hold_s``; it fails
    when ``timeout_s`` passes first. Either way the next leg starts; after the last leg
    `done` is True and the last goal is held.
    """

    def __init__(
        self,
        poses,
        pos_tol_m,
        yaw_tol_rad,
        hold_s,
        timeout_s,
        *,
        pos_margin_m: float = 0.0,
        yaw_margin_rad: float = 0.0,
    ) -> None:
        self.poses = check_shape("poses", poses, (None, 3))
        n = self.poses.shape[0]
        if n == 0:
            raise ArgumentError("poses must hold at least one goal")
        self.pos_tol = np.broadcast_to(np.asarray(pos_tol_m, float), (n,)).copy()
        self.yaw_tol = np.broadcast_to(np.asarray(yaw_tol_rad, float), (n,)).copy()
        self.hold = np.broadcast_to(np.asarray(hold_s, float), (n,)).copy()
        self.timeout = np.broadcast_to(np.asarray(timeout_s, float), (n,)).copy()
        if np.any(self.pos_tol <= 0) or np.any(self.yaw_tol <= 0) or np.any(self.timeout <= 0):
            raise ArgumentError("tolerances and timeouts must be positive")
        if not (
            0 <= pos_margin_m < self.pos_tol.min() and 0 <= yaw_margin_rad < self.yaw_tol.min()
        ):
            raise ArgumentError(
                f"margins must be non-negative and below the tolerances, got {pos_margin_m} m, "
                f"{yaw_margin_rad} rad"
            )
        self.pos_inside = self.pos_tol - pos_margin_m
        self.yaw_inside = self.yaw_tol - yaw_margin_rad
        self.leg = 0
        self.results: list[LegResult] = []
        self._t_start: float | None = None
        self._t_inside: float | None = None
        # per leg, as Python floats (the same IEEE doubles: the arithmetic of `update` is
        # unchanged, without a NumPy scalar per operation): x, y, psi, the shrunk tolerances,
        # the hold time less the 1e-9 s rounding allowance and the timeout; the goal rows as
        # views, returned without indexing the array each tick
        self._n = n
        self._legs = tuple(
            zip(
                *(self.poses.T.tolist()),
                self.pos_inside.tolist(),
                self.yaw_inside.tolist(),
                (self.hold - 1e-9).tolist(),
                self.timeout.tolist(),
                strict=True,
            )
        )
        self._rows = tuple(self.poses)

    @property
    def done(self) -> bool:
        """True when every leg has ended (completed or timed out)."""
        return self.leg >= self.poses.shape[0]

    @property
    def goal(self) -> np.ndarray:
        """Current goal pose (the last one once `done`)."""
        return self.poses[min(self.leg, self.poses.shape[0] - 1)]

    def update(self, t: float, eta: np.ndarray) -> np.ndarray:
        """Advance with the pose ``eta`` at time ``t`` [s]; return the goal to track.

        ``eta`` : sequence of at least 3 floats ``[x, y, psi]`` [m, m, rad] (NED).
        """
        k = self.leg
        if k >= self._n:  # done: hold the last goal
            return self._rows[-1]
        t_start = self._t_start
        if t_start is None:
            t_start = self._t_start = t
        gx, gy, gpsi, pos_inside, yaw_inside, hold, timeout = self._legs[k]
        ex, ey, epsi = eta[0], eta[1], eta[2]
        inside = (
            math.hypot(float(ex) - gx, float(ey) - gy) <= pos_inside
            and abs(wrap_float(float(epsi) - gpsi)) <= yaw_inside
        )
        if not inside:
            self._t_inside = None
            held = False
        else:
            if self._t_inside is None:
                self._t_inside = t
            held = t - self._t_inside >= hold
        if held or t - t_start >= timeout:
            self.results.append(LegResult(k, t_start, t, held))
            self.leg = k = k + 1
            self._t_start = t
            self._t_inside = None
            if k >= self._n:
                return self._rows[-1]
        return self._rows[k]
