"""Packed layouts of the compiled whole run: one home for the generator and the reader.

The whole run (`gnc.whole_run`, `gnc.whole_run_mission`, design side: CasADi) packs its
state, series and outputs as named blocks, and the mission's leg table and state as fixed
rows; `gnc.sim.batch` (run-time side: NumPy only) fills and reads them. These are plain data,
so both sides import them from here and neither keeps a copy.

Mission state ``m`` (`MSTATE` + ``L`` legs): ``[leg, t0, started, segment, inside, t_inside,
reset, kind]`` then one ``passed`` flag per leg. References ``refs`` (`REF_NAMES`, 15 rows):
``mode``, ``eta_r`` [m, m, rad] (3), ``nu_d`` [m/s, m/s, rad/s] (3), ``nu_d_dot`` (3),
``wp_from`` [m] NED (2), ``wp_to`` [m] NED (2), ``U_d`` [m/s] (1).
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "LEG_KIND_CODE",
    "LEG_ROWS_FIXED",
    "MISSION_OUTPUTS",
    "MSTATE",
    "MSTATE_INDEX",
    "REF_NAMES",
    "block_offsets",
    "leg_rows",
]

#: Kind codes of row 0 of the leg table.
LEG_KIND_CODE = {"dp": 0, "velocity": 1, "path": 2}
#: Rows of the leg table before the waypoints.
LEG_ROWS_FIXED = 10
#: Scalars of the mission state before the per-leg ``passed`` flags.
MSTATE = ("leg", "t0", "started", "segment", "inside", "t_inside", "reset", "kind")
#: Index of each scalar of `MSTATE` in the mission state.
MSTATE_INDEX = {name: i for i, name in enumerate(MSTATE)}
#: The tick reference ports the mission sets, in the order of ``refs``.
REF_NAMES = (("mode", 1), ("eta_r", 3), ("nu_d", 3), ("nu_d_dot", 3), ("wp_from", 2),
             ("wp_to", 2), ("U_d", 1))  # fmt: skip
#: The whole run's per-period mission outputs (name, size), in order: the leg's kind code,
#: the mode, the leg index after the update, then the references the log keeps.
MISSION_OUTPUTS = (("kind", 1), ("mode", 1), ("leg", 1), ("eta_r", 3), ("nu_d_dot", 3),
                   ("wp_from", 2), ("wp_to", 2), ("U_d", 1))  # fmt: skip


def leg_rows(n_wp_max: int) -> int:
    """Rows of the leg table for up to ``n_wp_max`` waypoints per path leg."""
    return LEG_ROWS_FIXED + 2 * int(n_wp_max)


def block_offsets(blocks: Iterable[tuple[str, int]]) -> dict[str, slice]:
    """``{name: slice}`` of packed ``(name, size)`` blocks, in order.

    Examples
    --------
    >>> block_offsets([("a", 2), ("b", 3)])
    {'a': slice(0, 2, None), 'b': slice(2, 5, None)}
    """
    out, off = {}, 0
    for name, size in blocks:
        out[name] = slice(off, off + int(size))
        off += int(size)
    return out
