"""Compiled functions and threads (issue 18 item 7): shared safely, or refused clearly.

Oracle: serial calls of the same compiled function on the main thread. Before the fix, every
thread wrote the same input buffers and work vector, so concurrent calls returned each other's
states (or crashed the process).
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from gnc.codegen import Bundle, build
from gnc.errors import ConcurrencyError
from gnc.models import VesselModel, fleet, rk4
from gnc.rt import runtime

N_THREADS = 6
N_INPUTS = 150
ROUNDS = 4


@pytest.fixture(scope="module")
def lib_path():
    p = fleet.load("voyager")
    return build(Bundle("voyager_threads", [rk4(VesselModel(p, dof=6), 0.01)], params=p)).path


@pytest.fixture(scope="module")
def cases(lib_path):
    rng = np.random.default_rng(18)
    xs = rng.normal(size=(N_INPUTS, 12)) * 0.5
    taus = rng.normal(size=(N_INPUTS, 6))
    f = runtime.load(lib_path).voyager_rk4_step
    expected = np.array(
        [f(x=x, tau=t, nu_c=np.zeros(3))["x_next"].copy() for x, t in zip(xs, taus, strict=True)]
    )
    return xs, taus, expected


def _hammer(target, n: int = N_THREADS) -> list[BaseException]:
    errors: list[BaseException] = []
    barrier = threading.Barrier(n)

    def run() -> None:
        try:
            barrier.wait()
            target()
        except BaseException as exc:  # collected and re-raised by the test
            errors.append(exc)

    threads = [threading.Thread(target=run) for _ in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60.0)
    assert not any(t.is_alive() for t in threads), "a thread hung"
    return errors


def test_threads_calling_one_function_match_serial_calls(lib_path, cases) -> None:
    xs, taus, expected = cases
    f = runtime.load(lib_path).voyager_rk4_step  # threads="shared" by default
    bad = []

    def work() -> None:
        order = np.random.default_rng(threading.get_ident() % 2**32).permutation(N_INPUTS)
        nu_c = np.zeros(3)
        for _ in range(ROUNDS):
            for i in order:
                y = f(x=xs[i], tau=taus[i], nu_c=nu_c)["x_next"].copy()
                if not np.array_equal(y, expected[i]):
                    bad.append(i)
                y = f.call(xs[i], taus[i], nu_c)["x_next"].copy()
                if not np.array_equal(y, expected[i]):
                    bad.append(i)

    errors = _hammer(work)
    assert not errors, errors[0]
    assert not bad, f"{len(bad)} of {N_THREADS * ROUNDS * N_INPUTS * 2} calls differ"
    # the loading thread's buffers were never touched by the others
    assert np.array_equal(f(x=xs[0], tau=taus[0], nu_c=np.zeros(3))["x_next"], expected[0])


def test_in_place_evaluate_is_locked(lib_path, cases) -> None:
    xs, taus, expected = cases
    f = runtime.load(lib_path).voyager_rk4_step
    f.inputs["x"][...] = xs[3]
    f.inputs["tau"][...] = taus[3]
    f.inputs["nu_c"][...] = 0.0
    bad = []

    def work() -> None:
        for _ in range(400):
            y = f.evaluate()["x_next"].copy()  # equal inputs: every thread writes equal outputs
            if not np.array_equal(y, expected[3]):
                bad.append(1)

    errors = _hammer(work)
    assert not errors and not bad


def test_exclusive_policy_refuses_other_threads(lib_path, cases) -> None:
    xs, taus, expected = cases
    rt = runtime.load(lib_path, threads="exclusive")
    f = rt.voyager_rk4_step
    assert f.threads == "exclusive"
    seen: list[BaseException] = []

    def other() -> None:
        for call in (
            lambda: f(x=xs[0], tau=taus[0], nu_c=np.zeros(3)),
            lambda: f.call(xs[0], taus[0], np.zeros(3)),
            f.evaluate,
        ):
            try:
                call()
            except ConcurrencyError as exc:
                seen.append(exc)

    t = threading.Thread(target=other)
    t.start()
    t.join(10.0)
    assert len(seen) == 3 and "belongs to thread" in str(seen[0])
    # the owner still calls freely; a worker may take the function over explicitly
    assert np.array_equal(f(x=xs[1], tau=taus[1], nu_c=np.zeros(3))["x_next"], expected[1])
    got = []

    def adopt() -> None:
        f.bind_thread()
        got.append(f(x=xs[2], tau=taus[2], nu_c=np.zeros(3))["x_next"].copy())

    t = threading.Thread(target=adopt)
    t.start()
    t.join(10.0)
    assert np.array_equal(got[0], expected[2])
    with pytest.raises(ConcurrencyError):
        f(x=xs[2], tau=taus[2], nu_c=np.zeros(3))


def test_bad_policy_is_an_argument_error(lib_path) -> None:
    from gnc.errors import ArgumentError

    with pytest.raises(ArgumentError, match="threads must be one of"):
        runtime.load(lib_path, threads="yolo")
