"""Model predictive control: the NMPC optimal control problems and their compiled solvers.

``gnc.mpc.mpc_functions(vessel, config)`` returns ``{"<vessel>_3dof_mpc_<variant>": Function}``
with the ports of the MPC contract (`gnc.mpc.solver`); `MpcConfig` holds the options and reads
the ``[mpc]`` TOML table (`gnc.mpc.config`); the OCP itself is `gnc.mpc.ocp`, the actuator
limits of both variants `gnc.mpc.limits`, the stage-wise interior-point QP `gnc.mpc.ipm`, the
same OCP in do-mpc (the tests' peer) `gnc.mpc.dompc`. Design side (CasADi, SciPy); the
configuration module alone imports with NumPy only.
"""

from gnc._lazy import lazy_names
from gnc.mpc.config import (
    SCHEMA,
    SOLVERS,
    VARIANTS,
    MpcConfig,
    load_mpc_config,
    mpc_config_from_table,
)

__all__ = [
    "SCHEMA",
    "SOLVERS",
    "VARIANTS",
    "MpcConfig",
    "MpcOcp",
    "build_ocp",
    "load_mpc_config",
    "mpc_config_from_table",
    "mpc_function",
    "mpc_functions",
    "reference_solver",
    "tau_box",
    "terminal_weight",
    "thruster_decisions",
    "warm_start_size",
]

_LAZY = {
    "MpcOcp": "gnc.mpc.ocp",
    "build_ocp": "gnc.mpc.ocp",
    "terminal_weight": "gnc.mpc.ocp",
    "mpc_function": "gnc.mpc.solver",
    "mpc_functions": "gnc.mpc.solver",
    "reference_solver": "gnc.mpc.solver",
    "warm_start_size": "gnc.mpc.solver",
    "tau_box": "gnc.mpc.limits",
    "thruster_decisions": "gnc.mpc.limits",
}

__getattr__, __dir__ = lazy_names(__name__, _LAZY)
