"""gnc: guidance, navigation and control for marine surface vessels.

One symbolic CasADi vessel model; every artefact (integrator, Jacobians, allocation,
controllers, observers) derived from it, code-generated to C and compiled.
``gnc.rt.runtime`` loads the compiled library without CasADi.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
