"""The run-time enums: multiplexer modes and observer kinds (standard library only).

`Mode` is the one home of the fused tick's mode codes (the ``mode`` input of
``<vessel>_3dof_tick_<observer>``, `gnc.tick`, and of the multiplexer, `gnc.control.mux`);
`ObserverKind` the one home of the observers a tick can be built with. User-facing
configuration and command-line values stay strings (``"dp"``, ``"ekf"``); they are read
through `Mode.parse` and `ObserverKind.parse`, which name the valid values in their error.

Examples
--------
>>> Mode.parse("velocity"), int(Mode.PATH), Mode.MANUAL.label
(<Mode.VELOCITY: 1>, 3, 'manual')
>>> Mode.codes()
{'dp': 0, 'velocity': 1, 'manual': 2, 'path': 3, 'mpc': 4, 'mpc_path': 5}
>>> Mode.parse("warp")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
gnc.errors.ArgumentError: mode must be one of 'dp', 'velocity', ..., 'mpc_path', got 'warp'
>>> ObserverKind.parse("passive") == "passive", str(ObserverKind.EKF)
(True, 'ekf')
"""

from __future__ import annotations

from enum import Enum, IntEnum
from typing import TypeVar

from gnc.errors import ArgumentError

__all__ = ["Mode", "ObserverKind"]

_E = TypeVar("_E", bound="_Named")


class _Named:
    """`parse` and `labels` of an enum whose members carry a user-facing ``label``."""

    label: str

    @classmethod
    def _noun(cls) -> str:
        """What a name names, for the error message."""
        return "value"

    @classmethod
    def parse(cls: type[_E], name: object) -> _E:
        """The member named ``name`` (a member passes through); the error names the valid ones."""
        for m in cls:  # type: ignore[attr-defined]
            if name is m or name == m.label:
                return m
        valid = ", ".join(repr(m.label) for m in cls)  # type: ignore[attr-defined]
        raise ArgumentError(f"{cls._noun()} must be one of {valid}, got {name!r}")

    @classmethod
    def labels(cls) -> tuple[str, ...]:
        """Every member's name, in definition order."""
        return tuple(m.label for m in cls)  # type: ignore[attr-defined]


class Mode(_Named, IntEnum):
    """Multiplexer mode codes of the fused tick (the value is the float fed to its ``mode``).

    ``DP`` (0): dynamic positioning, the DP PID's load; ``VELOCITY`` (1): PI-RFF tracking of
    the commanded body velocity; ``MANUAL`` (2): the load ``tau_manual``; ``PATH`` (3): ILOS
    path following, whose velocity reference feeds PI-RFF (the multiplexer passes PI-RFF's
    load as in ``VELOCITY``); ``MPC`` (4): dynamic positioning on the model-predictive
    controller in place of the DP PID (only the MPC tick ``<vessel>_3dof_tick_<observer>_mpc``
    of an MPC bundle has it, `gnc.tick_mpc`; the DP PID is its fallback); ``MPC_PATH`` (5):
    path following on the MPC, tracking the LOS segment ``wp_from -> wp_to`` at ``U_d`` (MPC
    ticks only; ILOS + PI-RFF, mode ``PATH``'s load, is its fallback). The tick rounds its
    input to the nearest integer. `parse` reads a name (``"dp"``, ...), `labels` lists them.
    """

    DP = 0
    VELOCITY = 1
    MANUAL = 2
    PATH = 3
    MPC = 4
    MPC_PATH = 5

    @property
    def label(self) -> str:  # type: ignore[override]
        """The mode's name in configuration files, commands and logs (``"dp"``, ...)."""
        return self.name.lower()

    @classmethod
    def _noun(cls) -> str:
        return "mode"

    @classmethod
    def codes(cls) -> dict[str, int]:
        """``{name: code}`` of every mode (the bundle manifest's ``modes``)."""
        return {m.label: int(m) for m in cls}


class ObserverKind(_Named, str, Enum):
    """The observer a fused tick runs (``<vessel>_3dof_tick_<kind>``, `gnc.tick`).

    ``EKF``: the extended Kalman filter with its pose gate; ``PASSIVE``: the nonlinear passive
    observer (bias and wave filtering); ``TRUTH``: the true state is fed through (verification
    of the control laws, simulation only). A member equals its string value, also in
    f-strings and `str`; `parse` reads a name, `labels` lists them.
    """

    EKF = "ekf"
    PASSIVE = "passive"
    TRUTH = "truth"

    def __str__(self) -> str:
        return self.value

    __format__ = str.__format__

    @property
    def label(self) -> str:  # type: ignore[override]
        """The kind's name (its value: ``"ekf"``, ``"passive"``, ``"truth"``)."""
        return self.value

    @classmethod
    def _noun(cls) -> str:
        return "observer"
