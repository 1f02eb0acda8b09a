"""A PNG of the live view's page, rendered by headless Chromium (``chromium --screenshot``).

The browser is the system's (Debian package ``chromium``; ``$GNC_CHROMIUM`` names another
binary). ``--virtual-time-budget`` lets the page fetch its data and draw before the capture.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from gnc.errors import DependencyError

__all__ = ["chromium_binary", "screenshot"]

_CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def chromium_binary() -> str:
    """Path of a Chromium binary (``$GNC_CHROMIUM``, else the first on ``PATH``)."""
    env = os.environ.get("GNC_CHROMIUM")
    if env:
        return env
    for name in _CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    raise DependencyError(
        "gnc view --screenshot needs Chromium (apt-get install chromium) or $GNC_CHROMIUM"
    )


def screenshot(
    url: str, out: Path, *, size: tuple[int, int] = (1920, 1080), budget_ms: int = 8000
) -> Path:
    """Render ``url`` at ``size`` (width, height) [px] into the PNG ``out``; returns ``out``.

    Raises
    ------
    DependencyError
        No Chromium, or it did not write the file.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="gnc-view-chromium-") as profile:
        cmd = [
            chromium_binary(), "--headless", "--no-sandbox", "--disable-gpu",
            "--hide-scrollbars", "--no-first-run", "--disable-extensions",
            f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={int(budget_ms)}", f"--screenshot={out.resolve()}", url,
        ]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    if proc.returncode != 0 or not out.is_file():
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        raise DependencyError(f"chromium did not write {out}: {tail[0]}")
    return out
