"""CSAD reader: values against MCSimPython's own objects on the same files, and the conventions
(frame, heading, phase) against physics: long-wave limits and the motion-RAO equation."""

from __future__ import annotations

import json

import MCSimPython  # noqa: F401  (test extra: missing means a failed set-up, not a skip)
import numpy as np
import pytest

from gnc.errors import ArgumentError, ConfigError
from gnc.hydro.csad import csad_files, load_csad, read_vessel_json

DEG = np.pi / 180.0


@pytest.fixture(scope="module")
def db():
    return load_csad()


@pytest.fixture(scope="module")
def raw():
    return load_csad(symmetrise_yaw_drift=False)


def test_matrices_equal_mcsimpython_vessel(raw):
    from MCSimPython.simulator.csad import CSAD_DP_6DOF

    vessel = CSAD_DP_6DOF(0.01)
    # MCSimPython's 6 DOF CSAD takes A and B at frequency index 41 and C at index 0
    np.testing.assert_array_equal(vessel._Ma, raw.A[41])
    np.testing.assert_array_equal(vessel._Dp, raw.B[41])
    np.testing.assert_array_equal(vessel._G, raw.C)


def test_force_rao_and_drift_equal_mcsimpython_waveload(raw):
    from MCSimPython.waves.wave_loads import WaveLoad

    vessel_json, _ = csad_files()
    w = raw.omega.copy()  # components on the grid: interpolation returns the nodes
    n = w.size
    wl = WaveLoad(np.full(n, 0.01), w, np.zeros(n), np.zeros(n), str(vessel_json),
                  qtf_interp_angles=False)
    # stored amplitude and phase (its load evaluation flips the phase: see test_hydro_loads)
    X = wl._forceRAOamp * np.exp(1j * wl._forceRAOphase)  # (dof, w, heading)
    np.testing.assert_allclose(np.moveaxis(X, 0, -1), raw.force_rao, rtol=1e-12, atol=1e-12)
    Q = wl._Q  # (dof, heading, i, j), Newman 0.5 (D_i + D_j)
    diag = np.diagonal(Q, axis1=2, axis2=3).transpose(2, 1, 0)  # (w, heading, dof)
    np.testing.assert_allclose(diag, raw.drift, rtol=1e-12, atol=1e-12)
    assert np.abs(raw.drift[..., 5]).max() > 100.0  # the yaw slot is populated


def test_loading_condition_from_main_particulars(db):
    """M_RB against the file's own main particulars: diag(m, m, m, m k44^2, m k55^2, m k66^2);
    D_visc is the viscous damping MCSimPython's seakeeping model integrates."""
    from MCSimPython.simulator.csad import CSAD_DP_Seakeeping

    main = json.loads(csad_files()[0].read_text())["main"]
    m = main["m"]
    want = np.diag([m, m, m, m * main["k44"] ** 2, m * main["k55"] ** 2, m * main["k66"] ** 2])
    np.testing.assert_allclose(db.M_RB, want, rtol=1e-6)
    assert db.M_RB[0, 0] == pytest.approx(127.5, abs=0.1)  # the 127.5 kg loading condition
    np.testing.assert_array_equal(db.D_visc, CSAD_DP_Seakeeping(0.01).D)


def test_grids_and_scalars(db):
    assert db.nw == 47 and db.nh == 36
    np.testing.assert_allclose(db.heading, np.arange(36) * 10 * DEG, atol=1e-6)
    assert (db.rho, db.g) == (1025.0, 9.81)
    assert db.L == pytest.approx(2.578, abs=1e-6)
    assert "MA of vesselABC_json.json" in db.source
    hi = load_csad(a_inf="highest")
    np.testing.assert_array_equal(hi.A_inf, hi.A[-1])


def test_frame_is_frd_z_down(db):
    """Heave: force -> -C33 and motion -> -1 per metre of elevation at low frequency."""
    for h in (0, 9, 18):
        assert db.force_rao[0, h, 2] == pytest.approx(-db.C[2, 2], rel=1e-2)
        assert db.motion_rao[0, h, 2] == pytest.approx(-1.0, abs=2e-3)


