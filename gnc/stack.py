"""The per-tick control stack shared by the simulation harness and the hardware loop.

observer -> reference filter -> DP PID -> thrust allocation -> actuator commands, every tick,
through the functions of one vessel bundle (`gnc.bundles.vessel_bundle`) loaded as a
runtime: the compiled library (`gnc.runtime.load`, no CasADi) or the CasADi Functions
(`gnc.codegen.casadi_runtime`). Everything the stack needs besides the functions (rates,
thruster layout, EKF noise) is read from the runtime's ``meta``; this module imports only
NumPy and casadi-free parts of gnc, so it runs on the vessel.

Frames and units: 3 DOF, NED pose ``eta = [x, y, psi]`` [m, m, rad], body velocity
``nu = [u, v, r]``, body load ``tau = [X, Y, N]`` [N, N, N m], forces ``f`` [N].
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from gnc.allocation.outputs import CommandMapper
from gnc.errors import ArgumentError, check_choice, check_shape
from gnc.observers.filters import MeasurementWarning

__all__ = ["OBSERVERS", "ControlStack", "TickOutput"]


ObserverKind = Literal["ekf", "passive", "truth"]
OBSERVERS: tuple[str, ...] = ("ekf", "passive", "truth")


@dataclass
class TickOutput:
    """What one tick produced (arrays owned by the stack, overwritten on the next tick).

    Attributes
    ----------
    x_hat : (6,)   state estimate ``[eta; nu]`` fed to the controller
    eta_d, eta_d_dot, eta_d_ddot : (3,)   reference-filter pose, rate, acceleration (NED)
    nu_d : (3,)    reference body velocity ``R(psi_d)^T eta_d_dot``
    tau_cmd : (3,) commanded load (controller output)
    tau_ach : (3,) load achieved by the allocated forces, ``B f``
    f : (n_f,)     allocated forces [N] (layout order, `gnc.allocation.layout`)
    alpha : (n_az,) azimuth angles [rad] of the hardware commands
    commands : dict  per-thruster hardware commands (`gnc.allocation.outputs`)
    pose_accepted : bool  whether this tick's pose measurement entered the estimate
    """

    x_hat: np.ndarray
    eta_d: np.ndarray
    eta_d_dot: np.ndarray
    eta_d_ddot: np.ndarray
    nu_d: np.ndarray
    tau_cmd: np.ndarray
    tau_ach: np.ndarray
    f: np.ndarray
    alpha: np.ndarray
    commands: dict = field(default_factory=dict)
    pose_accepted: bool = False


class ControlStack:
    """observer -> reference filter -> DP PID -> dynamic allocation, one `tick` per period.

    Each tick is one call of the bundle's fused ``<vessel>_3dof_dp_tick_<observer>``
    (`gnc.tick`), which composes the bundle's observer, reference-filter, DP PID and
    allocator Functions; the stack holds their states.

    Parameters
    ----------
    runtime : mapping-like
        A vessel bundle's runtime (compiled or CasADi), ``runtime[name].call(*inputs)``.
    observer : {'ekf', 'passive', 'truth'}
        'truth' feeds the true state given to `tick` (verification of the control laws).

    Attributes
    ----------
    n_invalid : int
        Pose measurements rejected at the boundary for NaN/inf entries (each also warns).
    n_gated : int
        Valid pose measurements rejected by the EKF's NIS gate.

    Examples
    --------
    The harness builds it as ``ControlStack(runtime.load(lib.path), observer="ekf")``, calls
    `reset` with the initial pose and then `tick` every ``runtime.meta["control_dt"]``.
    """

    def __init__(self, runtime: Any, *, observer: ObserverKind = "ekf") -> None:
        check_choice("observer", observer, OBSERVERS)
        meta = runtime.meta
        try:
            self.vessel = str(meta["vessel"])
            self.dt = float(meta["control_dt"])
            self.layout = meta["layout"]
            self._P0 = np.asarray(meta["ekf"]["P0"], dtype=float)
            self._ekf_meta = {
                "Q": np.asarray(meta["ekf"]["Q"], dtype=float),
                "R_pose": np.asarray(meta["ekf"]["R_pose"], dtype=float),
                "gate": meta["ekf"].get("gate"),
            }
        except KeyError as exc:
            raise ArgumentError(
                f"runtime meta lacks {exc.args[0]!r}: not a vessel bundle "
                "(gnc.bundles.vessel_bundle)"
            ) from exc
        self.prefix = f"{self.vessel}_3dof"
        self.observer_kind = observer
        name = f"{self.prefix}_dp_tick_{observer}"
        if name not in runtime:
            raise ArgumentError(f"the runtime has no {name}: rebuild the vessel bundle")
        self._tick = runtime[name]
        self._rt = runtime
        info = runtime.functions[name]
        self._n_alloc = int(np.prod(info.inputs["z_alloc"]))
        self.n_f = int(self.layout["n_forces"])
        self.n_thrusters = len(self.layout["thrusters"])
        self._azimuths = [t["name"] for t in self.layout["thrusters"] if t["kind"] == "azimuth"]
        self.mask = np.ones(self.n_thrusters)
        self.out = TickOutput(
            x_hat=np.zeros(6),
            eta_d=np.zeros(3),
            eta_d_dot=np.zeros(3),
            eta_d_ddot=np.zeros(3),
            nu_d=np.zeros(3),
            tau_cmd=np.zeros(3),
            tau_ach=np.zeros(3),
            f=np.zeros(self.n_f),
            alpha=np.zeros(len(self._azimuths)),
        )
        self._zero3 = np.zeros(3)
        self._valid = np.ones(1)
        self._invalid = np.zeros(1)
        self.n_invalid = 0
        self.n_gated = 0
        self.reset(np.zeros(3))

    @property
    def azimuth_names(self) -> list[str]:
        """Names of the azimuth thrusters, in the order of `TickOutput.alpha`."""
        return list(self._azimuths)

    def reset(self, eta0: object, nu0: object | None = None) -> None:
        """Start from pose ``eta0`` (3,) and velocity ``nu0`` (3,), zero controller states."""
        eta0 = check_shape("eta0", eta0, (3,))
        nu0 = np.zeros(3) if nu0 is None else check_shape("nu0", nu0, (3,))
        x0 = np.concatenate([eta0, nu0])
        self._x_d = np.concatenate([eta0, np.zeros(6)])
        self._z_pid = np.zeros(6)
        self._z_alloc = np.zeros(self._n_alloc)
        self._tau_prev = np.zeros(3)
        if self.observer_kind == "ekf":
            self._obs = np.concatenate([x0, self._P0.ravel(order="F")])
        elif self.observer_kind == "passive":
            self._obs = np.zeros(15)
            self._obs[6:9] = eta0
            self._obs[9:12] = nu0
        else:
            self._obs = np.zeros(0)
        self._x_true = x0.copy()
        self._mapper = CommandMapper(self.layout)
        self.out.x_hat[:] = x0

    def set_failed(self, mask: object) -> None:
        """Thruster health mask (1 healthy, 0 failed), one entry per thruster."""
        self.mask = check_shape("mask", mask, (self.n_thrusters,)).copy()

    def tick(
        self,
        *,
        eta_r: np.ndarray,
        pose: np.ndarray | None = None,
        x_true: np.ndarray | None = None,
        commands: bool = True,
    ) -> TickOutput:
        """One control period.

        Parameters
        ----------
        eta_r : (3,)
            Target pose for the reference filter (goal), NED.
        pose : (3,) or None
            Motion-capture pose measurement of this tick (None: no sample). A sample with
            NaN/inf entries is rejected (counted in `n_invalid`, with a `MeasurementWarning`).
        x_true : (6,) or None
            True 3 DOF state; required by the 'truth' observer, ignored otherwise.
        commands : bool
            Also convert the forces into per-thruster hardware commands (`TickOutput.commands`,
            `TickOutput.alpha`).

        Returns
        -------
        TickOutput
        """
        out = self.out
        pose, valid = self._pose_input(pose)
        if x_true is not None:
            self._x_true[:] = x_true
        elif self.observer_kind == "truth":
            raise ArgumentError("the 'truth' observer needs x_true")
        r = self._tick.call(
            self._obs,
            self._x_true,
            self._x_d,
            self._z_pid,
            self._z_alloc,
            self._tau_prev,
            pose,
            valid,
            eta_r,
            self.mask,
        )
        self._obs[:] = r["obs_next"]
        self._x_d[:] = r["x_d_next"]
        self._z_pid[:] = r["z_pid_next"]
        self._z_alloc[:] = r["z_alloc_next"]
        out.x_hat[:] = r["x_hat"]
        out.eta_d[:] = r["eta_d"]
        out.eta_d_dot[:] = r["eta_d_dot"]
        out.eta_d_ddot[:] = r["eta_d_ddot"]
        out.nu_d[:] = r["nu_d"]
        out.tau_cmd[:] = r["tau_cmd"]
        out.f[:] = r["f"]
        out.tau_ach[:] = r["tau_ach"]
        self._tau_prev[:] = out.tau_ach
        out.pose_accepted = bool(r["accepted"] > 0.5)
        if valid is self._valid and not out.pose_accepted and self.observer_kind == "ekf":
            self.n_gated += 1
        if commands:
            out.commands = self._mapper(out.f)
            for i, name in enumerate(self._azimuths):
                out.alpha[i] = out.commands[name]["angle"]
        return out

    def _pose_input(self, pose: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """``(pose, valid flag)`` for the compiled functions; NaN/inf samples are rejected."""
        if pose is None:
            return self._zero3, self._invalid
        if not (math.isfinite(pose[0]) and math.isfinite(pose[1]) and math.isfinite(pose[2])):
            self.n_invalid += 1
            warnings.warn(
                f"pose measurement with NaN/inf rejected ({self.n_invalid} so far)",
                MeasurementWarning,
                stacklevel=3,
            )
            return self._zero3, self._invalid
        return pose, self._valid

    def observe(
        self, pose: np.ndarray | None = None, tau_applied: object | None = None
    ) -> np.ndarray:
        """Run the observer alone (no control, no allocation) for one period.

        Used while the loop is idle or in safe mode: the estimate keeps following the vessel
        with the load actually applied (zero thrust in safe mode), and the controller and
        allocator states are left as they are (`reset` them before control resumes).

        Parameters
        ----------
        pose : (3,) or None
            Pose measurement of this period (None: none).
        tau_applied : (3,), optional
            Load applied over the coming period [N, N, N m]; default zero.

        Returns
        -------
        numpy.ndarray
            The estimate ``x_hat`` (6,) after the measurement update (also `out.x_hat`).
        """
        pose, valid = self._pose_input(pose)
        tau = self._zero3 if tau_applied is None else check_shape("tau_applied", tau_applied, (3,))
        rt, e = self._rt, self._ekf_meta
        if self.observer_kind == "ekf":
            x = self._obs[:6].copy()
            P = self._obs[6:].reshape(6, 6, order="F").copy()
            if valid is self._valid:
                gate = np.inf if e["gate"] is None else float(e["gate"])
                r = rt[f"{self.prefix}_ekf_update_pose"].call(x, P, pose, e["R_pose"], gate)
                if r["accepted"] > 0.5:
                    x[:], P[:] = r["x_next"], r["P_next"]
                else:
                    self.n_gated += 1
            self.out.x_hat[:] = x
            r = rt[f"{self.prefix}_ekf_predict"].call(x, P, tau, np.zeros(2), e["Q"])
            self._obs[:6] = r["x_next"]
            self._obs[6:] = np.asarray(r["P_next"]).ravel(order="F")
        elif self.observer_kind == "passive":
            r = rt[f"{self.prefix}_passive_observer"].call(self._obs, pose, tau, valid)
            self._obs[:] = r["x_next"]
            self.out.x_hat[:3] = r["eta_hat"]
            self.out.x_hat[3:] = r["nu_hat"]
        elif valid is self._valid:
            self.out.x_hat[:3] = pose
        return self.out.x_hat
