"""Wave loads against MCSimPython's `WaveLoad` on the CSAD data, same components, to 1e-9.

The components are built identically for both: amplitudes ``a``, frequencies ``w``, MCSimPython's
phases ``eps`` (its elevation is ``cos(w t - k x - eps)``, ours ``cos(w t - k x + phi)``, so
``phi = -eps``), directions ``chi`` (both: NED propagation direction) and ``k = w^2 / 9.81``.
Where MCSimPython departs from the data's conventions or from its own intent we either feed
it what it needs or place the components where the departure has no effect; each case is
one test or one line below (and listed in `gnc.hydro.loads`):

1. It evaluates ``amp cos(w t - k x - eps - phase)``: the RAO phase with the wrong sign (the
   file's phases are leads, `tests/test_hydro_csad.py`). For the comparison our database gets
   the conjugate RAO (``_mcsim_db``).
2. It interpolates the file's raw, unwrapped-by-nobody phases linearly in frequency and in
   heading; across a raw jump of more than pi the interpolated phase is meaningless. The
   comparison off the heading grid uses cells without such jumps (``_cells_without_jumps``);
   `test_raw_phase_interpolation_bug` shows the effect where there is one.
3. Its second-order load takes the mean of the components' relative headings and the nearest
   of 360 headings ``linspace(0, 2 pi, 360)`` (steps of 360/359 deg, not 1 deg); the comparison
   is long-crested with the relative heading on that grid
   (`test_second_order_uses_the_mean_heading`: a sea from 5 and 355 deg becomes a head sea).
4. Its ``__call__`` passes ``eta[-2]`` (pitch of a 6 DOF pose) as the heading of the
   second-order load: we call ``first_order_loads(t, eta)`` and ``second_order_loads(t, psi)``.
5. Its second-order load ignores the vessel's position (phases at the NED origin): compared
   at ``x = y = 0``.
6. Its second-order load uses ``cos((w_i - w_j) t + eps_i - eps_j)``: the phases with the sign
   opposite to its first-order load and its elevation, so its wave groups (slowly varying
   drift) are not the groups of its own elevation. Ours are (`test_hydro_loads`: the Newman
   load of a constant drift coefficient is ``D`` times the squared envelope of the elevation).
   For the second-order comparison MCSimPython gets ``eps = +phi``.
7. Its drift between 350 and 360 deg is held at the 350 deg value (no periodic closure):
   `test_drift_held_beyond_the_last_heading`.
"""

from __future__ import annotations

import dataclasses
import json

import MCSimPython  # noqa: F401  (test extra: missing means a failed set-up, not a skip)
import numpy as np
import pytest
from MCSimPython.waves.wave_loads import WaveLoad

from gnc.hydro.csad import csad_files, load_csad
from gnc.hydro.loads import wave_load_model
from gnc.hydro.seastate import WaveComponents

DEG = np.pi / 180.0
G = 9.81
_WORST: list[float] = []


@pytest.fixture(scope="module")
def raw_phase():
    vessel_json, _ = csad_files()
    return np.asarray(json.loads(vessel_json.read_text())["forceRAO"]["phase"])[..., 0]


@pytest.fixture(scope="module")
def mcsim_db():
    db = load_csad(symmetrise_yaw_drift=False)  # MCSimPython reads the yaw drift as it is
    return dataclasses.replace(db, force_rao=np.conj(db.force_rao))  # point 1


def _cells_without_jumps(raw_phase, omega, j_head):
    """Frequency cells i whose raw phases differ by less than pi between frequency neighbours
    and between the headings j_head, j_head + 1 (all DOFs), so that interpolating them raw
    equals interpolating the shortest arc (point 2)."""
    p = raw_phase  # (dof, w, heading)
    jn = (j_head + 1) % p.shape[2]
    ok = np.all(np.abs(np.diff(p[:, :, [j_head, jn]], axis=1)) < np.pi, axis=(0, 2))
    head = np.all(np.abs(p[:, :, jn] - p[:, :, j_head]) < np.pi, axis=0)
    return np.flatnonzero(ok & head[:-1] & head[1:])


def _freqs_in_cells(omega, cells, n, rng):
    i = rng.choice(cells, size=n)
    return omega[i] + rng.uniform(0.05, 0.95, n) * (omega[i + 1] - omega[i])


def _pair(db, a, w, eps, chi, **kw):
    comps = WaveComponents(amplitude=a, omega=w, phase=-eps, direction=chi, k=w**2 / G)
    vessel_json, _ = csad_files()
    theirs = WaveLoad(a, w, eps, chi, str(vessel_json), **kw)
    return wave_load_model(db, comps), theirs


def _close(ours, theirs, tol=1e-9):
    scale = np.maximum(np.abs(theirs), 1e-3 * np.abs(theirs).max())
    err = np.abs(ours - theirs) / scale
    assert err.max() < tol, (err, ours, theirs)
    _WORST.append(float(err.max()))


