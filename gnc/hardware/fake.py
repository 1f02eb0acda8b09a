"""A small NumPy control stack for tests and benchmarks until ``gnc.pipeline`` is wired in.

`FakeStack` is NOT a design: a pose-differencing "observer", a DP PD law with the
``R(psi)^T`` rotation and a pseudo-inverse allocation ``f = B^+ tau``. It satisfies the
`hardware.interfaces.ControlStack` protocol so the loop, watchdog, logs and HIL plumbing can be
exercised end to end.
"""

from __future__ import annotations

import numpy as np

from gnc.errors import check_shape
from gnc.hardware.interfaces import Command, ImuSample, PoseSample, TickOutput
from gnc.rt.angles import wrap_angle
from gnc.rt.kinematics import Rz

__all__ = ["FakeStack", "ScriptedCommandSource", "ScriptedPoseSource"]


class FakeStack:
    """PD dynamic positioning with pseudo-inverse allocation (tests only).

    Parameters
    ----------
    B : array_like, shape (3, n_f)
        Extended thrust configuration matrix (`hardware.interfaces.thrust_matrix_3dof`).
    Kp, Kd : array_like, shape (3,)
        Diagonal gains on the NED pose error rotated to body [N/m, N/m, N m/rad] and on the
        velocity [N s/m, ..., N m s/rad].
    dt : float
        Tick period [s] (for the velocity estimate).
    f_max : float
        Per-component force clip of the allocation [N].
    """

    def __init__(
        self,
        B: np.ndarray,
        *,
        Kp: np.ndarray = (2.0, 2.0, 1.0),
        Kd: np.ndarray = (6.0, 6.0, 1.5),
        dt: float = 0.02,
        f_max: float = 1.0,
    ) -> None:
        self.B = check_shape("B", B, (3, None))
        self.B_pinv = np.linalg.pinv(self.B)
        self.Kp = check_shape("Kp", Kp, (3,))
        self.Kd = check_shape("Kd", Kd, (3,))
        self.dt = float(dt)
        self.f_max = float(f_max)
        self.x_hat = np.zeros(6)
        self._have_pose = False
        self._t_pose = 0.0
        self.n_ticks = 0

    def tick(
        self, t: float, pose: np.ndarray | None, imu: ImuSample | None, command: Command
    ) -> TickOutput:
        self.n_ticks += 1
        x = self.x_hat
        if pose is not None:
            eta = np.asarray(pose, dtype=float)
            if self._have_pose and t > self._t_pose:
                d = eta - x[:3]
                d[2] = wrap_angle(d[2])
                nu_new = Rz(eta[2]).T @ (d / (t - self._t_pose))
                x[3:] = 0.5 * x[3:] + 0.5 * nu_new
            x[:3] = eta
            self._have_pose = True
            self._t_pose = t
        else:  # dead reckoning
            x[:3] = x[:3] + self.dt * (Rz(x[2]) @ x[3:])
        if command.mode == "safe" or not self._have_pose or command.mode == "idle":
            tau = np.zeros(3)
        else:
            e = x[:3] - command.eta_ref
            e[2] = wrap_angle(e[2])
            tau = -self.Kp * (Rz(x[2]).T @ e) - self.Kd * (x[3:] - command.nu_ref)
        f = np.clip(self.B_pinv @ tau, -self.f_max, self.f_max)
        return TickOutput(tau_cmd=tau, tau_ach=self.B @ f, f=f, x_hat=x.copy())


class ScriptedPoseSource:
    """A `PoseSource` replaying a script: ``script[k]`` is the pose ``[x, y, psi]`` (or a
    full (6,) ``eta``) returned at the k-th `read`, ``None`` for no packet (tests)."""

    def __init__(self, script: list[np.ndarray | None]) -> None:
        self.script = list(script)
        self.k = 0

    def read(self, now: float, timeout: float = 0.0) -> PoseSample | None:
        item = self.script[self.k] if self.k < len(self.script) else None
        self.k += 1
        if item is None:
            return None
        a = np.asarray(item, dtype=float)
        eta = a if a.size == 6 else np.array([a[0], a[1], 0.0, 0.0, 0.0, a[2]])
        return PoseSample(t_rx=now, t_source=now, eta=eta, valid=True, seq=self.k)

    def close(self) -> None:
        pass


class ScriptedCommandSource:
    """A `CommandSource` returning ``script.get(k)`` at the k-th `read` (tests)."""

    def __init__(self, script: dict[int, Command]) -> None:
        self.script = dict(script)
        self.k = 0

    def read(self, now: float) -> Command | None:
        cmd = self.script.get(self.k)
        self.k += 1
        return cmd

    def close(self) -> None:
        pass
