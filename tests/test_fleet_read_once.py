"""A vessel file is parsed once per change (`gnc.models.fleet.load_file`'s cache)."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from gnc.models import fleet


def test_unchanged_file_is_not_parsed_again(tmp_path, monkeypatch) -> None:
    path = tmp_path / "v.toml"
    shutil.copy(fleet._fleet_dir() / "voyager.toml", path)
    parsed = []
    real = fleet._parse_file
    monkeypatch.setattr(fleet, "_parse_file", lambda p: parsed.append(p) or real(p))
    a = fleet.load(path)
    assert fleet.load(path) is a and len(parsed) == 1
    with pytest.raises(ValueError):  # shared, so immutable
        a.thrusters[0].position[0] = 1.0
    # a changed file is read again (new size and modification time)
    text = path.read_text().replace("13.7", "14.5", 1)
    path.write_text(text)
    os.utime(path, ns=(1, 1))
    b = fleet.load(path)
    assert len(parsed) == 2 and b is not a and b.m != a.m
    # another actuator hook reads it again too
    monkeypatch.setattr(fleet, "actuator_hook", lambda v, t, table: {})
    fleet.load(path)
    assert len(parsed) == 3


def test_fleet_vessel_equals_a_fresh_parse() -> None:
    a = fleet.load("voyager")
    b = fleet._parse_file(fleet._fleet_dir() / "voyager.toml")
    assert a is not b
    assert a.m == b.m and np.array_equal(a.thrusters[1].position, b.thrusters[1].position)
