"""Whole runs in one compiled call: the period loop and the sequencer in CasADi.

The Python harness (`gnc.sim.loop.run`) calls the simulation period (`gnc.tick`) once per
control period and runs the goal sequencer (`gnc.rt.sequencer.GoalSequencer`), the mission
sequencer (`gnc.sim.mission.MissionSequencer`, folded here by `gnc.whole_run_mission`) or
the velocity profile, and the pose feed between the calls. Here they live in the symbolic
graph (`SEQUENCERS`; this docstring shows the DP goal layout), so a whole run of ``N``
periods is one call of ``<period>_whole<N>``, and a batch of runs one call of its
``map`` (serial, or "thread": one POSIX thread per run). The period itself is the bundle's
own MX Function, called unchanged; everything around it repeats the harness's floating-point
operations in the same order, so for one scenario and seed the logs are equal.

One period of the fold (`period_body_function`)::

    (X, col) -> (X_next, out)

``X`` packs the run's carried state and its constants (`state_layout`): the plant state
``x`` (12 or 6), the actuator state ``a`` (basin only), the packed tick state ``s``, the last
pose handed to the tick ``pose`` (3), the true pose history ``hist`` (3 (H + 1): the poses
after the plant steps ``n k - H .. n k``, oldest first), the previous estimate ``x_hat`` (6),
the sequencer state ``seq = [leg, t_start, inside, t_inside]``, and the constants ``ref``
(the period's reference vector; its ``eta_r`` slot is overwritten by the goal), ``goals``
(7 G: per goal ``[x, y, psi, pos_inside, yaw_inside, hold, timeout]``, column-major, zero
padded), ``n_goals`` (1) and ``p_plant`` (basin). ``col`` is the period's column of the
input series (`series_layout`): time ``t`` [s], the history column ``pose_col`` of the
motion-capture sample delivered in the period, ``pose_valid``, the sample's ``noise``
(3) [m, m, rad], ``env`` (8 k, `gnc.tick`) and the health ``mask``. ``out`` is the
period's ``row``, ``poses`` (3 k), ``act`` (basin) and ``[leg, held]`` after the
sequencer's update (`output_layout`).

A period whose sequencer had already finished before it (every leg ended) runs no plant or
tick: a CasADi ``Switch`` (`casadi.Function.if_else`) passes the state through and writes
zeros, so the idle tail of a run that ends before its timeout costs almost nothing.

Code generation: ``Function.fold`` nests its calls in base 10, and the run is a fold of
folds (`whole_run_function`), so the C grows with ``log10 N``, not with ``N``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

from gnc.errors import ArgumentError
from gnc.rt.whole_run_layout import (
    MISSION_OUTPUTS,
    MSTATE,
    MSTATE_INDEX,
    REF_NAMES,
    block_offsets,
    leg_rows,
)

__all__ = [
    "GOAL_FIELDS",
    "SEQUENCERS",
    "WholeRunLayout",
    "goal_sequencer_function",
    "period_body_function",
    "py_wrap_angle",
    "whole_run_function",
]

#: Rows of the ``goals`` matrix, one column per goal.
GOAL_FIELDS = ("x", "y", "psi", "pos_inside", "yaw_inside", "hold", "timeout")

_TWO_PI = 2.0 * math.pi


def py_wrap_angle(a: ca.MX) -> ca.MX:
    """``gnc.rt.angles.wrap_angle`` of a float, in the same floating-point operations.

    Python's float ``%`` is C ``fmod`` with the result moved to the divisor's sign; then
    ``- pi`` and the fold of ``pi`` onto ``-pi``: ``[-pi, pi)`` [rad].
    """
    m = ca.fmod(a + math.pi, _TWO_PI)
    m = ca.if_else(m < 0, m + _TWO_PI, m)
    w = m - math.pi
    return ca.if_else(w >= math.pi, w - _TWO_PI, w)


def goal_sequencer_function(n_goals_max: int) -> ca.Function:
    """The goal sequencer's update as a Function (`gnc.rt.sequencer.GoalSequencer.update`).

    Ports
    -----
    in: ``seq`` (4) ``[leg, t_start, inside, t_inside]`` (``inside`` 1 while the pose has been
    inside since ``t_inside`` [s]), ``t`` (1) [s], ``eta`` (3) the estimated pose [m, m, rad],
    ``goals`` (7 x G, `GOAL_FIELDS`), ``n_goals`` (1).
    out: ``seq_next`` (4), ``goal`` (3) the goal to track, ``held`` (1: the leg just
    completed), ``done_before`` (1: every leg had ended before this update; then nothing
    changes).

    Leg ``k`` completes once the pose has stayed within its (margin-shrunk) tolerances for
    ``hold`` (``t - t_inside >= hold - 1e-9``); it times out at ``t - t_start >= timeout``;
    either way the next leg starts at ``t``. The goal is column ``min(leg, n_goals - 1)``.
    """
    if n_goals_max < 1:
        raise ArgumentError(f"n_goals_max must be >= 1, got {n_goals_max}")
    G = int(n_goals_max)
    seq = ca.MX.sym("seq", 4)
    t = ca.MX.sym("t", 1)
    eta = ca.MX.sym("eta", 3)
    goals = ca.MX.sym("goals", len(GOAL_FIELDS), G)
    n_goals = ca.MX.sym("n_goals", 1)
    leg, t_start, had, t_in = seq[0], seq[1], seq[2], seq[3]

    def column(index: ca.MX) -> ca.MX:
        onehot = ca.vertcat(*[index == j for j in range(G)])
        return ca.mtimes(goals, onehot)  # exact: one term 1 * g, the others 0 * finite

    g = column(leg)
    d_psi = py_wrap_angle(eta[2] - g[2])
    inside = ca.logic_and(ca.hypot(eta[0] - g[0], eta[1] - g[1]) <= g[3], ca.fabs(d_psi) <= g[4])
    t_in_new = ca.if_else(inside, ca.if_else(had > 0.5, t_in, t), 0)
    held = ca.logic_and(inside, t - t_in_new >= g[5] - 1e-9)
    timed_out = t - t_start >= g[6]
    switch = ca.logic_or(held, timed_out)
    moved = ca.vertcat(leg + 1, t, 0, 0)
    stayed = ca.vertcat(leg, t_start, inside, t_in_new)
    done_before = leg > n_goals - 0.5
    seq_next = ca.if_else(done_before, seq, ca.if_else(switch, moved, stayed))
    goal = column(ca.fmin(seq_next[0], n_goals - 1))[0:3]
    held_out = ca.if_else(done_before, 0, held)
    return ca.Function(
        "whole_run_goal_sequencer",
        [seq, t, eta, goals, n_goals],
        [seq_next, goal, held_out, done_before],
        ["seq", "t", "eta", "goals", "n_goals"],
        ["seq_next", "goal", "held", "done_before"],
    )


@dataclass(frozen=True)
class WholeRunLayout:
    """Sizes of one whole-run function: the blocks of ``X``, ``col`` and ``out``.

    Attributes
    ----------
    state : tuple of (name, size)
        Blocks of the carried state ``X`` in packing order.
    series : tuple of (name, size)
        Rows of one period's input column, in order.
    outputs : tuple of (name, size)
        Rows of one period's output column, in order.
    """

    state: tuple[tuple[str, int], ...]
    series: tuple[tuple[str, int], ...]
    outputs: tuple[tuple[str, int], ...]

    def to_json(self) -> dict:
        """Plain data for the manifest's ``extra``."""
        return {
            k: [[n, int(s)] for n, s in getattr(self, k)] for k in ("state", "series", "outputs")
        }


