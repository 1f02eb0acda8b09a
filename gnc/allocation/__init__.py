"""Thrust allocation: layout and ``B``, pseudo-inverse, QP and the dynamic CLF/CBF allocator.

The NumPy-only parts (`layout`, `outputs`, `config`) import without CasADi, so the hardware
image can use ``gnc.allocation.outputs`` with a compiled bundle; the CasADi builders
(`pinv_function`, `qp_function`, `dynamic_function`, the wrapper classes and
`bundle_functions`) are imported on first use.

Generated functions (``prefix = <vessel>_3dof`` for 3 DOF, ``<vessel>`` for 6 DOF; ``nf``
forces, ``nt`` DOF, ``n_thr`` thrusters, ``mask`` 1 = healthy)::

    <prefix>_alloc_pinv(state[nf], tau_cmd[nt], f_pref[nf], mask[n_thr])
        -> state_next[nf], f[nf], tau_ach[nt], tau_err[nt], f_unsat[nf]
    <prefix>_alloc_qp(state[ns_qp], tau_cmd[nt], mask[n_thr])
        -> state_next[ns_qp], f[nf], tau_ach[nt], tau_err[nt], slack[nt], alpha[n_az], fault[2]
    <prefix>_alloc_dynamic(state[ns_dyn], tau_cmd[nt], tau_dot[nt], use_tau_dot[1], mask[n_thr])
        -> state_next[ns_dyn], f[nf], tau_ach[nt], tau_err[nt], xi_d[nf], alpha[n_az], fault[2]

``ns_qp = nf + 2 nt + n_az``, ``ns_dyn = 2 nf + 3 nt + 1 + n_az`` (``n_az`` azimuths; the
last ``n_az`` state entries are the servo angles). ``alpha`` [rad]: each azimuth's servo angle
after the step (the angle to command, held at zero force; azimuths with ``slew_rate_rad_s``
never move it by more than slew dt); ``fault``: ``[input replaced or clipped, state entry
reset]``. ``tau_err = tau_cmd - tau_ach`` (the effective demand: a non-finite entry holds the
last one); zero states are valid initial states; the forces ``f`` are clamped into the
thruster limits inside the compiled function whatever the state.
"""

from __future__ import annotations

from typing import Any

from gnc._lazy import lazy_names
from gnc.allocation.config import DynamicConfig, PinvConfig, QpConfig
from gnc.allocation.layout import configuration_matrix, force_labels, force_slices, layout_meta
from gnc.allocation.outputs import CommandMapper, commands_from_forces

__all__ = [
    "CommandMapper",
    "DynamicAllocator",
    "DynamicConfig",
    "PinvAllocator",
    "PinvConfig",
    "QpAllocator",
    "QpConfig",
    "bundle_functions",
    "commands_from_forces",
    "configuration_matrix",
    "dynamic_function",
    "force_labels",
    "force_slices",
    "layout_meta",
    "pinv_function",
    "qp_function",
]

_LAZY = {
    "PinvAllocator": "gnc.allocation.pinv",
    "pinv_function": "gnc.allocation.pinv",
    "QpAllocator": "gnc.allocation.qp",
    "qp_function": "gnc.allocation.qp",
    "DynamicAllocator": "gnc.allocation.dynamic",
    "dynamic_function": "gnc.allocation.dynamic",
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY)


def bundle_functions(
    params: Any,
    *,
    dt: float = 0.02,
    dof: int = 3,
    pinv: PinvConfig | None = None,
    qp: QpConfig | None = None,
    dynamic: DynamicConfig | None = None,
) -> list:
    """The allocation artefacts of one vessel for the compiled bundle.

    Parameters
    ----------
    params : VesselParams
        Vessel.
    dt : float
        Sample time [s] of the QP rate limits and of the dynamic allocator (ignored for a
        config given explicitly).
    dof : {3, 6}
        DOF set (ignored for a config given explicitly).
    pinv, qp, dynamic : config, optional
        Options of each allocator.

    Returns
    -------
    list of casadi.Function
        ``[<prefix>_alloc_pinv, <prefix>_alloc_qp, <prefix>_alloc_dynamic]``; put
        `layout_meta` ``(params, dof)`` into the manifest for `gnc.allocation.outputs`.
    """
    from gnc.allocation.dynamic import dynamic_function
    from gnc.allocation.pinv import pinv_function
    from gnc.allocation.qp import qp_function

    return [
        pinv_function(params, pinv or PinvConfig(dof=dof)),
        qp_function(params, qp or QpConfig(dof=dof, dt=dt)),
        dynamic_function(params, dynamic or DynamicConfig(dof=dof, dt=dt)),
    ]
