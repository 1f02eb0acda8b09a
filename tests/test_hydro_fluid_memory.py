"""Fluid memory (Cummins radiation) fitted as a state space: gnc.hydro.fluid_memory.

Oracles: (a) a known stable, passive rational kernel of order 4 (poles, A(w), B(w) and the
closed-form impulse response); (b) the lab's CSAD data (MCSimPython, read through
gnc.hydro.csad): A(w), B(w) of the assembled state space within 5 % over the database's
frequencies, errors relative to max_w |A_ij| and max_w |B_ij| of each pair (diagonal and
off-diagonal alike); (c) the impulse response Cr exp(Ar t) Br against
K(t) = (2/pi) int B(w) cos(w t) dw by quadrature of the data.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from gnc.errors import ArgumentError
from gnc.hydro.fluid_memory import (
    FluidMemory,
    fit_fluid_memory,
    fit_kernel,
    retardation_from_damping,
    select_pairs,
)

# ------------------------------------------------------------------ (a) a known system

# K(s) = sum_k c_k s / (s^2 + 2 zeta_k w_k s + w_k^2): relative degree 1, zero at s = 0,
# Re K(jw) = sum_k 2 c_k zeta_k w_k w^2 / |w_k^2 - w^2 + 2j zeta_k w_k w|^2 >= 0 (passive).
_MODES = ((120.0, 0.35, 1.2), (60.0, 0.6, 4.0))  # (c_k [kg/s^2], zeta_k, w_k [rad/s])
_A_INF = 37.5


def _known_kernel(w: np.ndarray) -> np.ndarray:
    s = 1j * w
    return sum(c * s / (s**2 + 2 * z * wk * s + wk**2) for c, z, wk in _MODES)


def _known_poles() -> np.ndarray:
    return np.concatenate([np.roots([1.0, 2 * z * wk, wk**2]) for _, z, wk in _MODES])


def _known_impulse(t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(t)
    for c, z, wk in _MODES:
        wd = wk * np.sqrt(1 - z**2)
        out += c * np.exp(-z * wk * t) * (np.cos(wd * t) - z * wk / wd * np.sin(wd * t))
    return out


@pytest.fixture(scope="module")
def known_data():
    w = np.linspace(0.1, 15.0, 60)
    K = _known_kernel(w)
    return w, _A_INF + K.imag / w, K.real


@pytest.mark.parametrize("a_inf", [_A_INF, None], ids=["A_inf given", "A_inf estimated"])
def test_known_kernel_recovered(known_data, a_inf):
    w, A, B = known_data
    fit = fit_kernel(w, A, B, A_inf=a_inf, i=2, j=2, tolerance=1e-6)
    assert fit.order == 4  # orders 2 and 3 cannot reach 1e-6; 4 is exact
    got = np.sort_complex(fit.poles)
    want = np.sort_complex(_known_poles())
    np.testing.assert_allclose(got, want, rtol=1e-6)
    np.testing.assert_allclose(fit.A_inf, _A_INF, rtol=1e-7)
    wd = np.linspace(0.05, 40.0, 400)  # beyond the fitted range too
    K = _known_kernel(wd)
    np.testing.assert_allclose(fit.damping(wd), K.real, atol=1e-6 * np.abs(K.real).max())
    np.testing.assert_allclose(fit.added_mass(wd), _A_INF + K.imag / wd, rtol=1e-7)
    t = np.linspace(0.0, 20.0, 200)
    np.testing.assert_allclose(fit.impulse_response(t), _known_impulse(t),
                               atol=1e-6 * _known_impulse(t).max())


def test_known_kernel_low_order_reports_error(known_data):
    w, A, B = known_data
    fit = fit_kernel(w, A, B, A_inf=_A_INF, i=2, j=2, orders=[2], tolerance=1e-6)
    assert not fit.met and fit.error > 1e-3
    assert fit.stable and fit.min_damping >= -1e-3


def test_retardation_quadrature_matches_closed_form():
    w = np.linspace(1e-3, 400.0, 400_001)
    t = np.linspace(0.0, 10.0, 41)
    K = retardation_from_damping(w, _known_kernel(w).real, t)
    want = _known_impulse(t)
    # at t = 0 the truncated tail is (2/pi) int_400^inf sum 2 c zeta w_k / w^2 dw
    want[0] -= 2.0 / np.pi * sum(2 * c * z * wk for c, z, wk in _MODES) / w[-1]
    np.testing.assert_allclose(K, want, atol=1e-3 * want[0])


def test_fit_rejects_bad_input(known_data):
    w, A, B = known_data
    with pytest.raises(ArgumentError, match="orders must be integers >= 2"):
        fit_kernel(w, A, B, orders=[1])
    with pytest.raises(ArgumentError, match="omega must hold at least 3 positive"):
        fit_kernel(w[::-1], A, B)
    with pytest.raises(ArgumentError, match="no memory to fit"):
        fit_kernel(w, A, 0.0 * B)
    with pytest.raises(ArgumentError, match="a_inf must be one of"):
        fit_fluid_memory(object(), a_inf="wamit")  # type: ignore[arg-type]


# ------------------------------------------------------------------ (b), (c) CSAD data


@pytest.fixture(scope="module")
def csad():
    from gnc.hydro.csad import load_csad

    db = load_csad()
    return db, fit_fluid_memory(db, a_inf="estimate", couplings="free")  # ~2 s; bounded ~10 s


def _kernel_from_ss(fm: FluidMemory, w: np.ndarray) -> np.ndarray:
    """K(jw) = Cr (jw I - Ar)^-1 Br straight from the assembled matrices."""
    eye = np.eye(fm.n_states)
    return np.stack([fm.Cr @ np.linalg.solve(1j * wk * eye - fm.Ar, fm.Br) for wk in w])


def test_csad_pairs_are_the_ship_couplings(csad):
    db, fm = csad
    pairs = set(fm.pairs)
    assert {(i, i) for i in range(6)} <= pairs
    # port-starboard symmetric hull: lateral couplings sway-roll, sway-yaw, roll-yaw and
    # heave-pitch; the strip-theory data have no surge coupling
    for i, j in ((1, 3), (1, 5), (3, 5), (2, 4)):
        assert (i, j) in pairs and (j, i) in pairs
    assert not any(0 in p and p != (0, 0) for p in pairs)
    assert select_pairs(db.A, db.B) == tuple(sorted(pairs))


def _check_within_5_percent(db, fm: FluidMemory) -> None:
    K = _kernel_from_ss(fm, db.omega)
    A_fit = fm.A_inf[None] + K.imag / db.omega[:, None, None]
    B_fit = K.real
    for i, j in fm.pairs:
        eA = np.max(np.abs(A_fit[:, i, j] - db.A[:, i, j])) / np.max(np.abs(db.A[:, i, j]))
        eB = np.max(np.abs(B_fit[:, i, j] - db.B[:, i, j])) / np.max(np.abs(db.B[:, i, j]))
        assert eA < 0.05 and eB < 0.05, f"pair {(i, j)}: e_A {eA:.3f}, e_B {eB:.3f}"
        assert fm.errors[(i, j)] == pytest.approx((eA, eB), rel=1e-6, abs=1e-9)
    # the methods agree with the matrices
    np.testing.assert_allclose(fm.damping(db.omega), B_fit, atol=1e-9 * np.abs(B_fit).max())
    np.testing.assert_allclose(fm.added_mass(db.omega), A_fit, rtol=1e-9, atol=1e-9)


def test_csad_fit_within_5_percent(csad):
    _check_within_5_percent(*csad)


def test_csad_stable_and_diagonal_passive(csad):
    db, fm = csad
    poles = np.linalg.eigvals(fm.Ar)
    assert np.all(poles.real < 0.0)
    assert np.abs(poles).max() <= 10.0 * db.omega[-1] * (1 + 1e-9)  # default max_pole
    w = np.logspace(np.log10(db.omega[0]) - 3, np.log10(db.omega[-1]) + 3, 3001)
    B = _kernel_from_ss(fm, w).real
    for i in range(6):
        assert np.min(B[:, i, i]) >= -1e-3 * np.max(np.abs(db.B[:, i, i])), f"DOF {i}"


def _min_eig(db, fm: FluidMemory) -> tuple[np.ndarray, np.ndarray, float]:
    w = np.logspace(np.log10(db.omega[0]) - 3, np.log10(db.omega[-1]) + 3, 3001)
    B = _kernel_from_ss(fm, w).real
    lam = np.linalg.eigvalsh(0.5 * (B + np.swapaxes(B, 1, 2)))[:, 0]
    scale = np.max(np.linalg.eigvalsh(0.5 * (db.B + np.swapaxes(db.B, 1, 2)))[:, -1])
    return w, lam / scale, scale


def test_csad_bounded_couplings_passive():
    """couplings="bounded" (~10 s): the 6 x 6 model is passive at every frequency, and still
    within 5 % (the fast default run checks the same fit errors with free couplings)."""
    from gnc.hydro.csad import load_csad

    db = load_csad()
    fm = fit_fluid_memory(db, a_inf="estimate")
    _check_within_5_percent(db, fm)
    assert fm.passivity.passive
    assert np.abs(fm.poles).max() <= 10.0 * db.omega[-1] * (1 + 1e-9)
    _, lam, _ = _min_eig(db, fm)
    assert lam.min() > -1e-3


def test_csad_matrix_passivity_reported(csad):
    db, fm = csad
    rep = fm.passivity
    assert rep.min_eig_data > -1e-6  # the data are passive at their frequencies
    w, lam, _ = _min_eig(db, fm)
    assert rep.min_eig_fit == pytest.approx(np.min(lam), abs=2e-3)
    bad = w[lam < -rep.tolerance]
    if bad.size:  # every violation of the fine grid lies in a reported interval (grid slack)
        lo = min(v[0] for v in rep.violations) / 1.05
        hi = max(v[1] for v in rep.violations) * 1.05
        assert np.all((bad >= lo) & (bad <= hi))
    else:
        assert rep.passive
    inside = (w >= db.omega[0]) & (w <= db.omega[-1])
    assert np.min(lam[inside]) > -0.01  # within the data's range the fit is passive


def test_csad_a_inf_estimate_against_lab_fit(csad):
    """The estimate against the lab's own (MSS FDI) A_inf, an independent estimate."""
    db, fm = csad
    assert fm.a_inf_source == "estimated"
    est, lab = np.diag(fm.A_inf), np.diag(db.A_inf)
    np.testing.assert_allclose(est[3], lab[3], rtol=0.01)  # roll: both converge
    np.testing.assert_allclose(est, lab, rtol=0.25)
    # the fitted A(w) tends to the estimate: A(w) = A_inf - K(0+) / w^2 + O(w^-4)
    K0 = fm.impulse_response([0.0])[0]
    w_hi = 1e3
    np.testing.assert_allclose(fm.added_mass([w_hi])[0], fm.A_inf - K0 / w_hi**2,
                               atol=1e-6 * np.abs(fm.A_inf).max())