#: Sequencers a whole run can fold: DP goals, a velocity profile (references as series), a
#: mission (`gnc.whole_run_mission`).
SEQUENCERS = ("goals", "profile", "mission")


def _layout(
    period: ca.Function,
    steps: int,
    history: int,
    sequencer: str,
    n_goals_max: int,
    n_legs_max: int,
    n_wp_max: int,
) -> WholeRunLayout:
    basin = "a" in period.name_in()
    state = [("x", int(period.numel_in("x")))]
    if basin:
        state.append(("a", int(period.numel_in("a"))))
    state += [
        ("s", int(period.numel_in("s"))),
        ("pose", 3),
        ("hist", 3 * (history + 1)),
        ("x_hat", 6),
    ]
    if sequencer == "goals":
        state += [("seq", 4)]
    elif sequencer == "mission":
        state += [("mission", len(MSTATE) + n_legs_max)]
    state += [("ref", int(period.numel_in("ref")))]
    if sequencer == "goals":
        state += [("goals", len(GOAL_FIELDS) * n_goals_max), ("n_goals", 1)]
    elif sequencer == "mission":
        state += [("legs", leg_rows(n_wp_max) * n_legs_max), ("n_legs", 1)]
    if basin:
        state.append(("p_plant", int(period.numel_in("p_plant"))))
    series = [
        ("t", 1),
        ("pose_col", 1),
        ("pose_valid", 1),
        ("noise", 3),
        ("env", 8 * steps),
        ("mask", int(period.numel_in("mask"))),
    ]
    if sequencer == "profile":
        series.append(("nu_ref", 6))
    outputs = [("row", int(period.numel_out("row"))), ("poses", 3 * steps)]
    if basin:
        outputs.append(("act", int(period.numel_out("act"))))
    if sequencer == "goals":
        outputs.append(("seq", 2))
    elif sequencer == "mission":
        outputs.append(("mission", sum(n for _name, n in MISSION_OUTPUTS)))
    return WholeRunLayout(tuple(state), tuple(series), tuple(outputs))


