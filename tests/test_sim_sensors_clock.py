"""The sample clock of the simulated sensors (`gnc.sim.sensors._Clock.due`) against the
step-by-step walk it replaced: the same count and position for every rate and time."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.sim.sensors import _Clock


def _walk(clock: _Clock, t: float) -> int:
    """The reference: take instants one by one while ``k period <= t + 1e-9 period``."""
    n = 0
    while clock.k * clock.period <= t + 1e-9 * clock.period:
        clock.k += 1
        n += 1
    return n


@pytest.mark.parametrize("rate_hz", [50.0, 100.0, 120.0, 30.0, 7.0, 1000.0 / 3.0])
def test_due_counts_the_instants_the_walk_counts(rate_hz: float) -> None:
    rng = np.random.default_rng(int(rate_hz * 3))
    fast, ref = _Clock(rate_hz), _Clock(rate_hz)
    period = 1.0 / rate_hz
    t = 0.0
    steps = [0.0, 0.01, 0.02, 0.005, period, 2.0 * period, -0.01]
    for i in range(4000):
        # plant-step grids (exact multiples of 10 ms, where rounding decides) and jitter
        t = i * 0.01 if i % 7 == 0 else t + (steps[i % len(steps)] or rng.uniform(0, 0.1))
        assert fast.due(t) == _walk(ref, t), (rate_hz, i, t)
        assert fast.k == ref.k
    for horizon in (0.0, 1e-12, 132.9, 400.0):  # a whole run's plan at once
        a, b = _Clock(rate_hz), _Clock(rate_hz)
        assert a.due(horizon) == _walk(b, horizon)