def test_csad_impulse_response_against_quadrature(csad):
    """(c): Cr exp(Ar t) Br == (2/pi) int_0^inf B cos(w t) dw, B = data up to w_max, fit above.

    The data end at 9.36 rad/s with B still near its peak in sway, roll and yaw, so the tail
    above w_max (the fit's B, by QAWF Fourier quadrature) is part of the reference.
    """
    db, fm = csad
    t = np.linspace(0.0, 12.0, 25)
    K_fit = fm.impulse_response(t)
    K_data = retardation_from_damping(db.omega, db.B, t)
    wmax = float(db.omega[-1])
    for f in fm.fits:
        if (f.j, f.i) in fm.pairs and f.j < f.i:
            continue
        lam, V = np.linalg.eig(f.a)
        res = (f.c @ V)[0] * np.linalg.solve(V, f.b)[:, 0]

        def b_fit(w, lam=lam, res=res):
            return float(np.real(np.sum(res / (1j * w - lam))))

        tail = np.array([
            quad(b_fit, wmax, np.inf, limit=200)[0] if tk == 0.0
            else quad(b_fit, wmax, np.inf, weight="cos", wvar=tk, limlst=100)[0]
            for tk in t
        ]) * 2.0 / np.pi
        ref = K_data[:, f.i, f.j] + tail
        err = np.max(np.abs(K_fit[:, f.i, f.j] - ref)) / np.max(np.abs(ref))
        assert err < 0.05, f"pair {(f.i, f.j)}: K(t) error {err:.3f}"


