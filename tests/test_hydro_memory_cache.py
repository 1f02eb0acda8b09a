"""The fluid-memory fit cached by content hash (gnc.hydro.memory_cache).

Oracle: a fresh `fit_fluid_memory` of the same database and settings; the cached result must
equal it field by field, and a changed setting or database must miss the cache.
"""

from __future__ import annotations

import numpy as np
import pytest

from gnc.hydro.database import HydroDatabase
from gnc.hydro.fluid_memory import fit_fluid_memory
from gnc.hydro.memory_cache import cached_fluid_memory, memory_cache_file


@pytest.fixture
def db() -> HydroDatabase:
    w = np.linspace(0.1, 15.0, 40)
    s = 1j * w
    K = 120.0 * s / (s**2 + 0.84 * s + 1.44) + 60.0 * s / (s**2 + 4.8 * s + 16.0)
    A = np.zeros((w.size, 6, 6))
    B = np.zeros((w.size, 6, 6))
    scale = np.array([1.0, 8.0, 20.0, 0.05, 10.0, 3.0])
    for i in range(6):
        A[:, i, i] = scale[i] * (37.5 + K.imag / w)
        B[:, i, i] = scale[i] * K.real
    z = np.zeros((w.size, 2, 6))
    return HydroDatabase(vessel="synthetic", source="two modes per DOF", omega=w,
                         heading=np.array([0.0, np.pi]), A=A, B=B, A_inf=A[-1], C=np.zeros((6, 6)),
                         force_rao=z, motion_rao=z, drift=z)  # fmt: skip


def test_cached_fit_equals_a_fresh_fit(db, tmp_path, monkeypatch):
    monkeypatch.setenv("GNC_CACHE_DIR", str(tmp_path))
    settings = {"a_inf": "estimate", "tolerance": 1e-4}
    path = memory_cache_file(db, **settings)
    assert not path.exists()
    first = cached_fluid_memory(db, **settings)
    assert path.is_file() and path.parent.parent == tmp_path
    again = cached_fluid_memory(db, **settings)  # read back from the file
    fresh = fit_fluid_memory(db, **settings)
    for fm in (first, again):
        for name in ("Ar", "Br", "Cr", "A_inf", "omega"):
            np.testing.assert_allclose(getattr(fm, name), getattr(fresh, name), rtol=1e-12,
                                       atol=1e-12 * np.abs(getattr(fresh, name)).max())
        assert fm.pairs == fresh.pairs and fm.a_inf_source == "estimated"
        assert fm.errors.keys() == fresh.errors.keys()
        np.testing.assert_allclose(list(fm.errors.values()), list(fresh.errors.values()),
                                   rtol=1e-9, atol=1e-12)  # fmt: skip
        assert fm.passivity.violations == fresh.passivity.violations
        assert fm.passivity.min_eig_fit == pytest.approx(fresh.passivity.min_eig_fit, abs=1e-12)
        np.testing.assert_allclose(np.sort_complex(fm.poles), np.sort_complex(fresh.poles),
                                   rtol=1e-9)  # fmt: skip
    assert again.errors == first.errors and again.passivity == first.passivity  # exact round trip
    # the file is what was served: removing it makes the next call fit again
    path.unlink()
    cached_fluid_memory(db, **settings)
    assert path.is_file()


def test_cache_key_covers_settings_and_data(db, tmp_path, monkeypatch):
    monkeypatch.setenv("GNC_CACHE_DIR", str(tmp_path))
    base = memory_cache_file(db, a_inf="estimate")
    assert memory_cache_file(db, a_inf="estimate") == base
    assert memory_cache_file(db, a_inf="database") != base
    assert memory_cache_file(db, a_inf="estimate", couplings="free") != base
    B = np.array(db.B)
    B[3, 2, 2] *= 1.0 + 1e-12
    other = HydroDatabase(vessel=db.vessel, source=db.source, omega=db.omega, heading=db.heading,
                          A=db.A, B=B, A_inf=db.A_inf, C=db.C, force_rao=db.force_rao,
                          motion_rao=db.motion_rao, drift=db.drift)  # fmt: skip
    assert memory_cache_file(other, a_inf="estimate") != base
