"""`gnc.rt.stack.ControlStack` (the stack the simulation harness runs) behind the loop's
`hardware.interfaces.ControlStack` protocol.

Modes: ``"dp"`` tracks the goal, which is the command's ``eta_ref`` or, with a
`gnc.rt.sequencer.GoalSequencer`, the sequencer's current goal (updated from the estimate as in
`sim.loop`); ``"velocity"`` tracks the command's body velocity ``nu_ref`` (PI-RFF). Any other
mode (``"safe"``, ``"idle"``) keeps the observer running with the reference held at the
estimated pose and zero thrust; every entry into control restarts the controllers (reference
filter, integrators, allocation state) from the current estimate, so a re-arm never releases
wound-up integrators. A change between ``"dp"`` and ``"velocity"`` while controlling goes
through the stack's multiplexer (`gnc.rt.stack.ControlStack.set_mode`): bumpless, no restart.

The sim log's channels ``eta_d``, ``nu_d``, ``goal``, ``leg``, ``alpha`` are returned as
`TickOutput.extras`, so a HIL run's log (`hardware.hil.merge_hil_logs`) feeds
`sim.metrics.compute_metrics` unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gnc.hardware.interfaces import Command, ImuSample, ThrusterSetpoint, TickOutput
from gnc.rt.modes import Mode

__all__ = ["GncStackAdapter"]

#: Command modes that run the controllers (the others only the observer). ``"mpc"`` (DP on
#: the MPC, tracking ``eta_ref`` as ``"dp"``) runs only on a stack of an MPC bundle
#: (`gnc.rt.stack.ControlStack.has_mpc`); on another it idles like ``"idle"``.
_CONTROL_MODES = (Mode.DP.label, Mode.VELOCITY.label, Mode.MPC.label)
_ZERO3 = np.zeros(3)


class GncStackAdapter:
    """Adapter of a `gnc.rt.stack.ControlStack`.

    Parameters
    ----------
    stack : gnc.rt.stack.ControlStack
        Built on the vessel bundle's runtime.
    sequencer : gnc.rt.sequencer.GoalSequencer, optional
        Goal sequence (e.g. the 4-corner test); ``done`` becomes True when it finishes.
    eta0 : array_like, shape (3,), optional
        Initial pose for `ControlStack.reset` (default: the first measured pose).
    """

    def __init__(
        self, stack: Any, *, sequencer: Any = None, eta0: np.ndarray | None = None
    ) -> None:
        self.stack = stack
        self.sequencer = sequencer
        self.n_goals = 0 if sequencer is None else int(np.asarray(sequencer.poses).shape[0])
        self._initialised = eta0 is not None
        if eta0 is not None:
            stack.reset(np.asarray(eta0, dtype=float))
        self._controlling = False
        self.done = False

    def _leg(self) -> int:
        seq = self.sequencer
        if seq is None:
            return 0
        return self.n_goals if seq.done else min(seq.leg, self.n_goals - 1)

    def tick(
        self, t: float, pose: np.ndarray | None, imu: ImuSample | None, command: Command
    ) -> TickOutput:
        st = self.stack
        if not self._initialised and pose is not None:
            st.reset(np.asarray(pose, dtype=float))
            self._initialised = True
        control = command.mode in _CONTROL_MODES and self._initialised
        if command.mode == Mode.MPC.label and not getattr(st, "has_mpc", False):
            control = False  # no MPC in this bundle: hold, as idle
        if control and not self._controlling:
            x = st.out.x_hat.copy()
            st.set_mode(command.mode)  # before the reset: the multiplexer starts in it
            st.reset(x[:3], x[3:])
        elif control and command.mode != st.mode:
            st.set_mode(command.mode)
        self._controlling = control
        gated = getattr(st, "n_gated", 0)
        if control and command.mode == "velocity":
            goal = st.out.x_hat[:3].copy()
            out = st.tick(nu_d=np.asarray(command.nu_ref, dtype=float), nu_d_dot=_ZERO3, pose=pose)
        elif control:
            if self.sequencer is not None:
                goal = np.asarray(self.sequencer.update(t, st.out.x_hat), dtype=float)
                self.done = bool(self.sequencer.done)
            else:
                goal = np.asarray(command.eta_ref, dtype=float)
            out = st.tick(eta_r=goal, pose=pose)
        else:
            # Idle or safe: the observer alone, with the load actually applied (none), so
            # the estimate follows the vessel and no controller state winds up.
            st.observe(pose, tau_applied=np.zeros(3))
            goal = st.out.x_hat[:3].copy()
            out = st.out
        # the pose entered the estimate unless the observer's gate rejected it
        if pose is None or not np.all(np.isfinite(pose)):
            accepted = False
        elif control:
            accepted = bool(getattr(out, "pose_accepted", True))
        else:
            accepted = getattr(st, "n_gated", 0) == gated
        commands = {n: _setpoint(c) for n, c in out.commands.items()} if control else None
        f = out.f.copy() if control else np.zeros_like(out.f)
        tau_cmd = out.tau_cmd.copy() if control else np.zeros(3)
        tau_ach = out.tau_ach.copy() if control else np.zeros(3)
        extras = {
            "eta_d": out.eta_d.copy(),
            "nu_d": out.nu_d.copy(),
            "goal": goal.copy(),
            "leg": self._leg(),
            "alpha": out.alpha.copy(),
        }
        if getattr(st, "has_mpc", False):  # the channel set stays fixed within a run
            extras["mpc_fallbacks"] = int(st.n_mpc_fallbacks)
        return TickOutput(
            tau_cmd=tau_cmd,
            tau_ach=tau_ach,
            f=f,
            x_hat=out.x_hat.copy(),
            actuator_commands=commands or None,
            extras=extras,
            pose_accepted=bool(accepted),
            P_hat=getattr(st, "P_hat", None),
        )


def _setpoint(c: dict) -> ThrusterSetpoint:
    """`gnc.allocation.outputs` command -> set-point (the stack's azimuth angle choice, with
    its shorter rotation, is kept)."""
    if "angle" in c:
        return ThrusterSetpoint(float(c["force"]), float(c["angle"]))
    if "Fx" in c:
        fx, fy = float(c["Fx"]), float(c["Fy"])
        mag = float(np.hypot(fx, fy))
        return ThrusterSetpoint(mag, float(np.arctan2(fy, fx)) if mag > 0.0 else None)
    return ThrusterSetpoint(float(c["force"]))
