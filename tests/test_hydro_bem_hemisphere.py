"""A floating hemisphere through the Capytaine pipeline (gnc.hydro.bem_capytaine, STL hull)
against closed-form and published results.

- Heave at infinite frequency: with ``phi = 0`` on the free surface the flow is the odd
  extension of the hemisphere's, i.e. half of a whole sphere moving in unbounded fluid, so
  ``A33(inf) = 0.5 rho (2/3) pi a^3`` exactly.
- Waterplane stiffness ``C33 = rho g pi a^2`` of the (polygonal) waterline.
- Surge added mass and damping against Hulme (1982), "The wave forces acting on a floating
  hemisphere undergoing forced periodic oscillations", J. Fluid Mech. 121, 443-463, Table 2:
  ``A11 / (rho (2/3) pi a^3)`` and ``B11 / (rho (2/3) pi a^3 omega)`` at ``K = omega^2 a / g``
  (K = 0.5: 0.6439, 0.0987; K = 1.0: 0.5740, 0.3535; K -> inf: A 0.2732).

Slow (one Capytaine solve of ~1200 panels, 35-55 s). Measured: A33(inf) 0.508, C33 0.997 of
the closed forms; A11 0.661, 0.586 (Hulme 0.6439, 0.5740), B11 0.102, 0.363 (0.0987, 0.3535),
A11(inf) 0.282 (0.2732).
"""

from __future__ import annotations

import capytaine  # noqa: F401  (test extra: missing means a failed set-up, not a skip)
import numpy as np
import pytest
from test_hydro_database_bem import _write_stl

from gnc.hydro.bem_capytaine import BoxSettings, box_database

RHO, G, RADIUS = 1000.0, 9.81, 0.25
HULME_SURGE = {0.5: (0.6439, 0.0987), 1.0: (0.5740, 0.3535)}  # K: (A, B) non-dimensional
HULME_SURGE_A_INF = 0.2732


def _hemisphere_stl(path, a: float, n_theta: int = 12, n_phi: int = 48) -> None:
    """ASCII STL of the wetted hemisphere ``x^2 + y^2 + z^2 = a^2, z <= 0`` (z up), outward
    faces, with 1 cm of freeboard (a vertical band the reader clips at the waterline)."""
    th = np.linspace(np.pi / 2, np.pi, n_theta + 1)
    ph = np.linspace(0.0, 2 * np.pi, n_phi + 1)

    def pt(t: float, p: float) -> np.ndarray:
        return a * np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])

    tris = []
    for i in range(n_theta):
        for k in range(n_phi):
            q = [pt(th[i], ph[k]), pt(th[i + 1], ph[k]), pt(th[i + 1], ph[k + 1]),
                 pt(th[i], ph[k + 1])]  # fmt: skip
            tris += [np.array([q[0], q[1], q[2]]), np.array([q[0], q[2], q[3]])]
    for k in range(n_phi):  # freeboard band
        lo0, lo1 = pt(np.pi / 2, ph[k]), pt(np.pi / 2, ph[k + 1])
        up = np.array([0.0, 0.0, 0.01])
        hi0, hi1 = lo0 + up, lo1 + up
        tris += [np.array([lo0, hi1, hi0]), np.array([lo0, lo1, hi1])]
    out = []
    for t in tris:  # outward: the normal points away from the axis
        n = np.cross(t[1] - t[0], t[2] - t[0])
        out.append(t if np.dot(n, t.mean(axis=0)) >= 0.0 else t[[0, 2, 1]])
    _write_stl(path, out, binary=False)


@pytest.mark.slow
def test_hemisphere_against_closed_form_and_hulme(tmp_path):
    path = tmp_path / "hemisphere.stl"
    _hemisphere_stl(path, RADIUS)
    V = 2.0 / 3.0 * np.pi * RADIUS**3
    omega = tuple(float(np.sqrt(K * G / RADIUS)) for K in HULME_SURGE)
    s = BoxSettings(vessel="hemisphere", L=2 * RADIUS, B=2 * RADIUS, mass=RHO * V, shape="stl",
                    mesh_file=str(path), omega=omega, n_headings=2, panel_size=0.05, rho=RHO,
                    g=G)  # fmt: skip
    db = box_database(s, cache_dir=tmp_path / "cache")
    norm = RHO * V
    # closed forms: the heave added mass at infinite frequency, the waterplane stiffness
    assert db.A_inf[2, 2] / norm == pytest.approx(0.5, rel=0.03)
    assert db.C[2, 2] == pytest.approx(RHO * G * np.pi * RADIUS**2, rel=0.01)
    # Hulme (1982), surge, at the two frequencies and at infinite frequency
    for k, (K, (a_ref, b_ref)) in enumerate(HULME_SURGE.items()):
        assert db.A[k, 0, 0] / norm == pytest.approx(a_ref, rel=0.04), K
        assert db.B[k, 0, 0] / (norm * db.omega[k]) == pytest.approx(b_ref, rel=0.06), K
    assert db.A_inf[0, 0] / norm == pytest.approx(HULME_SURGE_A_INF, rel=0.04)
    # axisymmetric body: sway equals surge
    np.testing.assert_allclose(db.A[:, 1, 1], db.A[:, 0, 0], rtol=0.02)
