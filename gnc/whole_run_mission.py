"""The mission sequencer of a whole run as symbolic logic (`gnc.sim.mission.MissionSequencer`).

`gnc.whole_run` folds the control period over a run; for a mission (DP goals, velocity
segments and LOS path legs in one scenario) each period first runs this update, which repeats
`MissionSequencer.update` in the same floating-point operations: the leg's start (mode, time,
first segment), its step (DP goal with hold and timeout, velocity ramp, path segment
switching with the acceptance radius, timeout), the hand-over to the next leg within the same
tick, and the ILOS integral reset. The references it sets go to the tick's ``ref`` port and
the mode through its ``mode`` input, so the multiplexer blends every switch as in the harness.

Leg table (`gnc.rt.whole_run_layout.leg_rows` rows, one column per leg, zero padded to ``L``
legs)::

    row 0  kind (0 dp, 1 velocity, 2 path)     row 1  mode code of the leg (gnc.rt.modes.Mode)
    dp:        2-4 eta [m, m, rad], 5 pos_inside [m], 6 yaw_inside [rad], 7 hold [s],
               8 timeout [s]  (tolerances shrunk by the margins, as GoalSequencer)
    velocity:  2-4 nu [m/s, m/s, rad/s], 5 duration [s], 6 ramp [s], 7-9 start nu
    path:      2 waypoint count, 3 speed [m/s], 4 ramp [s], 5 reach [m] (acceptance radius
               less the margin), 6 timeout [s], 7 start surge speed [m/s],
               10 + 2 j, 11 + 2 j: waypoint j (x, y) [m] NED, j < W

The mission state, the references and the outputs are laid out in `gnc.rt.whole_run_layout`
(plain data the run-time reader `gnc.sim.batch` shares).
"""

from __future__ import annotations

import casadi as ca

from gnc.errors import ArgumentError
from gnc.rt.whole_run_layout import (
    LEG_KIND_CODE,
    LEG_ROWS_FIXED,
    MSTATE,
    MSTATE_INDEX,
    REF_NAMES,
    leg_rows,
)

__all__ = ["mission_update_function", "split_refs"]

_N_REFS = sum(n for _name, n in REF_NAMES)
_R = MSTATE_INDEX


def split_refs(refs: ca.MX) -> dict[str, ca.MX]:
    """``refs`` (`REF_NAMES` order) as ``{name: block}``."""
    out, off = {}, 0
    for name, n in REF_NAMES:
        out[name] = refs[off : off + n]
        off += n
    return out


def _refs_join(parts: dict[str, ca.MX]) -> ca.MX:
    return ca.vertcat(*[parts[name] for name, _n in REF_NAMES])


def _select(matrix: ca.MX, index: ca.MX, n: int) -> ca.MX:
    """Column ``index`` of ``matrix`` (n columns): exact (one term 1 x, the others 0 x)."""
    return ca.mtimes(matrix, ca.vertcat(*[index == j for j in range(n)]))


def _smoothstep(tau: ca.MX, ramp: ca.MX) -> tuple[ca.MX, ca.MX]:
    """`gnc.sim.mission.smoothstep` in its floating-point operations: ``(s, ds/dt)``."""
    u = ca.fmin(ca.fmax(tau / ramp, 0.0), 1.0)
    s = ca.constpow(u, 3) * (10.0 - 15.0 * u + 6.0 * (u * u))
    ds = 30.0 * (u * u) * ((1.0 - u) * (1.0 - u)) / ramp
    step = ramp <= 0
    return ca.if_else(step, 1.0, s), ca.if_else(step, 0.0, ds)


def _branch_inputs(n_rows: int) -> list[ca.MX]:
    return [
        ca.MX.sym("col", n_rows), ca.MX.sym("t"), ca.MX.sym("t0"), ca.MX.sym("x_hat", 6),
        ca.MX.sym("seg"), ca.MX.sym("inside"), ca.MX.sym("t_in"), ca.MX.sym("refs", _N_REFS),
    ]  # fmt: skip


def _branch(name: str, ins: list[ca.MX], outs: list[ca.MX]) -> ca.Function:
    return ca.Function(
        name, ins, outs,
        ["col", "t", "t0", "x_hat", "seg", "inside", "t_in", "refs"],
        ["ended", "passed", "seg_next", "inside_next", "t_in_next", "reset", "refs_next"],
    )  # fmt: skip