def _check_period(period: ca.Function, steps: int) -> None:
    known = {"x", "a", "s", "pose", "pose_valid", "ref", "mask", "env", "p_plant"}
    extra = set(period.name_in()) - known
    if extra:
        raise ArgumentError(
            f"{period.name()} takes {sorted(extra)}: whole runs support the ideal and basin "
            "periods only"
        )
    if int(period.numel_in("env")) != 8 * steps or int(period.numel_out("poses")) != 3 * steps:
        raise ArgumentError(f"{period.name()} does not run {steps} plant steps per period")


def _replace(vector: ca.MX, offsets: dict[str, slice], values: dict[str, ca.MX]) -> ca.MX:
    """``vector`` with the named blocks replaced (blocks in ``offsets`` order)."""
    return ca.vertcat(*[values.get(name, vector[sl]) for name, sl in offsets.items()])


def _sequencer_stage(
    sequencer: str,
    X: ca.MX,
    col: ca.MX,
    so: dict[str, slice],
    co: dict[str, slice],
    ref_off: dict[str, slice],
    *,
    n_goals_max: int,
    n_legs_max: int,
    n_wp_max: int,
    y_int: tuple[int, int] | None,
) -> tuple[dict[str, ca.MX], ca.MX, ca.MX, ca.MX, list[ca.MX]]:
    """The references of one period: ``(state blocks, ref, s, done_before, outputs)``.

    ``state blocks`` replace the sequencer's blocks of ``X`` (held on a padding column);
    ``ref`` and ``s`` are the tick's reference vector and state input of the period.
    """
    t = col[co["t"]]
    real = t >= 0  # a padding column of the nested fold has t = -1: nothing happens
    x_hat = X[so["x_hat"]]
    ref, s = X[so["ref"]], X[so["s"]]
    if sequencer == "profile":
        nu = col[co["nu_ref"]]
        ref_t = _replace(ref, ref_off, {"nu_d": nu[0:3], "nu_d_dot": nu[3:6]})
        return {}, ref_t, s, ca.MX(0), []
    if sequencer == "goals":
        seqf = goal_sequencer_function(n_goals_max)
        goals = ca.reshape(X[so["goals"]], len(GOAL_FIELDS), n_goals_max)
        seq_next, goal, held, done_before = seqf(
            X[so["seq"]], t, x_hat[0:3], goals, X[so["n_goals"]]
        )
        seq_next = ca.if_else(real, seq_next, X[so["seq"]])
        held = ca.if_else(real, held, 0)
        ref_t = _replace(ref, ref_off, {"eta_r": goal})
        return {"seq": seq_next}, ref_t, s, done_before, [seq_next[0], held]
    from gnc.whole_run_mission import mission_update_function, split_refs

    upd = mission_update_function(n_legs_max, n_wp_max)
    table = ca.reshape(X[so["legs"]], leg_rows(n_wp_max), n_legs_max)
    refs = ca.vertcat(*[ref[ref_off[name]] for name, _n in REF_NAMES])
    m_next, refs_next, done_before = upd(X[so["mission"]], refs, t, x_hat, table, X[so["n_legs"]])
    m_next = ca.if_else(real, m_next, X[so["mission"]])
    refs_next = ca.if_else(real, refs_next, refs)
    parts = split_refs(refs_next)
    ref_t = _replace(ref, ref_off, parts)
    mi = MSTATE_INDEX
    if y_int is not None:  # a new path segment restarts the ILOS integral (and r_d memory)
        reset = ca.logic_and(real, m_next[mi["reset"]])
        whole = ca.logic_and(reset, m_next[mi["segment"]] == 0)
        i0, i1 = y_int
        s = ca.vertcat(
            s[:i0], ca.if_else(reset, 0, s[i0]), ca.if_else(whole, 0, s[i1]), s[i1 + 1 :]
        )
    values = {"kind": m_next[mi["kind"]], "leg": m_next[mi["leg"]], **parts}
    outs = [values[name] for name, _n in MISSION_OUTPUTS]
    return {"mission": m_next, "ref": ref_t}, ref_t, s, done_before, outs


