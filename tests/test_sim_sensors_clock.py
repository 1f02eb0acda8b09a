"""The motion-capture plan's bookkeeping against the step-by-step loops it replaced: the
sample clock (`gnc.sim.sensors._Clock.due`: the same count and position for every rate and
time) and the dropout bursts (`Mocap._block`: the same dropped samples, bursts carried over
block boundaries)."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.sim.sensors import Mocap, _Clock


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


def _bursts(start: np.ndarray, length: np.ndarray, left: int) -> tuple[list[bool], int]:
    """The reference: the sample-by-sample burst machine (a start inside a burst ignored)."""
    dropped = []
    for i in range(start.size):
        if left == 0 and start[i]:
            left = int(length[i])
        dropped.append(left > 0)
        left = max(left - 1, 0)
    return dropped, left


@pytest.mark.parametrize(("rate", "mean_s"), [(0.01, 0.2), (0.2, 0.5), (0.05, 4.0), (0.6, 9.0)])
def test_dropout_bursts_match_the_sequential_machine(rate: float, mean_s: float) -> None:
    m = Mocap([0.001, 0.001, 0.003], rng=np.random.default_rng(11), rate_hz=100.0,
              dropout_rate=rate, dropout_mean_s=mean_s)  # fmt: skip
    ref_rng = np.random.default_rng(11)
    left, n_carried = 0, 0
    for _ in range(40):
        m._block()
        start = ref_rng.random(m.BLOCK) < rate
        length = ref_rng.geometric(1.0 / m._n_drop_mean, m.BLOCK)
        ref_rng.standard_normal((m.BLOCK, 3))  # the block's noise, drawn after the bursts
        n_carried += left > 0
        want, left = _bursts(start, length, left)
        assert m._dropped.tolist() == want
        assert m._drop_left == left
    assert n_carried > 0 or mean_s < 1.0  # long bursts do cross block boundaries
