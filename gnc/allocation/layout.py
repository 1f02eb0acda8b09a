"""Actuator layout: force-vector ordering, configuration matrix ``B`` and limits (NumPy only).

The allocated force vector ``f`` stacks the actuators in the order of ``params.thrusters``:

- ``fixed`` (tunnel, fixed propeller): one entry, the force [N] along the unit ``direction``,
  limits ``[force_min_N, force_max_N]``;
- ``azimuth`` (extended thrust formulation): two entries ``(Fx, Fy)`` [N] in the body frame,
  ``Fx^2 + Fy^2 <= force_max_N^2``;
- ``vectored`` (Voith-Schneider): two entries ``(Fx, Fy)`` [N], ``|Fx|, |Fy| <= force_max_N``.

The generalised force is ``tau = B f``: 6 DOF ``[X, Y, Z, K, M, N]`` with a column
``[d; r x d]`` per force component (``r`` the position, ``d`` the unit direction of that
component), 3 DOF ``[X, Y, N]`` the rows 0, 1, 5 of it (Fossen 2021, sec. 11.2).

This module imports neither CasADi nor `gnc.models` so that it also runs on the hardware
image; it duck-types `gnc.models.VesselParams` (``name``, ``thrusters``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gnc.errors import ArgumentError, check_choice

__all__ = [
    "DOF3_ROWS",
    "configuration_matrix",
    "force_labels",
    "force_slices",
    "layout_meta",
    "n_forces",
]

#: Rows of the 6 DOF ``B`` kept in 3 DOF (surge, sway, yaw).
DOF3_ROWS = (0, 1, 5)

_E_X = np.array([1.0, 0.0, 0.0])
_E_Y = np.array([0.0, 1.0, 0.0])


def _directions(thruster: Any) -> list[np.ndarray]:
    if thruster.kind == "fixed":
        return [np.asarray(thruster.direction, dtype=float)]
    return [_E_X, _E_Y]


def n_forces(params: Any) -> int:
    """Length of the force vector ``f`` of the vessel's layout."""
    return sum(t.n_forces for t in params.thrusters)


def force_slices(params: Any) -> list[slice]:
    """Slice of ``f`` belonging to each thruster, in ``params.thrusters`` order."""
    out, i = [], 0
    for t in params.thrusters:
        out.append(slice(i, i + t.n_forces))
        i += t.n_forces
    return out


def force_labels(params: Any) -> list[str]:
    """Name of each entry of ``f``: ``tunnel``, ``port_Fx``, ``port_Fy``, ..."""
    labels: list[str] = []
    for t in params.thrusters:
        labels += [t.name] if t.kind == "fixed" else [f"{t.name}_Fx", f"{t.name}_Fy"]
    return labels


def configuration_matrix(params: Any, dof: int = 3) -> np.ndarray:
    """Thrust configuration matrix ``B`` with ``tau = B f``.

    Parameters
    ----------
    params : VesselParams
        Vessel with its thruster layout (positions in the body frame [m]).
    dof : {3, 6}
        3: rows ``[X, Y, N]``; 6: rows ``[X, Y, Z, K, M, N]``.

    Returns
    -------
    numpy.ndarray, shape (dof, n_forces)
        Unitless (force rows) and metres (moment rows).
    """
    check_choice("dof", dof, (3, 6))
    if not params.thrusters:
        raise ArgumentError(f"{params.name} has no thrusters to allocate to")
    cols = []
    for t in params.thrusters:
        r = np.asarray(t.position, dtype=float)
        for d in _directions(t):
            cols.append(np.concatenate([d, np.cross(r, d)]))
    B = np.array(cols).T
    return B[list(DOF3_ROWS), :] if dof == 3 else B


def layout_meta(params: Any, dof: int = 3) -> dict:
    """JSON-serialisable description of the layout, enough for `gnc.allocation.outputs`.

    Parameters
    ----------
    params : VesselParams
        The vessel.
    dof : {3, 6}
        Rows of the stored ``B``.

    Returns
    -------
    dict
        ``{"vessel", "dof", "n_forces", "labels", "B", "thrusters": [{"name", "kind",
        "index", "n_forces", "position", "direction", "max_force_N", "force_min_N", "force_max_N",
        "rate_limit_N_s", "slew_rate_rad_s", "forbidden_sectors_rad"}, ...]}``; ``index`` is
        the first entry of the thruster in ``f``.
    """
    B = configuration_matrix(params, dof)
    thrusters = []
    for t, sl in zip(params.thrusters, force_slices(params), strict=True):
        thrusters.append(
            {
                "name": t.name,
                "kind": t.kind,
                "index": sl.start,
                "n_forces": t.n_forces,
                "position": [float(v) for v in t.position],
                "direction": [float(v) for v in t.direction],
                "max_force_N": float(t.max_force_N),
                "force_min_N": float(t.force_min_N),
                "force_max_N": float(t.force_max_N),
                "rate_limit_N_s": None if t.rate_limit_N_s is None else float(t.rate_limit_N_s),
                "slew_rate_rad_s": None if t.slew_rate_rad_s is None else float(t.slew_rate_rad_s),
                "forbidden_sectors_rad": [list(map(float, s)) for s in t.forbidden_sectors_rad],
            }
        )
    return {
        "vessel": params.name,
        "dof": dof,
        "n_forces": int(B.shape[1]),
        "labels": force_labels(params),
        "B": B.tolist(),
        "thrusters": thrusters,
    }
