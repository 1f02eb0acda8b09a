"""Capytaine box database (optional bem extra): conventions against long-wave physics, the
analytic waterplane stiffness, Newman's Haskind relation between radiation damping and
excitation (deep water), mirror symmetry, and the cache."""

from __future__ import annotations

import time

import capytaine  # noqa: F401  (test extra: missing means a failed set-up, not a skip)
import numpy as np
import pytest
import xarray  # noqa: F401  (test extra: missing means a failed set-up, not a skip)

from gnc.hydro.bem_capytaine import BoxSettings, box_database


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    s = BoxSettings(vessel="voyager", L=0.99, B=0.312, mass=13.7, omega=(2.0, 3.5, 5.0),
                    n_headings=7, panel_size=0.04)
    cache = tmp_path_factory.mktemp("hydro_cache")
    return s, cache, box_database(s, cache_dir=cache)


def test_hydrostatics_and_draft(box):
    s, _, db = box
    assert s.draft == pytest.approx(13.7 / (1000 * 0.99 * 0.312))
    assert db.C[2, 2] == pytest.approx(s.rho * s.g * s.L * s.B, rel=1e-6)  # rho g A_wp
    assert db.heading.size == 12 and db.heading[1] == pytest.approx(np.pi / 6)


def test_conventions_long_wave(box):
    """As for CSAD: surge force leads by 90 deg in a following sea, sway force by 90 deg for
    waves travelling to starboard, heave force is negative (z down)."""
    _, _, db = box
    assert np.angle(db.force_rao[0, 0, 0]) == pytest.approx(np.pi / 2, abs=0.05)
    assert np.angle(db.force_rao[0, 3, 1]) == pytest.approx(np.pi / 2, abs=0.05)
    assert db.force_rao[0, 0, 2].real < -0.5 * db.C[2, 2]
    k = np.argmin(np.abs(db.omega - 5.0))
    assert db.drift[k, 0, 0] > 0 > db.drift[k, 6, 0]  # drift along the travel direction
    assert db.drift[k, 3, 1] > 0