def test_symbolic_form_matches_matrices(csad):
    import casadi as ca
    _, fm = csad
    x = ca.SX.sym("x_r", fm.n_states)
    nu = ca.SX.sym("nu", 6)
    x_dot, mu = fm.symbolic(x, nu)
    f = ca.Function("memory", [x, nu], [x_dot, mu], ["x_r", "nu"], ["x_r_dot", "mu"])
    rng = np.random.default_rng(3)
    xv, nv = rng.normal(size=fm.n_states), rng.normal(size=6)
    out = f(x_r=xv, nu=nv)
    np.testing.assert_allclose(out["x_r_dot"].full().ravel(), fm.Ar @ xv + fm.Br @ nv, rtol=1e-12,
                               atol=1e-9)
    np.testing.assert_allclose(out["mu"].full().ravel(), fm.Cr @ xv, rtol=1e-12, atol=1e-9)
    # only the block structure enters the graph
    nnz = np.count_nonzero(fm.Ar) + np.count_nonzero(fm.Br) + np.count_nonzero(fm.Cr)
    assert f.n_nodes() < 3 * nnz + 100


# ------------------------------------------------------------------ a synthetic database

_SCALE = np.array([1.0, 8.0, 20.0, 0.05, 10.0, 3.0])  # per DOF, of the known kernel
_COUPLING = 0.3  # sway-yaw: K_15 = K_51 = 0.3 sqrt(s_1 s_5) K, so B(w) stays >= 0


