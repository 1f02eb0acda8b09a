"""Sea states (gnc.hydro.seastate): realised moments, Hs of a time series, cos-2s spreading.

Oracles: the spectrum's closed-form ``m0 = Hs^2 / 16`` and its numerical integral; the time
series' own variance; the analytic circular moments of cos-2s and a quadrature of its density;
the existing long-crested realisation `gnc.models.waves.WaveRealisation`; a single regular
wave's closed form (dispersion, direction).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gnc.errors import ArgumentError
from gnc.hydro.seastate import (
    SeaState,
    WaveComponents,
    cos2s_moments,
    cos2s_spreading,
    elevation,
    realise_sea,
)
from gnc.models.waves import WaveRealisation, jonswap, pierson_moskowitz, spectral_moment


@pytest.mark.parametrize("spectrum", ["jonswap", "pm"])
@pytest.mark.parametrize("n", [100, 500])
def test_realised_m0_within_2_percent(spectrum, n):
    state = SeaState(Hs=0.03, Tp=1.0, spectrum=spectrum, n_components=n, seed=3)
    c = realise_sea(state)
    w = np.linspace(0.0, 60.0 * state.omega_p, 400001)
    S = (
        pierson_moskowitz(w, 0.03, 1.0)
        if spectrum == "pm"
        else jonswap(w, 0.03, 1.0, 3.3, normalise="exact")
    )
    m0_spec = spectral_moment(w, S)
    assert m0_spec == pytest.approx(0.03**2 / 16.0, rel=1e-3)
    assert c.m0 == pytest.approx(m0_spec, rel=0.02)


def test_hs_from_a_long_time_series():
    state = SeaState(Hs=0.05, Tp=1.2, n_components=500, seed=11, spreading=4.0)
    c = realise_sea(state)
    t = np.arange(0.0, 3600.0, 0.05)
    for x, y in ((0.0, 0.0), (2.5, -1.0)):
        zeta = elevation(c, t, x, y)
        hs = 4.0 * float(np.std(zeta))
        assert hs == pytest.approx(0.05, rel=0.03)
        assert abs(float(np.mean(zeta))) < 0.01 * 0.05


def test_non_repeating_frequencies_and_shared_draws():
    long = realise_sea(SeaState(Hs=0.03, Tp=1.0, n_components=300, seed=5))
    short = realise_sea(SeaState(Hs=0.03, Tp=1.0, n_components=300, seed=5, spreading=2.0))
    other = realise_sea(SeaState(Hs=0.03, Tp=1.0, n_components=300, seed=6))
    lo, hi = SeaState(Hs=0.03, Tp=1.0).band
    dw = (hi - lo) / 300
    bins = np.floor((long.omega - lo) / dw).astype(int)
    np.testing.assert_array_equal(bins, np.arange(300))  # one frequency inside each bin
    # not on a regular grid: the spacing varies, so the sea has no period 2 pi / d_omega
    assert np.std(np.diff(long.omega)) > 0.2 * dw
    np.testing.assert_array_equal(long.omega, short.omega)
    np.testing.assert_array_equal(long.phase, short.phase)
    assert not np.allclose(long.phase, other.phase)
    assert np.all(long.direction == 0.0)
    np.testing.assert_allclose(long.k, long.omega**2 / 9.81, rtol=1e-15)


def test_long_crested_elevation_equals_the_existing_realisation():
    c = realise_sea(SeaState(Hs=0.04, Tp=1.0, n_components=200, seed=2))
    r = WaveRealisation(omega=c.omega, amplitude=c.amplitude, phase=c.phase, d_omega=1.0)
    t = np.linspace(0.0, 50.0, 1001)
    np.testing.assert_allclose(elevation(c, t), r.elevation(t), rtol=0, atol=1e-15)


def test_regular_wave_closed_form_travels_towards_its_direction():
    w, chi, g = 4.0, 0.6, 9.81
    k = w**2 / g
    c = WaveComponents(amplitude=[0.02], omega=[w], phase=[0.3], direction=[chi], k=[k])
    t = np.linspace(0.0, 10.0, 101)
    x, y = 1.3, -0.7
    expect = 0.02 * np.cos(w * t - k * (x * math.cos(chi) + y * math.sin(chi)) + 0.3)
    np.testing.assert_allclose(elevation(c, t, x, y), expect, atol=1e-15)
    # a crest moves at the phase speed g / omega along chi: zeta(t, r) = zeta(t + d/c, r + d e)
    d, cp = 0.8, g / w
    ahead = elevation(c, t + d / cp, x + d * math.cos(chi), y + d * math.sin(chi))
    np.testing.assert_allclose(ahead, elevation(c, t, x, y), atol=1e-14)


@pytest.mark.parametrize("s", [1.0, 2.0, 10.0])
def test_cos2s_density_and_analytic_moments(s):
    chi = np.linspace(-np.pi, np.pi, 200001)
    D = cos2s_spreading(chi, 0.0, s)
    assert np.trapezoid(D, chi) == pytest.approx(1.0, abs=1e-9)
    m1, m2 = cos2s_moments(s)
    assert np.trapezoid(D * np.cos(chi), chi) == pytest.approx(m1, abs=1e-9)
    assert np.trapezoid(D * np.cos(2 * chi), chi) == pytest.approx(m2, abs=1e-9)


@pytest.mark.parametrize("s", [1.0, 4.0])
def test_random_directions_follow_cos2s(s):
    chi0 = 1.0
    n = 20000
    c = realise_sea(SeaState(Hs=0.03, Tp=1.0, n_components=n, seed=9, spreading=s, direction=chi0))
    d = c.direction - chi0
    m1, m2 = cos2s_moments(s)
    tol = 4.0 / math.sqrt(n)  # |cos| <= 1: four standard errors at most
    assert np.mean(np.cos(d)) == pytest.approx(m1, abs=tol)
    assert np.mean(np.cos(2 * d)) == pytest.approx(m2, abs=tol)
    assert abs(np.mean(np.sin(d))) < tol  # symmetric about the mean direction
    assert np.all((c.direction >= -np.pi) & (c.direction < np.pi))


def test_direction_grid_is_equal_energy():
    n_dir, n = 7, 700
    c = realise_sea(
        SeaState(
            Hs=0.03,
            Tp=1.0,
            n_components=n,
            seed=4,
            spreading=2.0,
            directions="grid",
            n_directions=n_dir,
        )
    )
    values, counts = np.unique(np.round(c.direction, 12), return_counts=True)
    assert values.size == n_dir and np.all(counts == n // n_dir)
    # each grid direction is the middle of an equal-probability sector of D
    chi = np.linspace(-np.pi, np.pi, 400001)
    cdf = np.cumsum(cos2s_spreading(chi, 0.0, 2.0)) * (chi[1] - chi[0])
    q = np.interp(np.sort(values), chi, cdf)
    np.testing.assert_allclose(q, (np.arange(n_dir) + 0.5) / n_dir, atol=1e-4)


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"Hs": -1.0, "Tp": 1.0}, "Hs"),
        ({"Hs": 0.03, "Tp": 1.0, "spectrum": "bretschneider"}, "spectrum"),
        ({"Hs": 0.03, "Tp": 1.0, "gamma": 0.5}, "gamma"),
        ({"Hs": 0.03, "Tp": 1.0, "spreading": 0.0}, "spreading"),
        ({"Hs": 0.03, "Tp": 1.0, "n_components": 0}, "n_components"),
        ({"Hs": 0.03, "Tp": 1.0, "omega_min": 5.0, "omega_max": 2.0}, "band"),
    ],
)
def test_bad_sea_states_are_one_line_errors(kwargs, word):
    with pytest.raises(ArgumentError, match=word) as exc:
        SeaState(**kwargs)
    assert "\n" not in str(exc.value)


def test_components_check_their_shapes():
    with pytest.raises(ArgumentError, match="omega must have 2 entries"):
        WaveComponents(amplitude=[1, 1], omega=[1.0], phase=[0, 0], direction=[0, 0], k=[1, 1])
    z = WaveComponents.zero()
    assert z.n == 0 and float(elevation(z, 1.0)) == 0.0
