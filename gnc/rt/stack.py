"""The per-tick control stack shared by the simulation harness and the hardware loop.

observer -> controller (reference filter and DP PID, or PI-RFF velocity tracking) -> thrust
allocation -> actuator commands, every tick, through the functions of one vessel bundle
(`gnc.bundles.vessel_bundle`) loaded as a runtime: the compiled library (`gnc.rt.runtime.load`,
no CasADi) or the CasADi Functions (`gnc.codegen.casadi_runtime`). Everything the stack needs
besides the functions (rates, thruster layout, EKF noise, tick layouts) is read from the
runtime's typed bundle contract ``manifest`` (`gnc.rt.manifest.Manifest`); this module imports
only NumPy and casadi-free parts of gnc, so it runs on the vessel.

Frames and units: 3 DOF, NED pose ``eta = [x, y, psi]`` [m, m, rad], body velocity
``nu = [u, v, r]``, body load ``tau = [X, Y, N]`` [N, N, N m], forces ``f`` [N].
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gnc.allocation.outputs import CommandMapper
from gnc.errors import ArgumentError, DimensionError, check_shape
from gnc.observers.filters import warn_rejected
from gnc.rt.kinematics import body_to_ned
from gnc.rt.modes import Mode, ObserverKind
from gnc.rt.reference_guard import ReferenceEnvelope

__all__ = ["ControlStack", "TickOutput"]

log = logging.getLogger(__name__)


#: A mode by name (``"dp"``, ``"velocity"``, ``"manual"``, ``"path"``) or as the enum.
ControlMode = str | Mode

#: `TickOutput` arrays and the tick outputs that refresh them.
_TICK_OUTPUTS = (
    ("x_hat", "x_hat"),
    ("eta_d", "eta_d"),
    ("eta_d_dot", "eta_d_dot"),
    ("eta_d_ddot", "eta_d_ddot"),
    ("nu_d", "nu_ref"),
    ("tau_cmd", "tau_cmd"),
    ("f", "f"),
    ("tau_ach", "tau_ach"),
)


@dataclass
class TickOutput:
    """What one tick produced (arrays owned by the stack, overwritten on the next tick).

    Attributes
    ----------
    x_hat : (6,)   state estimate ``[eta; nu]`` fed to the controller
    eta_d, eta_d_dot, eta_d_ddot : (3,)   reference-filter pose, rate, acceleration (NED)
    nu_d : (3,)    the active mode's body-velocity reference (DP: ``R(psi_d)^T eta_d_dot``;
                   velocity: the commanded ``nu_d``; manual: zero)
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
    """observer -> controllers -> multiplexer -> dynamic allocation, one `tick` per period.

    Each tick is one call of the bundle's fused ``<vessel>_3dof_tick_<observer>``
    (`gnc.tick`), which composes the bundle's observer, DP (reference filter and PID),
    PI-RFF velocity controller, multiplexer and allocator Functions. The multiplexer passes
    the active `mode`'s load and blends a mode change (bumpless). The stack holds the states
    in one array, `state`, packed as the bundle's ``manifest.ticks`` layout says (the
    simulation periods of the harness take the same array).

    Parameters
    ----------
    runtime : mapping-like
        A vessel bundle's runtime (compiled or CasADi), ``runtime[name].call(*inputs)``.
    observer : {'ekf', 'passive', 'truth'}
        'truth' feeds the true state given to `tick` (verification of the control laws).
    mode : {'dp', 'velocity', 'manual', 'path', 'mpc', 'mpc_path'}
        Initial mode: dynamic positioning (reference ``eta_r``), velocity tracking
        (``nu_d``, ``nu_d_dot``) or a manual load (``tau_manual``); see `set_mode`. ``mpc``
        (DP on the MPC, reference ``eta_r``) needs an MPC bundle, whose MPC tick
        ``<vessel>_3dof_tick_<observer>_mpc`` the stack then calls in every mode; so does
        ``mpc_path`` (path following on the MPC, references ``wp_from``, ``wp_to``, ``U_d``).
    envelope : gnc.rt.reference_guard.ReferenceEnvelope, optional
        Admissible references; default: the basin and the layout's attainable load
        (`ReferenceEnvelope.for_layout`). A reference outside it is rejected (counted in
        `n_rejected`) and the previous value kept.

    Attributes
    ----------
    state : numpy.ndarray
        Packed tick state (observer, controller, allocator, previous achieved load).
    tick_name : str
        The fused tick function the stack calls.
    n_invalid : int
        Pose measurements rejected at the boundary for NaN/inf entries (each also warns).
    n_gated : int
        Valid pose measurements rejected by the EKF's NIS gate.
    n_mpc_fallbacks : int
        Ticks of mode ``mpc`` (``mpc_path``) that ran the DP PID's (ILOS + PI-RFF's) command
        because the MPC failed (status not 0 or a non-finite output; `gnc.tick_mpc`), each
        logged (throttled).
    n_state_faults : int
        Ticks whose compiled tick found a corrupted (non-finite or absurd) state port and
        reset it to its safe state (`gnc.tick` ``state_fault``).
    n_rejected : dict of str to int
        References rejected at the entry of `tick`, by ``"<name>:<reason>"`` (reasons
        ``non_finite``, ``envelope``, ``type``).

    Examples
    --------
    The harness builds it as ``ControlStack(runtime.load(lib.path), observer="ekf")``, calls
    `reset` with the initial pose and then `tick` every ``runtime.manifest.control_dt``.
    """

    def __init__(
        self,
        runtime: Any,
        *,
        observer: ObserverKind | str = "ekf",
        mode: ControlMode = "dp",
        envelope: ReferenceEnvelope | None = None,
    ) -> None:
        observer = ObserverKind.parse(observer)
        manifest = runtime.manifest.require_vessel("ControlStack")
        self.vessel = str(manifest.vessel)
        self.dt = float(manifest.control_dt)  # type: ignore[arg-type]
        self.layout = manifest.layout
        self._P0 = np.array(manifest.ekf.P0)  # type: ignore[union-attr]
        ticks = manifest.ticks
        if dict(manifest.modes) != Mode.codes():
            raise ArgumentError(
                f"the bundle's mode codes {dict(manifest.modes)} are not this version's "
                f"{Mode.codes()} (gnc.rt.modes.Mode): rebuild the vessel bundle"
            )
        self.prefix = f"{self.vessel}_3dof"
        self.observer_kind = observer
        # an MPC bundle runs its MPC tick (every mode, plus 'mpc': gnc.tick_mpc)
        self.has_mpc = manifest.mpc is not None
        self.mode = self._mode(mode).label
        name = f"{self.prefix}_tick_{observer}" + ("_mpc" if self.has_mpc else "")
        if name not in runtime or name not in ticks:
            raise ArgumentError(f"the runtime has no {name}: rebuild the vessel bundle")
        self.tick_name = name
        self.tick_layout = ticks[name]
        self._tick = runtime[name]
        self._observe = runtime[self.tick_layout.observe]
        self._rt = runtime
        self.n_f = self.layout.n_forces
        self.n_thrusters = len(self.layout.thrusters)
        self._azimuths = list(self.layout.azimuth_names)
        # one state array; each state port is a view into it
        self.state = np.zeros(self.tick_layout.state_size)
        self._views: dict[str, np.ndarray] = {}
        self._feeds: list[tuple[np.ndarray, str]] = []
        off = 0
        for port, size, source in self.tick_layout.state:
            view = self.state[off : off + int(size)]
            self._views[port] = view
            self._feeds.append((view, source))
            off += int(size)
        self._obs = self._views["obs"]
        self._ref = {p: np.zeros(int(n)) for p, n in self.tick_layout.ref}
        self._mode_in = self._ref.pop("mode")
        self.mask = np.ones(self.n_thrusters)
        self._x_true = np.zeros(6)
        self._zero3 = np.zeros(3)
        self._pose = np.zeros(3)
        self._valid = np.ones(1)
        self._invalid = np.zeros(1)
        self._pose_valid = np.zeros(1)
        loop_inputs = {
            "x_true": self._x_true,
            "pose": self._pose,
            "pose_valid": self._pose_valid,
            "mask": self.mask,
        }
        by_port = {**self._views, **self._ref, "mode": self._mode_in, **loop_inputs}
        self._args = tuple(by_port[p] for p in self._tick.input_names)
        # the observer's own references after its five common ports (passive: omega_wave)
        self._observe_refs = tuple(self._ref[p] for p in self._observe.input_names[5:])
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
        outs = set(self._tick.output_names)
        self._copies = [(getattr(self.out, a), port) for a, port in _TICK_OUTPUTS if port in outs]
        self.n_invalid = 0
        self.n_gated = 0
        self.n_state_faults = 0
        self.n_mpc_fallbacks = 0
        self.envelope = envelope or ReferenceEnvelope.for_layout(self.layout)
        self.n_rejected: dict[str, int] = {}
        self.reset(np.zeros(3))

    @property
    def azimuth_names(self) -> list[str]:
        """Names of the azimuth thrusters, in the order of `TickOutput.alpha`."""
        return list(self._azimuths)

    def state_part(self, port: str) -> np.ndarray:
        """The view of `state` that feeds the tick's state input ``port`` (e.g. ``z_pid``)."""
        try:
            return self._views[port]
        except KeyError:
            raise ArgumentError(
                f"{self.tick_name} has no state {port!r}; it has {', '.join(self._views)}"
            ) from None

    @property
    def reference_names(self) -> tuple[str, ...]:
        """Reference inputs of `tick`: ``eta_r``, ``nu_d``, ``nu_d_dot``, ``tau_manual`` and
        the path-following ``wp_from``, ``wp_to`` (2 each) and ``U_d`` (1)."""
        return tuple(self._ref)

    def _mode(self, mode: ControlMode) -> Mode:
        """The mode, refused if it is ``mpc`` or ``mpc_path`` and the bundle has no MPC."""
        m = Mode.parse(mode)
        if m in (Mode.MPC, Mode.MPC_PATH) and not self.has_mpc:
            raise ArgumentError(
                f"mode {m.label!r} needs an MPC bundle (gnc.bundles.vessel_bundle(mpc=...), "
                "gnc verify --controller mpc)"
            )
        return m

    def set_mode(self, mode: ControlMode) -> None:
        """Switch the active controller from the next tick on (the multiplexer blends)."""
        m = self._mode(mode)
        self.mode = m.label
        self._mode_in[0] = m

    def reset(self, eta0: object, nu0: object | None = None) -> None:
        """Start from pose ``eta0`` (3,) and velocity ``nu0`` (3,), zero controller states.

        The DP reference filter starts at the pose, moving with the vessel (NED velocity
        ``R(psi0) nu0``, zero acceleration), as it follows the estimate while DP is inactive.
        """
        eta0 = check_shape("eta0", eta0, (3,))
        nu0 = np.zeros(3) if nu0 is None else check_shape("nu0", nu0, (3,))
        x0 = np.concatenate([eta0, nu0])
        self.state[:] = 0.0
        v = self._views
        v["x_d"][:3], v["x_d"][3:6] = eta0, body_to_ned(eta0[2], nu0)
        v["m_mux"][0] = Mode.parse(self.mode)  # no blend from a previous mode at start
        self._mode_in[0] = v["m_mux"][0]
        for buf in self._ref.values():
            buf[:] = 0.0
        self._ref["eta_r"][:] = eta0
        self._ref["nu_d"][:] = nu0
        obs = self._obs
        if self.observer_kind == "ekf":  # [x_hat; vec(P); rejection count] (gnc.tick)
            obs[:6] = x0
            obs[6:42] = self._P0.ravel(order="F")
            obs[42] = 0.0
        elif self.observer_kind == "passive":
            obs[6:9] = eta0
            obs[9:12] = nu0
        self._x_true[:] = x0
        self._mapper = CommandMapper(self.layout)
        self.out.x_hat[:] = x0

    def set_failed(self, mask: object) -> None:
        """Thruster health mask (1 healthy, 0 failed), one entry per thruster.

        Raises
        ------
        ArgumentError
            An entry is neither 0 nor 1 (a NaN or 0.5 would scale the thruster's limits).
        """
        m = check_shape("mask", mask, (self.n_thrusters,))
        bad = np.flatnonzero((m != 0.0) & (m != 1.0))
        if bad.size:
            raise ArgumentError(
                f"mask entries must be 0 (failed) or 1 (healthy), got {m[bad[0]]} at index "
                f"{int(bad[0])}"
            )
        self.mask[:] = m

    def tick(
        self,
        *,
        pose: np.ndarray | None = None,
        x_true: np.ndarray | None = None,
        commands: bool = True,
        **reference: np.ndarray,
    ) -> TickOutput:
        """One control period.

        Parameters
        ----------
        pose : (3,) or None
            Motion-capture pose measurement of this tick (None: no sample). A sample with
            NaN/inf entries is rejected (counted in `n_invalid`, with a `MeasurementWarning`).
        x_true : (6,) or None
            True 3 DOF state; required by the 'truth' observer, ignored otherwise.
        commands : bool
            Also convert the forces into per-thruster hardware commands (`TickOutput.commands`,
            `TickOutput.alpha`).
        **reference : arrays
            References (`reference_names`) to update; the others keep their last values
            (after `reset`: ``eta_r`` the initial pose, ``nu_d`` the initial velocity, zero
            ``nu_d_dot`` and ``tau_manual``). ``eta_r`` target pose (NED) for DP; ``nu_d``
            body velocity and ``nu_d_dot`` for velocity tracking; ``tau_manual`` the manual
            body load [N, N, N m]; ``wp_from``, ``wp_to`` (2,) the NED segment [m] and ``U_d``
            (1,) the surge speed [m/s] of path following (mode ``path``, `gnc.tick`);
            passive observer: ``omega_wave`` (1,) the sea's peak frequency ``2 pi / T_p``
            [rad/s] its wave model is tuned to (0 after `reset`: calm water). A value
            that is not finite or lies outside `envelope` is rejected (counted in
            `n_rejected`, logged) and the previous one kept.

        Returns
        -------
        TickOutput
        """
        for name, value in reference.items():
            buf = self._ref.get(name)
            if buf is None:
                raise ArgumentError(
                    f"{self.tick_name}: unknown reference {name!r}; the references are "
                    f"{', '.join(self._ref)}"
                )
            self._set_reference(name, buf, value)
        out = self.out
        pose, valid = self._pose_input(pose)
        self._pose[:] = pose
        self._pose_valid[:] = valid
        if x_true is not None:
            self._x_true[:] = x_true
        elif self.observer_kind == "truth":
            raise ArgumentError("the 'truth' observer needs x_true")
        r = self._tick.call(*self._args)
        for view, source in self._feeds:
            view[:] = r[source]
        for buf, name in self._copies:
            buf[:] = r[name]
        out.pose_accepted = bool(r["accepted"] > 0.5)
        if valid is self._valid and not out.pose_accepted and self.observer_kind == "ekf":
            self.n_gated += 1
        if "state_fault" in r and float(np.asarray(r["state_fault"]).reshape(-1)[0]) > 0.5:
            self.n_state_faults += 1
            log.warning("%s: corrupted state reset to the safe state", self.tick_name)
        if "mpc_fallback" in r and float(np.asarray(r["mpc_fallback"]).reshape(-1)[0]) > 0.5:
            n = self.n_mpc_fallbacks = self.n_mpc_fallbacks + 1
            if n & (n - 1) == 0:  # 1, 2, 4, ...: logged, not flooded
                log.warning("%s: MPC status %g, PID fallback (%d so far)", self.tick_name,
                            float(np.asarray(r["mpc_status"]).reshape(-1)[0]), n)  # fmt: skip
        if commands:
            # the allocator's own servo angles (held at zero force, kept in the servo range)
            angles = np.asarray(r["alpha"]).reshape(-1) if "alpha" in r else None
            out.commands = self._mapper(out.f, angles=angles)
            for i, name in enumerate(self._azimuths):
                out.alpha[i] = out.commands[name]["angle"]
        return out

    def _set_reference(self, name: str, buf: np.ndarray, value: object) -> None:
        """Copy an admissible reference into its buffer; count and log a rejected one."""
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            reason = "type"
        else:
            if arr.shape != buf.shape:
                raise DimensionError(f"{name} must be {buf.shape}, got {arr.shape}")
            reason = self.envelope.violation(name, arr)
            if reason is None:
                buf[:] = arr
                return
        key = f"{name}:{reason}"
        n = self.n_rejected[key] = self.n_rejected.get(key, 0) + 1
        if n & (n - 1) == 0:  # 1, 2, 4, 8, ...: a flood does not flood the log
            log.warning("%s: %s rejected (%s), previous value kept (%d so far)",
                        self.tick_name, name, reason, n)  # fmt: skip

    def _pose_input(self, pose: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """``(pose, valid flag)`` for the compiled functions; NaN/inf samples are rejected."""
        if pose is None:
            return self._zero3, self._invalid
        if not (math.isfinite(pose[0]) and math.isfinite(pose[1]) and math.isfinite(pose[2])):
            self.n_invalid += 1
            warn_rejected("pose", self.n_invalid, stacklevel=3)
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
        if self.observer_kind == "truth" and valid is self._valid:
            self._x_true[:3] = pose  # the 'truth' estimate follows the measured pose
        # the compiled observer alone: the tick's own sequence (gnc.tick.observe_function)
        r = self._observe.call(self._obs, self._x_true, pose, valid, tau, *self._observe_refs)
        self._obs[:] = r["obs_next"]
        self.out.x_hat[:] = r["x_hat"]
        accepted = bool(r["accepted"] > 0.5)
        if valid is self._valid and not accepted and self.observer_kind == "ekf":
            self.n_gated += 1
        if float(np.asarray(r["state_fault"]).reshape(-1)[0]) > 0.5:
            self.n_state_faults += 1
            log.warning("%s: corrupted observer state reset", self._observe.name)
        self.out.pose_accepted = accepted
        return self.out.x_hat

    @property
    def rejected_streak(self) -> int:
        """Consecutive valid poses the EKF's gate has rejected (0 for the other observers).

        The count of the recovering gate (`gnc.observers.ekf`), kept in the observer state:
        it returns to 0 at an accepted pose or at a re-initialisation from the measurement.
        """
        if self.observer_kind != "ekf":
            return 0
        return int(self._obs[42])

    @property
    def P_hat(self) -> np.ndarray | None:
        """Covariance (6, 6) of the EKF estimate ``[eta; nu]`` (NED pose [m, m, rad], body
        velocity [m/s, m/s, rad/s]), or None for the passive and 'truth' observers (none).

        It is the covariance the observer state carries to the next tick, after this tick's
        prediction (``P_{k+1|k}``): one period's process noise above the covariance of
        `TickOutput.x_hat`, a conservative value (a copy).
        """
        if self.observer_kind != "ekf":
            return None
        return self._obs[6:42].reshape(6, 6, order="F").copy()