def period_body_function(
    period: ca.Function,
    ref_layout: Sequence[tuple[str, int]],
    *,
    steps: int,
    history: int,
    n_goals_max: int = 1,
    sequencer: str = "goals",
    n_legs_max: int = 1,
    n_wp_max: int = 2,
    y_int: tuple[int, int] | None = None,
) -> tuple[ca.Function, WholeRunLayout]:
    """One period of a whole run, ``(X, col) -> (X_next, out)`` (module docstring).

    Parameters
    ----------
    period : casadi.Function
        A simulation period of `gnc.tick` (``_period_6dof``, ``_period_3dof`` or
        ``_period_basin``).
    ref_layout : sequence of (name, size)
        The tick's reference ports in packing order (`gnc.tick.tick_layout` ``ref``); must
        hold ``eta_r`` (3).
    steps : int
        Plant steps per control period ``k``.
    history : int
        Plant steps of true-pose history ``H`` (>= ``steps``): the oldest motion-capture
        sample a period can be handed is ``H`` plant steps old.
    n_goals_max : int
        Goal columns ``G`` of the padded goal matrix (``sequencer="goals"``).
    sequencer : {'goals', 'profile', 'mission'}
        What sets the references: the DP goal sequencer, a velocity profile given as the
        series rows ``nu_ref`` (6: ``nu_d``, ``nu_d_dot``), or the mission sequencer
        (`gnc.whole_run_mission`, state ``mission``, leg table ``legs``).
    n_legs_max, n_wp_max : int
        Leg columns ``L`` and waypoints per path leg ``W`` of the padded leg table (mission).
    y_int : (int, int), optional
        Offsets of the ILOS state ``[integral, last r_d]`` in the tick state ``s`` (mission:
        a new path segment zeroes the integral, a path leg's first tick both, as
        `gnc.sim.loop.run`).

    Returns
    -------
    (casadi.Function, WholeRunLayout)
    """
    _check_period(period, steps)
    if sequencer not in SEQUENCERS:
        raise ArgumentError(f"sequencer must be one of {SEQUENCERS}, got {sequencer!r}")
    if history < steps:
        raise ArgumentError(f"history must be >= steps ({steps}), got {history}")
    lay = _layout(period, steps, history, sequencer, n_goals_max, n_legs_max, n_wp_max)
    ref_off = block_offsets(ref_layout)
    if "eta_r" not in ref_off:
        raise ArgumentError(f"{period.name()}: the reference layout has no eta_r")
    so, co = block_offsets(lay.state), block_offsets(lay.series)
    n_X, n_col = so[lay.state[-1][0]].stop, co[lay.series[-1][0]].stop
    n_ref, n_s = so["ref"].stop - so["ref"].start, so["s"].stop - so["s"].start
    X = ca.MX.sym("X", n_X)
    col = ca.MX.sym("col", n_col)
    basin = "a" in so
    seq_blocks, ref_t, s_t, done_before, seq_outs = _sequencer_stage(
        sequencer, X, col, so, co, ref_off, n_goals_max=n_goals_max, n_legs_max=n_legs_max,
        n_wp_max=n_wp_max, y_int=y_int,
    )  # fmt: skip
    real = col[co["t"]] >= 0

    # the active period: pose feed, the bundle's period, history shift
    Xa, ca_col = ca.MX.sym("X", n_X), ca.MX.sym("col", n_col)
    # the tick state enters the switch only where the sequencer changed it (a mission's ILOS
    # reset); else the active branch reads it from X (one slice copy less per period)
    s_changed = sequencer == "mission" and y_int is not None
    ref_a, s_a = ca.MX.sym("ref", n_ref), ca.MX.sym("s", n_s if s_changed else 0)
    hist = ca.reshape(Xa[so["hist"]], 3, history + 1)
    onehot = ca.vertcat(*[ca_col[co["pose_col"]] == j for j in range(history + 1)])
    meas = ca.mtimes(hist, onehot) + ca_col[co["noise"]]
    meas = ca.vertcat(meas[0:2], py_wrap_angle(meas[2]))
    valid = ca_col[co["pose_valid"]]
    pose = ca.if_else(valid > 0.5, meas, Xa[so["pose"]])
    args = {
        "x": Xa[so["x"]],
        "s": s_a if s_changed else Xa[so["s"]],
        "pose": pose,
        "pose_valid": valid,
        "ref": ref_a,
        "mask": ca_col[co["mask"]],
        "env": ca_col[co["env"]],
    }
    if basin:
        args["a"], args["p_plant"] = Xa[so["a"]], Xa[so["p_plant"]]
    r = period.call(args)
    new = {
        "x": r["x_next"],
        "s": r["s_next"],
        "pose": pose,
        "hist": ca.vertcat(Xa[so["hist"]][3 * steps :], r["poses"]),
        "x_hat": r["row"][6:12],
    }
    if basin:
        new["a"] = r["a_next"]
    # the sequencer's blocks enter the switch, so that both branches write X_next whole
    # (no second assembly of X after it: one copy of the state less per period)
    q_names = [name for name, _n in lay.state if name in seq_blocks]
    q_a = ca.MX.sym("q", sum(so[name].stop - so[name].start for name in q_names))
    q_part, off = {}, 0
    for name in q_names:
        size = so[name].stop - so[name].start
        q_part[name] = q_a[off : off + size]
        off += size

    def assemble(blocks: dict[str, ca.MX]) -> ca.MX:
        return ca.vertcat(
            *[q_part.get(name, blocks.get(name, Xa[so[name]])) for name, _n in lay.state]
        )

    outs = [r["row"], r["poses"]] + ([r["act"]] if basin else [])
    n_out = sum(int(o.numel()) for o in outs)
    ins = [Xa, ca_col, ref_a, s_a, q_a]
    active = ca.Function("active", ins, [assemble(new), ca.vertcat(*outs)])
    idle = ca.Function("idle", ins, [assemble({}), ca.DM.zeros(n_out)])
    switch = ca.Function.if_else(f"{period.name()}_step", active, idle)
    q = ca.vertcat(*[seq_blocks[name] for name in q_names]) if q_names else ca.MX(0, 1)
    s_in = s_t if s_changed else ca.MX(0, 1)
    X_next, out_per = switch(ca.logic_and(real, 1 - done_before), X, col, ref_t, s_in, q)
    out = ca.vertcat(out_per, *seq_outs)
    body = ca.Function(
        f"{period.name()}_body", [X, col], [X_next, out], ["X", "col"], ["X_next", "out"]
    )
    return body, lay


