"""HydroDatabase: validation with one-line errors, netCDF round trip in Capytaine's layout."""

from __future__ import annotations

import h5netcdf  # noqa: F401  (test extra: missing means a failed set-up, not a skip)
import numpy as np
import pytest
import xarray  # noqa: F401  (test extra: missing means a failed set-up, not a skip)

from gnc.errors import ArgumentError, ConfigError, DimensionError
from gnc.hydro.database import DOF_NAMES, HydroDatabase


def synthetic(nw: int = 12, nh: int = 5, seed: int = 0, **over: object) -> HydroDatabase:
    rng = np.random.default_rng(seed)
    omega = np.linspace(0.5, 12.0, nw)
    heading = np.linspace(0.0, np.pi, nh)
    A = rng.normal(size=(nw, 6, 6))
    kw: dict[str, object] = dict(
        vessel="box",
        source="synthetic, seed 0",
        omega=omega,
        heading=heading,
        A=A,
        B=rng.normal(size=(nw, 6, 6)),
        A_inf=rng.normal(size=(6, 6)),
        C=rng.normal(size=(6, 6)),
        force_rao=rng.normal(size=(nw, nh, 6)) + 1j * rng.normal(size=(nw, nh, 6)),
        motion_rao=rng.normal(size=(nw, nh, 6)) + 1j * rng.normal(size=(nw, nh, 6)),
        drift=rng.normal(size=(nw, nh, 6)),
        rho=1000.0,
        g=9.81,
        L=2.5,
    )
    kw.update(over)
    return HydroDatabase(**kw)  # type: ignore[arg-type]


def test_round_trip_exact(tmp_path):
    db = synthetic()
    path = db.save(tmp_path / "box.nc")
    back = HydroDatabase.load(path)
    assert back == db
    assert back is not db
    # a different database is not equal (the comparison can fail)
    assert synthetic(seed=1) != db


def test_loading_condition_round_trip(tmp_path):
    """M_RB (Capytaine's inertia_matrix) and D_visc are optional and survive the file."""
    rng = np.random.default_rng(5)
    M, D = rng.normal(size=(6, 6)), rng.normal(size=(6, 6))
    db = synthetic(M_RB=M, D_visc=D)
    back = HydroDatabase.load(db.save(tmp_path / "loaded.nc"))
    assert back == db
    np.testing.assert_array_equal(back.M_RB, M)
    np.testing.assert_array_equal(back.D_visc, D)
    assert HydroDatabase.load(synthetic().save(tmp_path / "bare.nc")).M_RB is None
    assert synthetic(M_RB=M) != db  # D_visc missing on one side


def test_layout_is_capytaine_like(tmp_path):
    import xarray as xr
    db = synthetic()
    path = db.save(tmp_path / "box.nc")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds["added_mass"].dims == ("omega", "radiating_dof", "influenced_dof")
        assert ds["excitation_force"].dims[-1] == "complex"
        assert tuple(ds["radiating_dof"].values) == DOF_NAMES
        # added_mass[w, radiating j, influenced i] = A[w, i, j]
        i, j = 0, 4
        assert ds["added_mass"].sel(radiating_dof=DOF_NAMES[j], influenced_dof=DOF_NAMES[i])[
            3
        ].item() == db.A[3, i, j]
        im = ds["excitation_force"].sel(complex="im")
        assert im[2, 1, 5].item() == db.force_rao[2, 1, 5].imag


def test_file_size_for_a_csad_size_grid(tmp_path):
    """A grid like CSAD's (about 100 frequencies x 36 headings) stays well below 1 MB."""
    db = synthetic(nw=100, nh=36)
    size = db.save(tmp_path / "big.nc").stat().st_size
    assert size < 1_000_000


def test_arrays_are_read_only():
    db = synthetic()
    with pytest.raises(ValueError):
        db.A[0, 0, 0] = 1.0


@pytest.mark.parametrize(
    ("over", "err", "match"),
    [
        ({"A": np.zeros((3, 6, 6))}, DimensionError, r"A must be \(12, 6, 6\), got \(3, 6, 6\)"),
        ({"force_rao": np.zeros((12, 4, 6))}, DimensionError, "force_rao must be"),
        ({"omega": np.linspace(2.0, 1.0, 12)}, ArgumentError, "strictly ascending"),
        ({"C": np.full((6, 6), np.nan)}, ArgumentError, "C must be finite"),
        ({"rho": -1.0}, ArgumentError, "rho must be a positive number"),
        ({"vessel": ""}, ArgumentError, "vessel must be"),
    ],
)
def test_validation_messages(over, err, match):
    with pytest.raises(err, match=match):
        synthetic(**over)


def test_nonfinite_complex_names_index():
    bad = np.zeros((12, 5, 6), complex)
    bad[1, 2, 3] = complex(0.0, np.inf)
    msg = r"force_rao must be finite, got .* at index \(1, 2, 3\)"
    with pytest.raises(ArgumentError, match=msg):
        synthetic(force_rao=bad)


def test_load_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        HydroDatabase.load(tmp_path / "none.nc")
    junk = tmp_path / "junk.nc"
    junk.write_text("not netcdf")
    with pytest.raises(ConfigError, match="not a readable netCDF file"):
        HydroDatabase.load(junk)