def test_heading_and_phase_from_long_wave_limits(db):
    """Long waves, lead convention: a wave travelling along +d accelerates the fluid along +d
    a quarter period before the crest passes, F_d ~ +i; displacement along +d ~ -i."""
    k0 = db.omega[0] ** 2 / db.g
    following, beam_from_port = 0, 9  # 0 deg, 90 deg: travelling to +x, to +y (starboard)
    assert np.angle(db.force_rao[0, following, 0]) == pytest.approx(np.pi / 2, abs=1e-3)
    assert np.angle(db.motion_rao[0, following, 0]) == pytest.approx(-np.pi / 2, abs=1e-3)
    assert np.angle(db.force_rao[0, beam_from_port, 1]) == pytest.approx(np.pi / 2, abs=1e-3)
    assert np.angle(db.motion_rao[0, beam_from_port, 1]) == pytest.approx(-np.pi / 2, abs=1e-3)
    # slopes: pitch (bow up +) = d zeta/dx -> -i k; roll (starboard down +) = -d zeta/dy -> +i k
    assert db.motion_rao[0, following, 4] == pytest.approx(-1j * k0, rel=2e-2)
    assert db.motion_rao[0, beam_from_port, 3] == pytest.approx(1j * k0, rel=2e-2)


def test_motion_rao_solves_the_equation_of_motion(db):
    """xi = (C - w^2 (M_RB + A) + i w B)^-1 X with the file's own matrices: only a phase lead
    (and positive damping) satisfies it; the conjugate (MCSimPython's reading) does not."""
    vessel_json, _ = csad_files()
    M_RB = np.asarray(json.loads(vessel_json.read_text())["MRB"])
    errs, errs_conj = [], []
    for k in range(5, 40, 4):
        w = db.omega[k]
        H = db.C - w**2 * (M_RB + db.A[k]) + 1j * w * db.B[k]
        for h in (0, 6, 18, 27):
            X, xi = db.force_rao[k, h], db.motion_rao[k, h]
            # heave and pitch (roll near its resonance carries VERES' viscous roll damping)
            dofs = [2, 4]
            pred = np.linalg.solve(H, X)[dofs]
            pred_conj = np.conj(np.linalg.solve(H, np.conj(X)))[dofs]
            scale = np.abs(xi[dofs]).max()
            errs.append(np.abs(pred - xi[dofs]).max() / scale)
            errs_conj.append(np.abs(pred_conj - xi[dofs]).max() / scale)
    assert max(errs) < 1e-4
    assert max(errs_conj) > 1e-2


def test_port_starboard_symmetry(db, raw):
    """Force RAOs mirror as a symmetric hull's: X_i(-beta) = s_i X_i(beta); the file's yaw drift
    does not (its 190-350 deg half is an unsigned copy); the reader's default fixes it."""
    s = np.array([1, -1, 1, -1, 1, -1])
    mirror = (-np.arange(36)) % 36
    X = db.force_rao
    big = np.abs(X) > 1e-3 * np.abs(X).max(axis=(0, 1))
    np.testing.assert_allclose((X[:, mirror] * s)[big], X[big], rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose(raw.drift[:, mirror, 1], -raw.drift[:, :, 1], atol=1e-3)
    np.testing.assert_allclose(raw.drift[:, mirror, 5], raw.drift[:, :, 5], atol=1e-3)
    np.testing.assert_allclose(db.drift[:, mirror, 5], -db.drift[:, :, 5], atol=1e-3)
    np.testing.assert_array_equal(db.drift[:, 1:18, 5], raw.drift[:, 1:18, 5])
    # mean drift in the direction of travel: surge + in following, - in head, sway + at 90 deg
    k = np.argmin(np.abs(db.omega - 6.0))
    assert db.drift[k, 0, 0] > 0 > db.drift[k, 18, 0]
    assert db.drift[k, 9, 1] > 0


def test_reader_errors(tmp_path):
    vessel_json, _ = csad_files()
    with pytest.raises(ConfigError, match="does not exist"):
        read_vessel_json(tmp_path / "none.json", a_inf="highest")
    bad = tmp_path / "bad.json"
    data = json.loads(vessel_json.read_text())
    del data["driftfrc"]
    bad.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="missing key 'driftfrc.amp'"):
        read_vessel_json(bad, a_inf="highest")
    with pytest.raises(ConfigError, match="needs abc_path"):
        read_vessel_json(vessel_json)
    with pytest.raises(ArgumentError, match="a_inf must be one of"):
        read_vessel_json(vessel_json, a_inf="wamit")  # type: ignore[arg-type]