def test_first_order_on_heading_grid(mcsim_db, raw_phase):
    """Long- and short-crested, relative headings on the 10 deg grid, off-grid frequencies,
    the vessel away from the origin and turned."""
    rng = np.random.default_rng(0)
    omega = mcsim_db.omega
    p = raw_phase
    cells = np.flatnonzero(np.all(np.abs(np.diff(p, axis=1)) < np.pi, axis=(0, 2)))
    cells = cells[omega[cells] > 2.0]
    n = 25
    w = np.sort(_freqs_in_cells(omega, cells, n, rng))
    a = rng.uniform(0.002, 0.01, n)
    eps = rng.uniform(0, 2 * np.pi, n)
    for psi, rel in ((0.0, 30.0), (0.4, 150.0), (-2.0, 270.0), (1.0, None)):
        if rel is None:  # short-crested: each component on its own grid heading
            chi = psi + rng.integers(0, 36, n) * 10 * DEG
        else:
            chi = np.full(n, psi + rel * DEG)
        ours, theirs = _pair(mcsim_db, a, w, eps, chi)
        for t, x, y in ((0.0, 0.0, 0.0), (2.3, 0.7, -1.1), (17.9, -3.0, 2.0)):
            eta = np.array([x, y, 0.0, 0.0, 0.0, psi])
            _close(ours.evaluate(t, eta)["tau_wf"], theirs.first_order_loads(t, eta))


def test_first_order_off_heading_grid(mcsim_db, raw_phase):
    """Relative headings between grid headings (linear interpolation in heading), in the beam-sea
    cells where the file's raw phases have no jumps."""
    rng = np.random.default_rng(1)
    omega = mcsim_db.omega
    for j_head in (8, 26):  # cells 80-90 deg and 260-270 deg
        cells = _cells_without_jumps(raw_phase, omega, j_head)
        cells = cells[omega[cells] > 1.5]
        assert cells.size >= 8
        n = 20
        w = _freqs_in_cells(omega, cells, n, rng)
        a = rng.uniform(0.002, 0.01, n)
        eps = rng.uniform(0, 2 * np.pi, n)
        psi = 0.3
        for rel in (j_head * 10 + 2.5, j_head * 10 + 7.1):
            ours, theirs = _pair(mcsim_db, a, w, eps, np.full(n, psi + rel * DEG))
            for t in (0.0, 5.5):
                eta = np.array([0.4, 0.2, 0.0, 0.0, 0.0, psi])
                _close(ours.evaluate(t, eta)["tau_wf"], theirs.first_order_loads(t, eta))


