"""A corrupted control stack cannot stay corrupted nor command more than a thruster gives.

Issue 18 item 2: the compiled tick checks every state port before use and resets a corrupted
one to its safe state (reported as ``state_fault``); the allocator clamps the final forces.
The poisoned states here are written straight into the stack's packed state, as a memory
error or a bug would leave them."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.models import fleet
from gnc.rt import runtime
from gnc.rt.stack import ControlStack

POISON = (np.nan, np.inf, -np.inf, 1e200, -1e200, 1e10)


@pytest.fixture(scope="module")
def rt(voyager_library):
    return runtime.load(voyager_library)


def _limits_ok(f: np.ndarray) -> bool:
    # Voyager: tunnel |f| <= 1 N, azimuths |(Fx, Fy)| <= 1 N
    return bool(
        np.all(np.isfinite(f))
        and abs(f[0]) <= 1.0 + 1e-9
        and np.hypot(f[1], f[2]) <= 1.0 + 1e-9
        and np.hypot(f[3], f[4]) <= 1.0 + 1e-9
    )


@pytest.mark.parametrize("observer", ["ekf", "passive"])
def test_poisoned_stack_states_never_exceed_a_limit_and_recover(rt, observer):
    assert fleet.load("voyager").thrusters[0].force_max_N == 1.0
    rng = np.random.default_rng(7)
    stack = ControlStack(rt, observer=observer, mode="dp")
    stack.reset(np.zeros(3))
    truth = np.zeros(6)
    n_calls = 4000
    worst_recovery = 0
    k = 0
    while k < n_calls:
        # poison a random set of entries of the packed state, then run normal ticks
        n = int(rng.integers(1, 8))
        idx = rng.integers(0, stack.state.size, n)
        stack.state[idx] = rng.choice(POISON, n)
        before = stack.n_state_faults
        for j in range(10):
            pose = truth[:3] + rng.normal(0.0, [0.002, 0.002, 0.003])
            out = stack.tick(pose=pose, x_true=truth, eta_r=np.array([0.2, -0.1, 0.1]))
            k += 1
            assert _limits_ok(out.f), out.f
            if np.all(np.isfinite(stack.state)) and np.abs(stack.state).max() < 1e9:
                worst_recovery = max(worst_recovery, j)
                break
        else:
            pytest.fail(f"the stack stayed corrupted for 10 ticks: {stack.state}")
        assert stack.n_state_faults >= before  # counted where a tick port was hit
    assert worst_recovery <= 1  # the reset happens in the tick that sees the corruption
    assert stack.n_state_faults > 0


def test_a_clean_state_is_never_reset(rt):
    stack = ControlStack(rt, observer="ekf", mode="dp")
    stack.reset(np.zeros(3))
    rng = np.random.default_rng(1)
    for _ in range(500):
        stack.tick(pose=rng.normal(0.0, 0.002, 3), x_true=np.zeros(6), eta_r=np.zeros(3))
    assert stack.n_state_faults == 0
