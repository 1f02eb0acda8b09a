"""The passive observer's wave model follows the scenario's sea state (issue 12).

The wave filter is set at run time by ``omega_wave`` (the sea's peak frequency; 0 in calm
water): its gains are the handbook's tuning rescaled in closed form, and with no sea the
4-corner test under the basin preset passes with the passive observer on the whole fleet
(with the Tp = 1 s wave model always on, 21 of 32 runs passed).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gnc.models import fleet
from gnc.observers import passive_gains, passive_observer

P = fleet.load("voyager")


def _step(f, x, y, tau, omega_wave) -> dict[str, np.ndarray]:
    """One observer step with a valid pose, outputs by name."""
    out = f(x, y, tau, 1.0, omega_wave)
    return {name: np.array(v).ravel() for name, v in zip(f.name_out(), out, strict=True)}


@pytest.mark.parametrize("omega", [3.0, 9.0])
def test_the_wave_model_is_the_tuning_at_the_seas_peak_frequency(omega):
    """Rescaled gains equal the handbook's rules evaluated at the sea's omega_0 directly."""
    rng = np.random.default_rng(4)
    x, y, tau = rng.normal(0, 0.1, 15), rng.normal(0, 0.1, 3), rng.normal(0, 0.5, 3)
    ours = _step(passive_observer(P), x, y, tau, omega)
    direct = _step(passive_observer(P, gains=passive_gains(P, omega_0=omega)), x, y, tau, omega)
    for name, v in direct.items():
        np.testing.assert_allclose(ours[name], v, rtol=1e-12, atol=1e-15, err_msg=name)
    # and it differs from the data file's tuning (Tp = 1 s): the input is not ignored
    nominal = _step(passive_observer(P), x, y, tau, 2.0 * np.pi)
    assert np.max(np.abs(nominal["x_next"] - ours["x_next"])) > 1e-4


def test_calm_water_has_no_wave_model():
    """omega_wave = 0: K1 = 0 and the wave state held at zero, eta_w_hat = 0."""
    rng = np.random.default_rng(5)
    x, y, tau = rng.normal(0, 0.1, 15), rng.normal(0, 0.1, 3), rng.normal(0, 0.5, 3)
    g = passive_gains(P)
    no_waves = passive_observer(P, gains=dataclasses.replace(g, K1=np.zeros((6, 3))))
    x0 = x.copy()
    x0[:6] = 0.0
    calm = _step(passive_observer(P), x, y, tau, 0.0)  # a wave state left by a sea is dropped
    ref = _step(no_waves, x0, y, tau, 0.0)
    np.testing.assert_allclose(calm["x_next"], ref["x_next"], rtol=1e-12, atol=1e-15)
    assert np.all(calm["x_next"][:6] == 0.0) and np.all(calm["eta_w_hat"] == 0.0)


def test_an_unmodelled_acceleration_costs_the_notch_lag_only_with_a_wave_model():
    """A vessel accelerating at 0.01 m/s^2 with no load known to the observer, pose measured
    exactly: the wave model (Tp = 1 s) adds the notch's stored ``-A_w^-1 K_1`` times the
    innovation to the estimate error (measured 11.5 mm against 3.3 mm after 20 s)."""
    f = passive_observer(P)
    dt, a = 0.02, 0.01
    err = {}
    for omega in (0.0, 2.0 * np.pi):
        x = np.zeros(15)
        for k in range(int(20 / dt)):
            y = np.array([0.5 * a * (k * dt) ** 2, 0.0, 0.0])
            x = np.array(f(x, y, np.zeros(3), 1.0, omega)[0]).ravel()
        err[omega] = abs(x[6] - 0.5 * a * ((k + 1) * dt) ** 2)
    assert err[2.0 * np.pi] > 2.5 * err[0.0], err


#: Seeds per vessel of the slow test (the failures of the wave model in calm water).
SEEDS: dict[str, tuple[int, ...]] = {
    "voyager": (6, 7),
    "enterprise": (2, 3),
    "saucer": (3, 4),
    "drillship": (0,),
}


@pytest.mark.slow
def test_four_corner_basin_passive_passes_on_the_fleet():
    """Seeds that failed with the Tp = 1 s wave model on in calm water (measured: Voyager 6
    and 7, Enterprise 2 and 3, Saucer 3 and 4, each a leg whose true pose left the tolerance
    within the hold the estimate saw) pass now; Drillship passed either way."""
    from gnc.sim.presets import apply_preset
    from gnc.sim.scenario import four_corner
    from gnc.sim.verify import run_many

    for vessel, seeds in SEEDS.items():
        base = apply_preset(four_corner(vessel, observer="passive"), "basin")
        res = run_many([base.with_(seed=s) for s in seeds], jobs=2)
        failed = [s for s, r in zip(seeds, res, strict=True) if not r.passed]
        assert not failed, (vessel, failed)
