"""Vessel models: parameters, the fleet catalogue, the symbolic model and its integrators."""

from gnc.models import fleet, waves
from gnc.models.integrators import LinearModel, dynamics_jacobian, linearize, rk4, step_jacobian
from gnc.models.params import DOF3_INDEX, Restoring, RigidBody, Thruster, VesselParams
from gnc.models.shoebox import shoebox
from gnc.models.simulate import Trajectory, simulate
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
