"""Design C/S Voyager's velocity (PI-RFF) and DP gains and write them to a gains file.

Run::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python examples/design_voyager.py --out voyager_gains.toml

The pipeline: vessel parameters -> 3 DOF M, D -> gains (discrete PI-RFF at the controller
rate, DP PID by bandwidth) -> robustness at +-30 % M and D -> gains file, which
``gnc.design.load_gains`` reads for the controllers and the bundle.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np

from gnc.design import (
    default_gains,
    dp_robustness,
    save_gains,
    velocity_robustness,
)
from gnc.models import fleet

log = logging.getLogger("design_voyager")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("voyager_gains.toml"))
    parser.add_argument("--rate", type=float, default=50.0, help="controller rate [Hz]")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")

    params = fleet.load("voyager")
    M, D = params.matrices_3dof()
    gains = default_gains(params, controller_rate_hz=args.rate)
    log.info(
        "velocity K_p = %s, K_i = %s", np.diag(gains.velocity.K_p), np.diag(gains.velocity.K_i)
    )
    log.info(
        "DP K_p = %s, K_d = %s, K_i = %s",
        *(np.diag(k) for k in (gains.dp.K_p, gains.dp.K_d, gains.dp.K_i)),
    )
    log.info("reference filter omega = %s rad/s", gains.ref_filter.omega)

    # robustness at +-30 % M and D (continuous-time analysis of the sampled gains)
    for case in velocity_robustness(gains.velocity, M, D):
        log.info(
            "velocity  M x%.1f D x%.1f stable=%s rise %s s overshoot %s %%",
            case.scale_M,
            case.scale_D,
            case.stable,
            np.round(case.rise_time, 2),
            np.round(case.overshoot, 1),
        )
    for case in dp_robustness(gains.dp, M, D):
        log.info(
            "DP        M x%.1f D x%.1f stable=%s rise %s s overshoot %s %%",
            case.scale_M,
            case.scale_D,
            case.stable,
            np.round(case.rise_time, 2),
            np.round(case.overshoot, 1),
        )
    save_gains(gains, args.out)
    log.info("wrote %s", args.out)


if __name__ == "__main__":
    main()
