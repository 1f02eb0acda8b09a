"""The results folder of a campaign: resumable journal, Parquet table, kept logs.

Layout of ``DIR``:

- ``campaign.json``: the campaign (`CampaignSpec.to_dict`) and its fingerprint; a folder
  belongs to one campaign (a different one is refused);
- ``journal.jsonl``: one JSON line per finished run, appended and ``fsync``'d as the run
  finishes (a single ``write`` of the whole line). A line cut short by a kill (no newline or
  invalid JSON) is a run that did not finish: it is ignored and the run is done again; every
  complete line is a run never done twice;
- ``results.parquet``: the journal compacted into one table (one row per run), rewritten
  atomically (temporary file, then ``os.replace``) at the end of every campaign session;
- ``logs/run-<id>.npz``: run logs (`gnc.rt.runlog.RunLog`), the worst k by default.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from gnc.errors import ArgumentError

__all__ = ["CampaignStore"]

JOURNAL = "journal.jsonl"
RESULTS = "results.parquet"
CAMPAIGN = "campaign.json"


class CampaignStore:
    """The results folder of one campaign (module docstring for its files).

    Parameters
    ----------
    root : path
        The folder (created if missing).
    """

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)

    @property
    def journal(self) -> Path:
        """The append-only journal of finished runs."""
        return self.root / JOURNAL

    @property
    def results(self) -> Path:
        """The Parquet table."""
        return self.root / RESULTS

    @property
    def logs(self) -> Path:
        """The folder of kept run logs."""
        return self.root / "logs"

    def log_path(self, run_id: int) -> Path:
        """Where the log of run ``run_id`` is kept."""
        return self.logs / f"run-{int(run_id):06d}.npz"

    def open(self, campaign: dict[str, Any], fingerprint: str) -> None:
        """Create the folder for a campaign, or check that it holds this campaign.

        Raises
        ------
        gnc.errors.ArgumentError
            The folder holds the results of a different campaign.
        """
        self.root.mkdir(parents=True, exist_ok=True)
        path = self.root / CAMPAIGN
        if path.exists():
            have = json.loads(path.read_text()).get("fingerprint")
            if have != fingerprint:
                raise ArgumentError(
                    f"{self.root} holds the results of another campaign (fingerprint "
                    f"{str(have)[:12]}, this one {fingerprint[:12]}): choose another --out"
                )
            return
        doc = json.dumps({"fingerprint": fingerprint, "campaign": campaign}, indent=1)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(doc)
        os.replace(tmp, path)

    def campaign(self) -> dict[str, Any]:
        """The stored campaign (`CampaignSpec.to_dict`)."""
        path = self.root / CAMPAIGN
        if not path.exists():
            raise ArgumentError(f"{self.root} is not a campaign folder (no {CAMPAIGN})")
        return json.loads(path.read_text())["campaign"]

    def rows(self) -> list[dict[str, Any]]:
        """Every finished run's row, in journal order (first occurrence of a run id)."""
        if not self.journal.exists():
            return []
        out, seen = [], set()
        with open(self.journal, "rb") as fh:
            for raw in fh:
                if not raw.endswith(b"\n"):
                    break  # cut short by a kill: the run did not finish
                try:
                    row = json.loads(raw)
                except ValueError:
                    continue
                if row["run_id"] not in seen:
                    seen.add(row["run_id"])
                    out.append(row)
        return out

    def done(self) -> set[int]:
        """Run ids already finished."""
        return {int(r["run_id"]) for r in self.rows()}

    def append(self, row: dict[str, Any]) -> None:
        """Journal one finished run (durable when this returns)."""
        line = json.dumps(row, allow_nan=True, separators=(",", ":")) + "\n"
        fd = os.open(self.journal, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            self._repair(fd)
            os.write(fd, line.encode())
            os.fsync(fd)
        finally:
            os.close(fd)

    def _repair(self, fd: int) -> None:
        """End a line cut short by a kill, so the next row starts on its own line."""
        size = os.fstat(fd).st_size
        if size:
            with open(self.journal, "rb") as fh:
                fh.seek(size - 1)
                if fh.read(1) != b"\n":
                    os.write(fd, b"\n")

    def compact(self) -> Path:
        """Write ``results.parquet`` from the journal (atomically); return its path."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = self.rows()
        keys: dict[str, None] = {}
        for r in rows:
            keys.update(dict.fromkeys(r))
        table = pa.table({k: [r.get(k) for r in rows] for k in keys})
        tmp = self.results.with_suffix(".parquet.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, self.results)
        return self.results

    def table(self) -> Any:
        """The results as a `pyarrow.Table` (compacting the journal first if it is newer)."""
        import pyarrow.parquet as pq

        if not self.results.exists() or (
            self.journal.exists() and self.journal.stat().st_mtime > self.results.stat().st_mtime
        ):
            self.compact()
        return pq.read_table(self.results)
