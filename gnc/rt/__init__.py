"""The run-time side of gnc: NumPy and the compiled library only, never CasADi.

What the simulation harness (`gnc.sim`) and the vessel loop (`gnc.hardware`) need: the
library loader (`runtime`, `compiled`) and its typed contract (`manifest`), the control
stack (`stack`), the goal sequencer, the run log, the reference guard, the strict
configuration reader, mode and observer enums, angles and 3 DOF kinematics. Conventions:
``gnc/codegen/conventions.md``. Modules are imported on demand (``from gnc.rt import
runtime``); this package imports nothing itself.
"""