def _dp_branch(n_rows: int) -> ca.Function:
    """A DP leg's step: `GoalSequencer.update` of its one goal (started at ``t0``)."""
    from gnc.whole_run import py_wrap_angle

    ins = col, t, t0, eta, seg, had, t_in, refs = _branch_inputs(n_rows)
    d_psi = py_wrap_angle(eta[2] - col[4])
    inside = ca.logic_and(
        ca.hypot(eta[0] - col[2], eta[1] - col[3]) <= col[5], ca.fabs(d_psi) <= col[6]
    )
    t_in_new = ca.if_else(inside, ca.if_else(had > 0.5, t_in, t), 0)
    held = ca.logic_and(inside, t - t_in_new >= col[7] - 1e-9)
    ended = ca.logic_or(held, t - t0 >= col[8])
    parts = split_refs(refs)
    parts["eta_r"] = col[2:5]
    return _branch(
        "mission_dp_step", list(ins), [ended, held, seg, inside, t_in_new, 0, _refs_join(parts)]
    )


def _velocity_branch(n_rows: int) -> ca.Function:
    """A velocity leg's step: ended after its duration, else the ramped reference."""
    ins = col, t, t0, _eta, seg, had, t_in, refs = _branch_inputs(n_rows)
    tau = t - t0
    ended = tau >= col[5] - 1e-9
    s, ds = _smoothstep(tau, col[6])
    nu0 = col[7:10]
    dnu = col[2:5] - nu0
    parts = split_refs(refs)
    parts["nu_d"] = ca.if_else(ended, parts["nu_d"], nu0 + s * dnu)
    parts["nu_d_dot"] = ca.if_else(ended, parts["nu_d_dot"], ds * dnu)
    return _branch(
        "mission_velocity_step", list(ins), [ended, ended, seg, had, t_in, 0, _refs_join(parts)]
    )


def _path_branch(n_rows: int, n_wp_max: int) -> ca.Function:
    """A path leg's step: advance the segment while the estimate is abeam of a point within
    the reach of its end, finish at the last, time out, else the ramped surge speed."""
    ins = col, t, t0, eta, seg, had, t_in, refs = _branch_inputs(n_rows)
    W = int(n_wp_max)
    wps = ca.reshape(col[LEG_ROWS_FIXED : LEG_ROWS_FIXED + 2 * W], 2, W)
    last = col[2] - 2
    reach = col[5]
    looping, finished, reset = ca.MX(1), ca.MX(0), ca.MX(0)
    a_out, b_out = ca.MX.zeros(2), ca.MX.zeros(2)
    for _i in range(max(W - 1, 1)):  # at most one evaluation per segment
        a, b = _select(wps, seg, W), _select(wps, seg + 1, W)
        d = b - a
        length = ca.hypot(d[0], d[1])
        along = ((eta[0] - a[0]) * d[0] + (eta[1] - a[1]) * d[1]) / length
        brk = ca.logic_and(looping, along < length - reach)
        a_out = ca.if_else(brk, a, a_out)
        b_out = ca.if_else(brk, b, b_out)
        go_on = ca.logic_and(looping, 1 - (along < length - reach))
        at_last = seg == last
        finished = ca.logic_or(finished, ca.logic_and(go_on, at_last))
        advance = ca.logic_and(go_on, 1 - at_last)
        seg = ca.if_else(advance, seg + 1, seg)
        reset = ca.logic_or(reset, advance)
        looping = advance
    timed_out = ca.logic_and(1 - finished, t - t0 >= col[6] - 1e-9)
    ended = ca.logic_or(finished, timed_out)
    s, _ds = _smoothstep(t - t0, col[4])
    u0 = col[7]
    parts = split_refs(refs)
    parts["U_d"] = ca.if_else(ended, parts["U_d"], u0 + s * (col[3] - u0))
    parts["wp_from"] = ca.if_else(ended, parts["wp_from"], a_out)
    parts["wp_to"] = ca.if_else(ended, parts["wp_to"], b_out)
    return _branch(
        "mission_path_step", list(ins), [ended, finished, seg, had, t_in, reset, _refs_join(parts)]
    )


