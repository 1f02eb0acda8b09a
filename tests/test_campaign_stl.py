"""STL requirements (gnc.campaign.stl): rtamt's robustness against values computed by hand
(minima and maxima of the quantitative semantics, in NumPy) on short synthetic signals, and the
signals derived from a log."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.campaign.stl import Requirement, robustness, signals
from gnc.errors import ArgumentError

T = np.round(np.arange(0.0, 5.0 + 1e-9, 0.1), 10)  # 51 samples, dt = 0.1 s


def test_always_is_the_minimum_margin() -> None:
    e = 0.1 + 0.2 * np.sin(T) ** 2
    r = Requirement("near", "always(pos_err < 0.25)")
    assert robustness(r, {"pos_err": e}, T) == pytest.approx(np.min(0.25 - e), abs=1e-12)


def test_eventually_is_the_maximum_margin() -> None:
    x = np.cos(T)
    r = Requirement("ev", "eventually(x > 0.5)")
    assert robustness(r, {"x": x}, T) == pytest.approx(np.max(x - 0.5), abs=1e-12)


def test_implication_guarded_by_leg_time() -> None:
    e = np.linspace(1.0, 0.0, T.size)
    lt = T.copy()
    r = Requirement("held", "always((leg_time >= 2) implies (pos_err < 0.25))")
    # a implies b = not a or b: max(-(lt - 2), 0.25 - e) at each sample; always: the minimum
    by_hand = np.min(np.maximum(2.0 - lt, 0.25 - e))
    assert by_hand < 0  # the trace violates it
    got = robustness(r, {"pos_err": e, "leg_time": lt}, T)
    assert got == pytest.approx(by_hand, abs=1e-12)


@pytest.mark.parametrize(("start", "stop"), [(10, 35), (10, 25)])
def test_saturation_window_by_hand(start: int, stop: int) -> None:
    sat = np.zeros(T.size)
    sat[start:stop] = 1.0  # saturated from 1.0 s for 2.5 s (violates) or 1.5 s (holds)
    r = Requirement("sat2", "always(once[0:2](sat < 0.99))")
    margin = 0.99 - sat
    w = 20  # 2 s at 0.1 s: samples t-2 .. t
    by_hand = min(np.max(margin[max(0, i - w) : i + 1]) for i in range(T.size))
    got = robustness(r, {"sat": sat}, T)
    assert got == pytest.approx(by_hand, abs=1e-12)
    assert (got < 0) == (stop - start > w)


def test_decimation_keeps_every_kth_sample() -> None:
    e = np.zeros(T.size)
    e[4], e[7] = 0.5, 1.0  # the peak on an odd sample: not monitored at 5 Hz
    r = Requirement("near", "always(pos_err < 1.5)")
    got = robustness(r, {"pos_err": e}, T, rate_hz=5.0)  # every 2nd sample
    assert got == pytest.approx(np.min(1.5 - e[::2]), abs=1e-12)
    assert got != pytest.approx(np.min(1.5 - e), abs=1e-9)


def test_unknown_signal_and_bad_syntax_are_one_line_errors() -> None:
    with pytest.raises(ArgumentError, match=r"unknown signal 'pos_error'.*pos_err \[m"):
        Requirement("bad", "always(pos_error < 0.25)")
    with pytest.raises(ArgumentError, match="does not parse"):
        Requirement("bad", "always((pos_err < 0.25)")
    with pytest.raises(ArgumentError, match="identifier"):
        Requirement("not a name", "always(pos_err < 0.25)")


def test_signals_from_a_log() -> None:
    t = np.arange(6) * 0.5
    x = np.zeros((6, 6))
    x[:, 0] = [0.0, 1.0, 2.0, 14.0, 15.5, 0.0]
    x[:, 1] = [0.0, 0.0, 3.0, 0.0, 0.0, -2.9]
    goal = np.array([[0.0, 0.0, 0.0]] * 3 + [[np.nan] * 3] * 3)
    log = {"t": t, "x": x, "goal": goal, "leg": np.array([0, 0, 1, 1, 1, 2.0])}
    meta = {"scenario": {"basin": {"x_min": -16.0, "x_max": 16.0, "y_min": -3.2, "y_max": 3.2}}}
    s = signals(log, meta, ("pos_err", "leg_time", "wall_dist"))
    np.testing.assert_allclose(s["pos_err"], [0.0, 1.0, np.hypot(2, 3), 0.0, 0.0, 0.0])
    np.testing.assert_allclose(s["leg_time"], [0.0, 0.5, 0.0, 0.5, 1.0, 0.0])
    np.testing.assert_allclose(s["wall_dist"], [3.2, 3.2, 0.2, 2.0, 0.5, 0.3], atol=1e-12)
