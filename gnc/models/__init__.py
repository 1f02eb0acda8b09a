"""Vessel models: parameters, the fleet catalogue, the symbolic model and its integrators.

Importing the package loads only NumPy modules; each other public name is loaded from its
module on first use (PEP 562), so reading a fleet TOML (`fleet`, `params`, `actuators`,
`hull_params`: NumPy only) does not import CasADi or SciPy. The symbolic model
(`VesselModel`, `rk4`, the Jacobians; `simulate` when called) needs CasADi, the wave spectra
(`waves`) SciPy: the ``design`` extra.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from gnc._lazy import lazy_names

# ``shoebox`` and ``simulate`` name both a submodule and the function it defines: loading the
# submodule sets the package attribute to the module, so these two are bound here, once, to
# the functions (both modules import NumPy only).
from gnc.models.shoebox import shoebox
from gnc.models.simulate import Trajectory, simulate

if TYPE_CHECKING:  # the names below, for type checkers and IDEs
    from gnc.models import fleet, waves
    from gnc.models.integrators import (
        LinearModel,
        dynamics_jacobian,
        linearize,
        rk4,
        step_jacobian,
    )
    from gnc.models.params import DOF3_INDEX, Restoring, RigidBody, Thruster, VesselParams
    from gnc.models.vessel import Hydrodynamics, VesselModel, check_input, check_state

__all__ = [
    "DOF3_INDEX",
    "Hydrodynamics",
    "LinearModel",
    "Restoring",
    "RigidBody",
    "Thruster",
    "Trajectory",
    "VesselModel",
    "VesselParams",
    "check_input",
    "check_state",
    "dynamics_jacobian",
    "fleet",
    "linearize",
    "rk4",
    "shoebox",
    "simulate",
    "step_jacobian",
    "waves",
]

#: Public name -> the module that defines it (a submodule maps to itself).
_HOME = {
    "fleet": "gnc.models.fleet",
    "waves": "gnc.models.waves",
    "LinearModel": "gnc.models.integrators",
    "dynamics_jacobian": "gnc.models.integrators",
    "linearize": "gnc.models.integrators",
    "rk4": "gnc.models.integrators",
    "step_jacobian": "gnc.models.integrators",
    "DOF3_INDEX": "gnc.models.params",
    "Restoring": "gnc.models.params",
    "RigidBody": "gnc.models.params",
    "Thruster": "gnc.models.params",
    "VesselParams": "gnc.models.params",
    "Hydrodynamics": "gnc.models.vessel",
    "VesselModel": "gnc.models.vessel",
    "check_input": "gnc.models.vessel",
    "check_state": "gnc.models.vessel",
}

__getattr__, __dir__ = lazy_names(__name__, _HOME)