def _synthetic_kernel(w: np.ndarray) -> np.ndarray:
    K = _known_kernel(w)[:, None, None] * np.diag(_SCALE)[None]
    K[:, 1, 5] = K[:, 5, 1] = _COUPLING * np.sqrt(_SCALE[1] * _SCALE[5]) * _known_kernel(w)
    return K


@pytest.fixture(scope="module")
def synthetic_db():
    from gnc.hydro.database import HydroDatabase

    w = np.linspace(0.1, 15.0, 60)
    A_inf = np.diag(_A_INF * _SCALE)
    A_inf[1, 5] = A_inf[5, 1] = 1.5
    K = _synthetic_kernel(w)
    z = np.zeros((w.size, 2, 6))
    return HydroDatabase(vessel="synthetic", source="rational kernel of order 4 per pair",
                         omega=w, heading=np.array([0.0, np.pi]),
                         A=A_inf[None] + K.imag / w[:, None, None], B=K.real, A_inf=A_inf,
                         C=np.zeros((6, 6)), force_rao=z, motion_rao=z, drift=z)


def test_database_fit_uses_its_a_inf(synthetic_db):
    db = synthetic_db
    fm = fit_fluid_memory(db, tolerance=1e-6)
    assert set(fm.pairs) == {(i, i) for i in range(6)} | {(1, 5), (5, 1)}
    assert fm.a_inf_source == "database"
    np.testing.assert_array_equal(fm.A_inf, db.A_inf)
    assert fm.n_states == 4 * len(fm.pairs)
    wd = np.linspace(0.05, 40.0, 300)
    K = _synthetic_kernel(wd)
    np.testing.assert_allclose(fm.kernel(wd), K, atol=1e-6 * np.abs(K).max())
    assert fm.passivity.passive and fm.passivity.min_eig_fit > -1e-6
    est = fit_fluid_memory(db, a_inf="estimate", tolerance=1e-6)
    np.testing.assert_allclose(est.A_inf, db.A_inf, rtol=1e-6, atol=1e-9)


def test_memory_load_in_time_domain_is_cummins(synthetic_db):
    """Integrated in time, mu for nu_j = sin(w t) settles to B_ij sin + w (A_ij - A_inf) cos.

    The radiation load of Cummins' equation is -(A_inf nu_dot + mu), in the frequency domain
    -(A(w) nu_dot + B(w) nu): the sign and the split of A_inf are what this checks.
    """
    from scipy.integrate import solve_ivp

    fm = fit_fluid_memory(synthetic_db, tolerance=1e-6)
    w, j = 2.3, 5
    sol = solve_ivp(lambda t, x: fm.Ar @ x + fm.Br[:, j] * np.sin(w * t), (0.0, 40.0),
                    np.zeros(fm.n_states), t_eval=np.linspace(30.0, 40.0, 400), rtol=1e-10,
                    atol=1e-12, method="DOP853")
    mu = fm.Cr @ sol.y
    K = _synthetic_kernel(np.array([w]))[0]
    want = K.real[:, j, None] * np.sin(w * sol.t) + K.imag[:, j, None] * np.cos(w * sol.t)
    np.testing.assert_allclose(mu, want, atol=1e-6 * np.abs(K).max())
