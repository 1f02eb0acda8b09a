"""Observers: EKF derived from the vessel model and the nonlinear passive observer.

Symbolic builders (need CasADi): `ekf_functions`, `passive_observer`, `passive_gains`,
`bundle_functions`. Per-tick wrappers that only need NumPy and a runtime (compiled library or
CasADi): `Ekf`, `PassiveObserver` in `gnc.observers.filters`. Submodules are imported lazily,
so ``from gnc.observers.filters import Ekf`` does not import CasADi.

Typical 3 DOF use (motion capture at 50 Hz)::

    from gnc.models import fleet
    from gnc.observers import make_ekf
    ekf = make_ekf(fleet.load("voyager"), dt=0.02)      # or runtime=runtime.load(lib.path)
    ekf.predict(tau)            # every tick, tau = [X, Y, N] commanded [N, N m]
    ekf.update_pose(z)          # when a pose [x, y, psi] arrives; returns accepted
                                # (recover=True: the tick's recovering gate, GateRecovery)
    ekf.x_hat, ekf.P            # [x, y, psi, u, v, r], (6, 6)
"""

from __future__ import annotations

from gnc._lazy import lazy_names

__all__ = [
    "RECOVERY",
    "Ekf",
    "EkfFunctions",
    "EkfNoise",
    "GateRecovery",
    "MeasurementWarning",
    "PassiveGains",
    "PassiveObserver",
    "bundle_functions",
    "cv_filter",
    "ekf_functions",
    "load_config",
    "load_ekf_noise",
    "make_ekf",
    "make_passive_observer",
    "passive_gains",
    "passive_observer",
]

_LAZY = {
    "EkfFunctions": "ekf",
    "ekf_functions": "ekf",
    "GateRecovery": "ekf",
    "RECOVERY": "ekf",
    "Ekf": "filters",
    "MeasurementWarning": "filters",
    "PassiveObserver": "filters",
    "EkfNoise": "noise",
    "load_config": "noise",
    "load_ekf_noise": "noise",
    "PassiveGains": "passive",
    "passive_gains": "passive",
    "passive_observer": "passive",
    "bundle_functions": "factory",
    "cv_filter": "baseline",
    "make_ekf": "factory",
    "make_passive_observer": "factory",
}


__getattr__, __dir__ = lazy_names(__name__, {n: f"{__name__}.{m}" for n, m in _LAZY.items()})