def whole_run_function(
    period: ca.Function,
    ref_layout: Sequence[tuple[str, int]],
    *,
    n_ticks: int,
    steps: int,
    history: int,
    **sequencer: object,
) -> tuple[ca.Function, WholeRunLayout]:
    """A whole run of ``n_ticks`` control periods as one Function.

    ``sequencer`` keywords go to `period_body_function` (``sequencer``, ``n_goals_max``,
    ``n_legs_max``, ``n_wp_max``, ``y_int``).

    Returns
    -------
    (casadi.Function, WholeRunLayout)
        ``<period>_whole<n_ticks>(X0, series) -> (X_end, out)``: ``X0`` the packed initial
        state and constants (`WholeRunLayout.state`), ``series`` (n_col x n_ticks) one
        column per period (`WholeRunLayout.series`), ``out`` (n_out x n_ticks) one column
        per period (`WholeRunLayout.outputs`); see the module docstring.

    Notes
    -----
    The fold is nested: ``ceil(sqrt(N))`` periods inside, folded again over the chunks, the
    last chunk padded with idle periods (``t = -1``). CasADi builds a fold of ``N`` in
    memory linear in ``N`` (55 kB a period here: 1.2 GB for 18,001 periods); nested, the
    build takes ``O(sqrt N)``.
    """
    if n_ticks < 1:
        raise ArgumentError(f"n_ticks must be >= 1, got {n_ticks}")
    body, lay = period_body_function(
        period,
        ref_layout,
        steps=steps,
        history=history,
        **sequencer,  # type: ignore[arg-type]
    )
    n = int(n_ticks)
    inner = max(1, math.ceil(math.sqrt(n)))
    outer = math.ceil(n / inner)
    fold = body.fold(inner)
    if outer > 1:
        fold = fold.fold(outer)
    X0 = ca.MX.sym("X0", body.sparsity_in(0))
    series = ca.MX.sym("series", body.size1_in(1), n)
    pad = inner * outer - n
    padded = series
    if pad:
        cols = ca.DM.zeros(body.size1_in(1), pad)
        cols[0, :] = -1.0  # row t: idle
        padded = ca.horzcat(series, cols)
    X_end, out = fold(X0, padded)
    out = out[:, :n]
    f = ca.Function(
        f"{period.name()}_whole{n_ticks}",
        [X0, series],
        [X_end, out],
        ["X0", "series"],
        ["X_end", "out"],
    )
    return f, lay


