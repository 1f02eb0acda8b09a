"""The hull matrices of a vessel as one parameter vector ``p_hull`` (NumPy only).

The basin plant's step takes the hull as an input so that a verification run can differ from
the controllers' nominal model without recompiling (`gnc.models.parametric` builds the
symbolic side, `gnc.sim.plant` packs the vector at run time). This module is the one home of
the layout; it imports no CasADi, so the run-time side packs ``p_hull`` on a vessel install.

``p_hull`` layout (`HULL_LAYOUT`, each 6x6 matrix flattened column-major; SI units as in
`VesselParams`): ``M_RB`` (36), ``M_A`` (36), ``D`` (36), ``D_quad`` (6), ``G_diag`` (6, the
diagonal of the restoring matrix ``G``), ``M_inv`` (36, the inverse of ``M_RB + M_A`` of the
model's DOF set, zero-padded to 6x6 for 3 DOF).
"""

from __future__ import annotations

import numpy as np

from gnc.models.params import VesselParams, dof_index

__all__ = ["HULL_LAYOUT", "hull_parameter_size", "hull_parameter_vector"]

#: Entries of ``p_hull``, in order: ``(name, size)``.
HULL_LAYOUT: tuple[tuple[str, int], ...] = (
    ("M_RB", 36),
    ("M_A", 36),
    ("D", 36),
    ("D_quad", 6),
    ("G_diag", 6),
    ("M_inv", 36),
)


def hull_parameter_size() -> int:
    """Length of ``p_hull``."""
    return sum(n for _name, n in HULL_LAYOUT)


def hull_parameter_vector(params: VesselParams, dof: int = 6) -> np.ndarray:
    """``p_hull`` of a vessel (the harness calls it with a mismatched copy).

    Parameters
    ----------
    params : VesselParams
    dof : {3, 6}
        DOF set whose ``M^-1`` is packed.

    Returns
    -------
    numpy.ndarray, shape (`hull_parameter_size`,)
    """
    idx = dof_index(dof)
    M_inv = np.zeros((6, 6))
    M_inv[: len(idx), : len(idx)] = np.linalg.inv(params.M[np.ix_(idx, idx)])
    parts = {
        "M_RB": params.M_RB,
        "M_A": params.M_A,
        "D": params.D,
        "D_quad": params.D_quad,
        "G_diag": np.diag(params.G),
        "M_inv": M_inv,
    }
    return np.concatenate(
        [np.asarray(parts[n], float).reshape(-1, order="F") for n, _ in HULL_LAYOUT]
    )