def test_mirror_symmetry(box):
    _, _, db = box
    s = np.array([1, -1, 1, -1, 1, -1])
    mirror = (-np.arange(12)) % 12
    np.testing.assert_allclose(db.force_rao[:, mirror] * s, db.force_rao, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(db.drift[:, mirror] * s, db.drift, rtol=1e-12, atol=1e-9)


def test_haskind_heave(box):
    """B33 = w^3 / (4 pi rho g^3) int_0^2pi |X3(beta)|^2 dbeta (Newman 1962, deep water)."""
    _, _, db = box
    integral = np.sum(np.abs(db.force_rao[:, :, 2]) ** 2, axis=1) * (2 * np.pi / db.nh)
    haskind = db.omega**3 / (4 * np.pi * db.rho * db.g**3) * integral
    np.testing.assert_allclose(db.B[:, 2, 2], haskind, rtol=0.03)


def test_cache_hit(box):
    s, cache, db = box
    t0 = time.perf_counter()
    again = box_database(s, cache_dir=cache)
    assert time.perf_counter() - t0 < 5.0
    assert again == db
    assert len(list(cache.glob("voyager-*.nc"))) == 1


def test_parametric_hull(tmp_path):
    """The parametric hull floats at Voyager's draft with its mass (block coefficient), its
    waterplane stiffness is rho g L B p / (p + 1), and Haskind holds for heave."""
    from gnc.hydro.bem_capytaine import parametric_hull_mesh

    s = BoxSettings(vessel="voyager", L=0.99, B=0.312, mass=13.7, T=0.098, shape="parametric",
                    omega=(2.0, 4.0), n_headings=7, panel_size=0.03)
    p = s.exponent
    assert (p / (p + 1)) ** 2 == pytest.approx(13.7 / (1000 * 0.99 * 0.312 * 0.098))
    v, f = parametric_hull_mesh(s.L, s.B, s.T, p, s.panel_size)
    assert v[:, 2].min() == pytest.approx(-0.098) and v[:, 2].max() == 0.0
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n, cy = np.cross(b - a, c - a), (a + b + c)[:, 1] / 3
    off = np.abs(cy) > 1e-3
    assert np.all(np.sign(n[off, 1]) == np.sign(cy[off]))  # normals point out of the hull
    # displaced volume by the divergence theorem (F = (0, 0, z); the waterplane adds 0)
    volume = np.sum(0.5 * n[:, 2] * (a + b + c)[:, 2] / 3)
    assert volume * s.rho == pytest.approx(13.7, rel=0.04)
    db = box_database(s, cache_dir=tmp_path)
    assert db.C[2, 2] == pytest.approx(s.rho * s.g * s.L * s.B * p / (p + 1), rel=0.01)
    integral = np.sum(np.abs(db.force_rao[:, :, 2]) ** 2, axis=1) * (2 * np.pi / db.nh)
    haskind = db.omega**3 / (4 * np.pi * db.rho * db.g**3) * integral
    np.testing.assert_allclose(db.B[:, 2, 2], haskind, rtol=0.04)
    assert "parametric hull" in db.source
    # the infinite-frequency added mass (solved at omega = inf): symmetric, positive definite
    assert np.abs(db.A_inf - db.A_inf.T).max() < 0.01 * np.abs(db.A_inf).max()
    assert np.linalg.eigvalsh(0.5 * (db.A_inf + db.A_inf.T)).min() > 0


def _box_triangles(L, B, zmin, zmax, n=6):
    """Closed box surface as outward-oriented triangles (n x n quads per side)."""
    tris = []
    u = np.linspace(0.0, 1.0, n + 1)
    corner = np.array([-L / 2, -B / 2, zmin])
    size = np.array([L, B, zmax - zmin])
    for axis in range(3):
        a1, a2 = [k for k in range(3) if k != axis]
        for side in (0.0, 1.0):
            for i in range(n):
                for j in range(n):
                    q = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = np.zeros(3)
                        p[axis] = side
                        p[a1], p[a2] = u[i + di], u[j + dj]
                        q.append(corner + p * size)
                    q = np.array(q)
                    nrm = np.cross(q[1] - q[0], q[2] - q[0])
                    if (nrm[axis] > 0) != (side > 0):
                        q = q[::-1]
                    tris += [q[[0, 1, 2]], q[[0, 2, 3]]]
    return np.array(tris)


def _write_stl(path, tris, binary):
    if binary:
        rec = np.zeros(len(tris), dtype=[("normal", "<f4", 3), ("v", "<f4", (3, 3)),
                                         ("attr", "<u2")])
        rec["v"] = tris
        path.write_bytes(b"\0" * 80 + np.uint32(len(tris)).tobytes() + rec.tobytes())
    else:
        lines = ["solid box"]
        for t in tris:
            lines += [" facet normal 0 0 0", "  outer loop"]
            lines += [f"   vertex {x:.17g} {y:.17g} {z:.17g}" for x, y, z in t]
            lines += ["  endloop", " endfacet"]
        path.write_text("\n".join([*lines, "endsolid box"]) + "\n")


def test_stl_hull_clipped_at_the_waterline(tmp_path):
    """A closed box STL with freeboard, clipped at z = 0: the waterplane stiffness is
    rho g L B exactly and the draft is the file's; ASCII and binary read alike."""
    from gnc.errors import ConfigError
    from gnc.hydro.bem_capytaine import read_stl

    L, B, T = 0.6, 0.25, 0.05
    tris = _box_triangles(L, B, -T, 0.04)
    _write_stl(tmp_path / "a.stl", tris, binary=False)
    _write_stl(tmp_path / "b.stl", tris, binary=True)
    va, fa = read_stl(tmp_path / "a.stl")
    vb, fb = read_stl(tmp_path / "b.stl")
    np.testing.assert_allclose(va, vb, atol=1e-7)
    np.testing.assert_array_equal(fa, fb)
    assert fa.shape == (6 * 36 * 2, 4) and va.shape[0] == 6 * 7 * 7 - 12 * 7 + 8
    s = BoxSettings(vessel="stlbox", L=L, B=B, mass=1000 * L * B * T, shape="stl",
                    mesh_file=str(tmp_path / "a.stl"), omega=(3.0, 5.0), n_headings=3,
                    panel_size=0.05)
    assert s.draft == pytest.approx(T)
    db = box_database(s, cache_dir=tmp_path / "cache")
    assert db.C[2, 2] == pytest.approx(1000 * 9.81 * L * B, rel=1e-9)
    assert np.angle(db.force_rao[0, 0, 0]) == pytest.approx(np.pi / 2, abs=0.1)
    (tmp_path / "bad.stl").write_text("solid x\n facet normal 0 0 0\n vertex 1 2\nendsolid\n")
    with pytest.raises(ConfigError, match="not an ASCII STL mesh"):
        read_stl(tmp_path / "bad.stl")
    with pytest.raises(ConfigError, match="mesh file"):
        read_stl(tmp_path / "missing.stl")
