"""Code generation: bundle CasADi Functions, generate C, compile, cache by content hash.

>>> from gnc.codegen import Bundle, build, casadi_runtime     # doctest: +SKIP
>>> lib = build(Bundle("voyager", [step, jac], params=p))    # doctest: +SKIP
>>> from gnc.rt import runtime                                   # doctest: +SKIP
>>> rt = runtime.load(lib.path)                               # doctest: +SKIP
"""

from gnc.codegen.builder import (
    TARGETS,
    BuiltLibrary,
    Toolchain,
    build,
    default_cache_dir,
    toolchain,
)
from gnc.codegen.bundle import Bundle, batched, describe_function
from gnc.codegen.driver import (
    DriverTiming,
    bench_with_driver,
    build_driver,
    driver_source,
    evaluate_with_driver,
)
from gnc.codegen.reference import CasadiFunction, CasadiRuntime, casadi_runtime

__all__ = [
    "TARGETS",
    "BuiltLibrary",
    "Bundle",
    "CasadiFunction",
    "CasadiRuntime",
    "DriverTiming",
    "Toolchain",
    "batched",
    "bench_with_driver",
    "build",
    "build_driver",
    "casadi_runtime",
    "default_cache_dir",
    "describe_function",
    "driver_source",
    "evaluate_with_driver",
    "toolchain",
]
