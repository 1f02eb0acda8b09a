"""The live view: a local web page of the basin, the vessel, its references and thrust.

`gnc.view.server.ViewServer` serves the page (``gnc/view/static``, plain canvas JavaScript,
no CDN) and streams frame rows (`gnc.view.scene`) from a live source (`gnc.view.feed.SimTap`
for the simulation harness, `gnc.view.feed.HardwareTap` for the hardware loop) or a whole run
log (`gnc.view.replay.replay_of`). NumPy and ``websockets`` only (the ``view`` extra), so it
runs on the vessel too. ``gnc view LOG`` is the command.
"""

from __future__ import annotations

from gnc.view.feed import HardwareTap, LiveFeed, SimTap
from gnc.view.replay import replay_of, scene_of_log
from gnc.view.scene import Scene, frame_rows, vessel_mark
from gnc.view.server import ViewServer

__all__ = [
    "HardwareTap",
    "LiveFeed",
    "Scene",
    "SimTap",
    "ViewServer",
    "frame_rows",
    "replay_of",
    "scene_of_log",
    "vessel_mark",
]