def whole_run_bundle(
    bundle: object,
    *,
    observer: str,
    plant: str,
    n_ticks: int,
    history: int,
    n_goals_max: int = 1,
    batch: int = 1,
    parallel: str = "serial",
    sequencer: str = "goals",
    n_legs_max: int = 1,
    n_wp_max: int = 2,
) -> object:
    """A bundle holding one tick's whole run (and its batch of ``batch`` runs).

    Parameters
    ----------
    bundle : gnc.codegen.Bundle
        The vessel bundle (`gnc.bundles.vessel_bundle`).
    observer : {'ekf', 'passive', 'truth'}
    plant : str
        Period key of the tick layout: ``"6"``, ``"3"`` (ideal plant) or ``"basin"``.
    n_ticks, history : int
        As `whole_run_function`.
    n_goals_max, sequencer, n_legs_max, n_wp_max
        As `period_body_function` (the ILOS state offsets are the tick's own).
    batch : int
        Runs of the batched function ``<whole>_map<batch>`` (1: none).
    parallel : {'serial', 'thread'}
        CasADi map parallelisation of the batch.

    Returns
    -------
    gnc.codegen.Bundle
        ``<vessel>_whole``: the tick, its observer step, the whole run and its batch; its
        meta is the vessel manifest with only this tick and period, and
        ``extra["whole_run"]`` (function names, sizes, `WholeRunLayout`).
    """
    import dataclasses

    from gnc.codegen import Bundle
    from gnc.errors import check_choice

    check_choice("parallel", parallel, ("serial", "thread"))
    manifest = bundle.manifest  # type: ignore[attr-defined]
    tick_name = f"{manifest.vessel}_3dof_tick_{observer}"
    if tick_name not in manifest.ticks:
        raise ArgumentError(f"the bundle has no tick {tick_name!r}")
    tl = manifest.ticks[tick_name]
    if plant not in tl.period:
        raise ArgumentError(f"{tick_name} has no {plant!r} period (it has {sorted(tl.period)})")
    steps = round(manifest.control_dt / manifest.plant_dt)
    period = bundle[tl.period[plant]]  # type: ignore[index]
    y_int, off = None, 0
    for port in tl.state:
        if port.name == "y_int":
            y_int = (off, off + 1)
        off += int(port.size)
    if sequencer == "mission" and y_int is None:
        raise ArgumentError(f"{tick_name} has no ILOS state y_int: rebuild the vessel bundle")
    whole, lay = whole_run_function(
        period,
        [(p.name, int(p.size)) for p in tl.ref],
        n_ticks=n_ticks,
        steps=steps,
        history=history,
        sequencer=sequencer,
        n_goals_max=n_goals_max,
        n_legs_max=n_legs_max,
        n_wp_max=n_wp_max,
        y_int=y_int,
    )
    functions = [bundle[tick_name], bundle[tl.observe], whole]  # type: ignore[index]
    batch_name = None
    if batch > 1:
        mapped = whole.map(int(batch), parallel)
        batch_name = f"{whole.name()}_map{batch}"
        ins = [ca.MX.sym(p, mapped.sparsity_in(i)) for i, p in enumerate(mapped.name_in())]
        functions.append(
            ca.Function(batch_name, ins, mapped.call(ins), mapped.name_in(), mapped.name_out())
        )
    record = {
        "function": whole.name(),
        "batch_function": batch_name,
        "batch": int(batch),
        "parallel": parallel,
        "tick": tick_name,
        "plant": plant,
        "n_ticks": int(n_ticks),
        "steps": int(steps),
        "history": int(history),
        "sequencer": sequencer,
        "n_goals_max": int(n_goals_max),
        "n_legs_max": int(n_legs_max),
        "n_wp_max": int(n_wp_max),
        "layout": lay.to_json(),
    }
    meta = dataclasses.replace(
        manifest,
        ticks={tick_name: dataclasses.replace(tl, period={plant: period.name()})},
        extra={**dict(manifest.extra), "whole_run": record},
    )
    return Bundle(f"{manifest.vessel}_whole", functions, params=bundle.params, meta=meta)  # type: ignore[attr-defined]
