"""``gnc log export LOG --to mcap|parquet|csv [--out FILE]``: a run log in the field's formats.

``LOG`` is a run-log directory (the hardware loop's, the virtual vessel's) or a single-file
``.npz`` log (``gnc verify ... --out run.npz``); the output defaults to ``LOG`` with the
format's suffix. Channels without unit/frame metadata (logs written before it existed) are
named in one note on stderr. Works on a vessel install for MCAP (the ``vessel`` extra has
``mcap``) and CSV; Parquet needs pyarrow, ``--ros2`` (ROS 2 odometry, ``/tf`` and wrench topics
in the MCAP file, `gnc.logexport.ros2`) cyclonedds.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gnc.errors import ArgumentError
from gnc.logexport import FORMATS, default_output, export_log, load_log

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``log`` sub-command (``log export``)."""
    p = sub.add_parser("log", help="run logs: export to MCAP, Parquet or CSV")
    actions = p.add_subparsers(dest="log_command", required=True, metavar="ACTION")
    e = actions.add_parser(
        "export",
        help="write a run log as MCAP (Foxglove, PlotJuggler), Parquet (pandas, xarray) or CSV",
    )
    e.add_argument("log", help="run-log directory, .npz log, or an .mcap / .parquet export")
    e.add_argument("--to", required=True, choices=sorted(FORMATS), help="output format")
    e.add_argument("--out", help="output file (default: LOG with the format's suffix)")
    e.add_argument(
        "--ros2",
        action="store_true",
        help="MCAP: also ROS 2 odometry, /tf and wrench topics (needs the dds extra)",
    )
    e.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    log = load_log(args.log)
    note = log.metadata_note()
    if note:
        print(f"gnc log export: note: {note}", file=sys.stderr)
    out = args.out or default_output(args.log, args.to)
    if Path(out).resolve() == Path(args.log).resolve():
        raise ArgumentError(f"--out {out} is the log itself")
    out = export_log(log, args.to, out, ros2=args.ros2)
    print(f"wrote {out} ({len(log)} samples, {len(log.channels)} channels, {args.to})")
    return 0
