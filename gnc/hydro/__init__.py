"""High-fidelity hydrodynamics: databases, sea states, wave loads, fluid memory (lazy imports)."""