def test_second_order_newman_and_geometric(mcsim_db):
    """Mean plus slowly varying drift, long-crested, relative heading on MCSimPython's 360-point
    grid (point 3), at the origin (point 5), its phases eps = +phi (point 6), off-grid
    frequencies."""
    rng = np.random.default_rng(2)
    n = 30
    w = np.sort(rng.uniform(2.0, 9.0, n))
    a = rng.uniform(0.002, 0.01, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    grid = np.linspace(0.0, 2 * np.pi, 360)
    for method, qtf in (("Newman", "newman"), ("geo-mean", "geometric")):
        for j, psi in ((30, 0.2), (140, -1.0), (250, 2.5)):
            chi = np.full(n, psi + grid[j])
            comps = WaveComponents(amplitude=a, omega=w, phase=phi, direction=chi, k=w**2 / G)
            vessel_json, _ = csad_files()
            theirs = WaveLoad(a, w, phi, chi, str(vessel_json), qtf_method=method)
            ours = wave_load_model(mcsim_db, comps, qtf=qtf)
            for t in (0.0, 3.1, 40.0):
                eta = np.array([0.0, 0.0, 0.0, 0.0, 0.0, psi])
                out = ours.evaluate(t, eta)
                _close(out["tau_mean"] + out["tau_sv"], theirs.second_order_loads(t, psi))


def test_call_uses_pitch_as_heading(mcsim_db):
    """Point 4: MCSimPython's WaveLoad(t, eta) = first order + second order at heading eta[-2]."""
    vessel_json, _ = csad_files()
    n = 5
    w = np.linspace(4.0, 6.0, n)
    wl = WaveLoad(np.full(n, 0.01), w, np.zeros(n), np.full(n, 0.5), str(vessel_json))
    eta = np.array([0.0, 0.0, 0.0, 0.0, 0.05, 1.2])
    total = wl(1.0, eta)
    np.testing.assert_allclose(
        total, wl.first_order_loads(1.0, eta) + wl.second_order_loads(1.0, eta[4]), rtol=1e-12
    )
    assert not np.allclose(total, wl.first_order_loads(1.0, eta) + wl.second_order_loads(1.0, 1.2))


def test_raw_phase_interpolation_bug(mcsim_db, raw_phase):
    """Point 2: in a heading cell where the file's heave phase jumps by a multiple of 2 pi,
    MCSimPython's heave load between the grid headings leaves the envelope of the two grid
    values; ours (shortest arc) and the complex interpolation stay inside and close."""
    omega = mcsim_db.omega
    p = raw_phase[2]  # heave (w, heading)
    jumps = np.argwhere(np.abs(np.roll(p, -1, axis=1) - p) > np.pi)
    jumps = [(i, j) for i, j in jumps if 2.0 < omega[i] < 8.0]
    assert jumps, "the file has heave-phase jumps between headings"
    i, j = jumps[0]
    w = np.array([omega[i]])
    a, eps = np.array([0.01]), np.array([0.0])
    chi = np.array([(j * 10 + 5) * DEG])  # mid-cell, psi = 0
    ours, theirs = _pair(mcsim_db, a, w, eps, chi)
    comps = WaveComponents(amplitude=a, omega=w, phase=-eps, direction=chi, k=w**2 / G)
    cplx = wave_load_model(mcsim_db, comps, interpolation="complex")
    ts = np.linspace(0.0, 2 * np.pi / w[0], 64)
    eta = np.zeros(6)
    heave = lambda f: np.array([f(t)[2] for t in ts])  # noqa: E731
    h_theirs = heave(lambda t: theirs.first_order_loads(t, eta))
    h_ours = heave(lambda t: ours.evaluate(t, eta)["tau_wf"])
    h_cplx = heave(lambda t: cplx.evaluate(t, eta)["tau_wf"])
    amp = 0.01 * np.abs(mcsim_db.force_rao[i, [j, (j + 1) % 36], 2])
    assert np.abs(h_ours).max() <= amp.max() * (1 + 1e-9)
    assert np.abs(h_ours - h_cplx).max() < 0.1 * amp.max()
    assert np.abs(h_theirs - h_ours).max() > 0.2 * amp.max()


def teardown_module(module):
    if _WORST:
        print(f"\nworst relative difference to MCSimPython: {max(_WORST):.2e}")


def test_drift_held_beyond_the_last_heading(mcsim_db):
    """Point 7: between 350 and 360 deg MCSimPython holds the drift at its 350 deg value;
    ours closes the circle (linear towards 0 deg). Theirs equals ours at exactly 350 deg."""
    rng = np.random.default_rng(5)
    n = 12
    w = np.sort(rng.uniform(3.0, 8.0, n))
    a = rng.uniform(0.002, 0.01, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    grid = np.linspace(0.0, 2 * np.pi, 360)
    j = 355  # 356.0 deg
    vessel_json, _ = csad_files()
    theirs = WaveLoad(a, w, phi, np.full(n, grid[j]), str(vessel_json))
    mean_theirs = np.einsum("k,dkk,k->d", a, theirs._Q[:, j], a)

    def ours_at(beta):
        comps = WaveComponents(amplitude=a, omega=w, phase=phi, direction=np.full(n, beta),
                               k=w**2 / G)
        return wave_load_model(mcsim_db, comps).evaluate(0.0, np.zeros(6))["tau_mean"]

    np.testing.assert_allclose(mean_theirs, ours_at(350 * DEG), rtol=1e-9, atol=1e-12)
    assert np.abs(ours_at(grid[j]) - mean_theirs)[0] > 1e-3 * np.abs(mean_theirs[0])


def test_second_order_uses_the_mean_heading(mcsim_db):
    """Point 3: a sea from 5 and 355 deg (relative) is nearly a following sea, but
    MCSimPython's second-order load uses the mean heading, 180 deg: a head sea."""
    rng = np.random.default_rng(6)
    n = 10
    w = np.sort(rng.uniform(3.0, 8.0, n))
    a = rng.uniform(0.002, 0.01, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    chi = np.where(np.arange(n) % 2 == 0, 5 * DEG, 355 * DEG)
    vessel_json, _ = csad_files()
    theirs = WaveLoad(a, w, phi, chi, str(vessel_json))
    grid = np.linspace(0.0, 2 * np.pi, 360)
    j = int(np.argmin(np.abs(grid - np.pi)))
    t = 0.0
    head = WaveComponents(amplitude=a, omega=w, phase=phi, direction=np.full(n, grid[j]),
                          k=w**2 / G)
    out_head = wave_load_model(mcsim_db, head).evaluate(t, np.zeros(6))
    np.testing.assert_allclose(theirs.second_order_loads(t, 0.0),
                               out_head["tau_mean"] + out_head["tau_sv"], rtol=1e-9, atol=1e-12)
    ours = wave_load_model(mcsim_db, WaveComponents(amplitude=a, omega=w, phase=phi,
                                                    direction=chi, k=w**2 / G))
    surge = ours.evaluate(t, np.zeros(6))["tau_mean"][0]
    assert surge > 0 > out_head["tau_mean"][0]  # following sea pushes forward, head sea back