def _iteration_function(n_legs_max: int, n_wp_max: int) -> ca.Function:
    """One pass of `MissionSequencer.update`'s loop: start the leg if new, step it, hand over
    if it ended; ``go``: the loop goes on (a leg ended and another follows)."""
    L, n_rows = int(n_legs_max), leg_rows(n_wp_max)
    nm = len(MSTATE) + L
    m, refs = ca.MX.sym("m", nm), ca.MX.sym("refs", _N_REFS)
    t, x_hat = ca.MX.sym("t"), ca.MX.sym("x_hat", 6)
    table, n_legs = ca.MX.sym("table", n_rows, L), ca.MX.sym("n_legs")
    leg = m[_R["leg"]]
    col = _select(table, leg, L)
    start = m[_R["started"]] < 0.5
    t0 = ca.if_else(start, t, m[_R["t0"]])
    seg = ca.if_else(start, 0, m[_R["segment"]])
    inside = ca.if_else(start, 0, m[_R["inside"]])
    t_in = ca.if_else(start, 0, m[_R["t_inside"]])
    kind = ca.if_else(start, col[0], m[_R["kind"]])
    reset = ca.logic_or(m[_R["reset"]], ca.logic_and(start, col[0] == LEG_KIND_CODE["path"]))
    parts = split_refs(refs)
    parts["mode"] = ca.if_else(start, col[1], parts["mode"])
    step = ca.Function.conditional(
        "mission_leg_step", [_dp_branch(n_rows), _velocity_branch(n_rows)],
        _path_branch(n_rows, n_wp_max),
    )  # fmt: skip
    ended, passed, seg, inside, t_in, reset_add, refs_new = step(
        kind, col, t, t0, x_hat, seg, inside, t_in, _refs_join(parts)
    )
    onehot = ca.vertcat(*[leg == j for j in range(L)])
    passed_all = ca.if_else(ca.logic_and(ended, onehot), passed, m[len(MSTATE) :])
    leg_new = ca.if_else(ended, leg + 1, leg)
    scalars = {
        "leg": leg_new, "t0": t0, "started": 1 - ended, "segment": seg, "inside": inside,
        "t_inside": t_in, "reset": ca.logic_or(reset, reset_add), "kind": kind,
    }  # fmt: skip
    m_new = ca.vertcat(*[scalars[name] for name in MSTATE], passed_all)
    go = ca.logic_and(ended, leg_new < n_legs - 0.5)
    return ca.Function(
        "mission_iteration", [m, refs, t, x_hat, table, n_legs], [m_new, refs_new, go],
        ["m", "refs", "t", "x_hat", "table", "n_legs"], ["m_next", "refs_next", "go"],
    )  # fmt: skip


def mission_update_function(n_legs_max: int, n_wp_max: int) -> ca.Function:
    """`MissionSequencer.update` as a Function of the mission state.

    Ports
    -----
    in: ``m`` (`MSTATE` + L), ``refs`` (15, `REF_NAMES`), ``t`` [s], ``x_hat`` (6) the
    estimate, ``table`` (`leg_rows` x L), ``n_legs``.
    out: ``m_next``, ``refs_next``, ``done_before`` (1: every leg had ended before this
    update; then nothing changes).

    Each pass of the loop after the first runs inside a ``Switch`` only when the previous
    one handed over (a leg ended at this tick and another follows), at most ``L`` passes.
    """
    if n_legs_max < 1 or n_wp_max < 2:
        raise ArgumentError(f"need n_legs_max >= 1 and n_wp_max >= 2, got {n_legs_max}, {n_wp_max}")
    L = int(n_legs_max)
    it = _iteration_function(L, n_wp_max)
    m, refs = ca.MX.sym("m", it.size1_in(0)), ca.MX.sym("refs", _N_REFS)
    t, x_hat = ca.MX.sym("t"), ca.MX.sym("x_hat", 6)
    table, n_legs = ca.MX.sym("table", it.sparsity_in(4)), ca.MX.sym("n_legs")
    done_before = m[_R["leg"]] > n_legs - 0.5
    m0 = ca.vertcat(m[: _R["reset"]], 0, m[_R["reset"] + 1 :])  # reset_integral = False
    idle = ca.Function(
        "mission_idle", [m, refs, t, x_hat, table, n_legs], [m, refs, 0],
        it.name_in(), it.name_out(),
    )  # fmt: skip
    guarded = ca.Function.if_else("mission_pass", it, idle)
    cur_m, cur_refs, go = m0, refs, 1 - done_before
    for _i in range(L):
        cur_m, cur_refs, go = guarded(go, cur_m, cur_refs, t, x_hat, table, n_legs)
    return ca.Function(
        "whole_run_mission_update", [m, refs, t, x_hat, table, n_legs],
        [cur_m, cur_refs, done_before],
        ["m", "refs", "t", "x_hat", "table", "n_legs"], ["m_next", "refs_next", "done_before"],
    )  # fmt: skip
