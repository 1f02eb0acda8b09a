"""``gnc view [LOG]``: the live view's web page for a run log (replay), in the browser.

``gnc view out/run.npz`` serves the page on http://127.0.0.1:8765/ until Ctrl-C (play, pause,
speed, time slider); without LOG it replays the newest run log under ``runs/`` (the hardware
loop's default log folder). ``--screenshot FILE`` renders the page in headless Chromium
instead (at ``--at`` seconds, default the end of the run) and exits. Live runs are viewed
with ``gnc verify ... --view`` and ``gnc hardware run ... --view`` (`add_view_arguments`).
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from pathlib import Path
from typing import Any

from gnc.cli._args import nonnegative_float, port_number
from gnc.errors import ArgumentError

__all__ = [
    "HardwareView",
    "add_view_arguments",
    "newest_log",
    "open_view",
    "register",
    "run_viewed",
]

log = logging.getLogger(__name__)

#: Default port of the page.
DEFAULT_PORT = 8765




def add_view_arguments(
    p: argparse.ArgumentParser, *, live: bool = True, pace: bool = False
) -> None:
    """``--host``, ``--port``; for live runs ``--view`` and ``--view-hold``; for simulated
    runs (``pace``) ``--view-speed``."""
    g = p.add_argument_group("live view (gnc view)")
    if live:
        g.add_argument(
            "--view", action="store_true", help="serve the live view of the run in the browser"
        )
        g.add_argument(
            "--view-hold",
            type=nonnegative_float,
            default=0.0,
            metavar="SECONDS",
            help="keep serving this long after the run (the open page keeps the run anyway)",
        )
    if pace:
        g.add_argument(
            "--view-speed",
            type=_speed,
            default=1.0,
            metavar="X",
            help="with --view: simulated time runs X times real time (default 1; inf: unpaced)",
        )
    g.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface of the view's web server (default: loopback only)",
    )
    g.add_argument(
        "--port",
        type=port_number,
        default=DEFAULT_PORT,
        help=f"port of the view's web server (default {DEFAULT_PORT}; 0: any)",
    )


def open_view(args: argparse.Namespace, *, port: int | None = None, quiet: bool = False) -> Any:
    """Start the view server on ``args.host`` and ``port`` (default ``args.port``); prints its
    address unless ``quiet``."""
    from gnc.view.server import ViewServer

    server = ViewServer(host=args.host, port=args.port if port is None else port)
    url = server.start()
    if not quiet:
        print(f"gnc view: {url}", flush=True)
    return server


def _speed(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not v > 0.0:
        raise argparse.ArgumentTypeError(f"must be positive (inf: unpaced), got {text!r}")
    return v


def _hold(server: Any, seconds: float) -> None:
    """Serve ``seconds`` more (Ctrl-C ends it early), then stop the server."""
    try:
        if seconds > 0.0:
            if threading.current_thread() is threading.main_thread():
                # the run's own handlers (gnc hardware run) only set a stop flag
                signal.signal(signal.SIGINT, signal.default_int_handler)
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
            print(f"gnc view: serving the finished run {seconds:g} s more (Ctrl-C to stop)")
            time.sleep(seconds)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()


def run_viewed(args: argparse.Namespace, scenario: Any, *, mpc: Any = None) -> Any:
    """``gnc verify ... --view``: run ``scenario`` (`gnc.sim.loop.run`) with the live view
    attached (`gnc.view.feed.SimTap`, paced to ``--view-speed``); returns the `RunResult`."""
    from gnc.sim.loop import run
    from gnc.sim.verify import load_backend
    from gnc.view.feed import SimTap
    from gnc.view.panel import metric_panel

    rt = load_backend(scenario, args.backend, gains=args.gains, mpc=mpc)
    tap = SimTap(rt, scenario, speed=args.view_speed)
    server = open_view(args)
    try:
        server.attach(tap)
        result = run(scenario, rt, progress=True, on_tick=tap)
        server.finish(metric_panel(result.metrics, vessel=scenario.vessel))
        print(f"gnc view: {server.n_rows} frames streamed, {server.dropped} dropped")
    except BaseException:
        server.stop()
        raise
    _hold(server, args.view_hold)
    return result


class HardwareView:
    """``gnc hardware run ... --view``: the `gnc.view.feed.HardwareTap` hook and its server."""

    def __init__(self, args: argparse.Namespace, meta: dict[str, Any]) -> None:
        from gnc.view.feed import HardwareTap

        self.tap = HardwareTap(args.vessel, meta=meta)
        self.server = open_view(args)
        self.server.attach(self.tap)
        self.hold_s = float(args.view_hold)

    def finish(self, log_path: Path | None) -> None:
        """The loop ended: the metrics of its log (if any) to the page, then stop serving."""
        panel = None
        if log_path is not None and (Path(log_path) / "header.json").is_file():
            from gnc.rt.runlog import RunLog
            from gnc.view.replay import scene_of_log

            panel = scene_of_log(RunLog.load(log_path))[0].metrics
        self.server.finish(panel)
        print(f"gnc view: {self.server.n_rows} frames streamed, {self.server.dropped} dropped")
        _hold(self.server, self.hold_s)


def newest_log(folder: Path) -> Path:
    """The most recently written run log (directory or ``.npz``) in ``folder``."""
    if not folder.is_dir():
        raise ArgumentError(f"no LOG given and no folder {folder}/ with run logs")
    logs = [p for p in folder.iterdir() if (p / "header.json").is_file() or p.suffix == ".npz"]
    if not logs:
        raise ArgumentError(f"no LOG given and {folder}/ holds no run log")
    return max(logs, key=lambda p: p.stat().st_mtime)


def _view(args: argparse.Namespace) -> int:
    from gnc.view.replay import replay_of

    path = Path(args.log) if args.log else newest_log(Path("runs"))
    scene, rows = replay_of(path)
    if args.screenshot:
        from gnc.view.screenshot import screenshot

        server = open_view(args, port=0 if args.port == DEFAULT_PORT else args.port, quiet=True)
        try:
            server.show(scene, rows)
            t = "end" if args.at is None else f"{args.at:g}"
            out = screenshot(f"{server.url}?t={t}&play=0", Path(args.screenshot), size=args.size)
        finally:
            server.stop()
        print(f"wrote {out} ({path}, {len(rows)} frames)")
        return 0
    server = open_view(args, quiet=True)
    server.show(scene, rows)
    print(f"gnc view: {server.url} ({path}, {len(rows)} frames); Ctrl-C to stop", flush=True)
    try:
        deadline = None if args.exit_after is None else time.monotonic() + args.exit_after
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    except KeyboardInterrupt:  # Ctrl-C is how a viewer is stopped
        pass
    finally:
        server.stop()
    return 0


def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = (0, 0)
    if not sep or min(size) < 200 or max(size) > 7680:
        raise argparse.ArgumentTypeError(f"must be WIDTHxHEIGHT (200..7680), got {text!r}")
    return size


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``view`` sub-command."""
    p = sub.add_parser("view", help="the live view of a run log in the browser (replay)")
    p.add_argument(
        "log",
        nargs="?",
        default=None,
        help="run log (.npz or log folder); default: the newest under runs/",
    )
    add_view_arguments(p, live=False)
    p.add_argument(
        "--screenshot",
        metavar="FILE",
        help="render the page to this PNG in headless Chromium and exit",
    )
    p.add_argument(
        "--at",
        type=nonnegative_float,
        default=None,
        help="run time of the screenshot [s] (default: the end of the run)",
    )
    p.add_argument(
        "--size",
        type=_size,
        default=(1920, 1080),
        metavar="WxH",
        help="screenshot size in pixels (default 1920x1080)",
    )
    p.add_argument(
        "--exit-after",
        type=nonnegative_float,
        default=None,
        metavar="SECONDS",
        help="stop serving after this many seconds (default: until Ctrl-C)",
    )
    p.set_defaults(func=_view)
