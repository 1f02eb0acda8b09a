"""Run logs as MCAP files (Foxglove, PlotJuggler): one JSON topic per channel.

Layout of a file written here:

- one topic ``/gnc/<channel>`` per run-log channel, message encoding ``json``, a JSON Schema
  (``jsonschema``) per topic whose properties are the channel's components (``north``,
  ``east``, ``psi``, ...; a scalar channel: ``value``), each with its ``unit`` and ``frame``;
- the channel record's metadata: ``unit``, ``frame``, ``description``, ``components``,
  ``shape``, ``dtype`` (strings, the run log's `gnc.rt.runlog.ChannelSpec`);
- one message per sample and channel, ``log_time = publish_time = epoch_ns + round(t 1e9)``
  [ns], ``t`` the run's ``t`` channel [s] (``epoch_ns`` 0 for an exported simulation; the
  hardware loop passes the Unix time of its start so a basin run lines up with ROS bags);
- a metadata record ``gnc.runlog`` holding the run log's header (``header.json``: channel
  specs and run metadata), so `read_mcap` gives back the log exactly.

Numbers are written with Python's ``repr`` (shortest round-trip form: the float read back is
bit-identical); NaN is ``null`` and +-inf ``1e999`` / ``-1e999`` (which JSON parsers, the
browser's included, read as infinities), since JSON has no NaN.

`McapLogWriter` writes in the calling thread; `McapStream` writes from its own thread behind a
bounded queue that `append` never waits on (a full queue drops the sample and counts it).
`gnc.hardware.loop.HardwareLoop` writes ``--mcap FILE`` through `gnc.rt.log_mcap_proc` (a
writer process, so the encoding never holds the loop's interpreter lock), falling back to
`McapStream` for samples too large for one pipe write. With ``--to mcap --ros2`` the export
adds ROS 2 topics (`gnc.logexport.ros2`). Only NumPy and ``mcap`` are
used (vessel side). An MCAP file is finished (summary, index) on close; a killed writer leaves
the chunks written so far, which ``mcap recover`` restores; the crash-safe record of a run
remains the run-log directory.
"""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.reader import make_reader
from mcap.writer import Writer

from gnc.errors import ArgumentError
from gnc.rt.runlog import ChannelSpec, RunLog, channel_specs, header_bytes

__all__ = [
    "HEADER_RECORD",
    "TOPIC_PREFIX",
    "McapLogWriter",
    "McapStream",
    "channel_schema",
    "read_mcap",
    "write_mcap",
]

#: Topic of channel ``name``: ``TOPIC_PREFIX + name``.
TOPIC_PREFIX = "/gnc/"
#: Name of the metadata record holding the run log's header.
HEADER_RECORD = "gnc.runlog"
#: Name of the metadata record `McapStream` writes on close (samples written and dropped).
STREAM_RECORD = "gnc.mcap_stream"
_SCALAR_KEY = "value"

_log = logging.getLogger(__name__)


def _num(v: float) -> str:
    if math.isfinite(v):
        return repr(v)
    if math.isnan(v):
        return "null"
    return "1e999" if v > 0 else "-1e999"


def _keys(spec: ChannelSpec) -> tuple[str, ...]:
    return spec.component_names() or (_SCALAR_KEY,)


def channel_schema(spec: ChannelSpec) -> dict[str, Any]:
    """JSON Schema of the messages of ``spec``'s topic (one property per component, each with
    its unit and frame)."""
    kind = np.dtype(spec.dtype).kind
    typ: Any = {"b": "boolean", "i": "integer", "u": "integer"}.get(kind, ["number", "null"])
    props = {}
    for key, unit, frame in zip(
        _keys(spec), spec.component_units(), spec.component_frames(), strict=True
    ):
        text = f"[{unit}]" + (f" ({frame} frame)" if frame else "")
        props[key] = {"type": typ, "unit": unit, "frame": frame, "description": text}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": f"gnc.{spec.name}",
        "description": spec.description or "",
        "type": "object",
        "properties": props,
        "required": list(props),
    }


def _channel_metadata(spec: ChannelSpec) -> dict[str, str]:
    return {
        "unit": spec.unit,
        "frame": spec.frame or "",
        "description": spec.description or "",
        "components": ",".join(spec.component_names()),
        "shape": json.dumps(list(spec.shape)),
        "dtype": spec.dtype,
    }


class _Encoder:
    """One sample of a channel -> its JSON message bytes."""

    def __init__(self, spec: ChannelSpec) -> None:
        self.shape = spec.shape
        self.prefixes = [f'"{k}":' for k in _keys(spec)]
        kind = np.dtype(spec.dtype).kind
        self.fmt = (
            (lambda v: "true" if v else "false")
            if kind == "b"
            else (lambda v: str(int(v)))
            if kind in "iu"
            else (lambda v: _num(float(v)))
        )

    def __call__(self, value: Any) -> bytes:
        a = np.asarray(value)
        if a.shape != self.shape:
            raise ArgumentError(f"sample of shape {a.shape}, the channel has {self.shape}")
        flat = a.reshape(-1).tolist()
        fmt = self.fmt
        body = ",".join(p + fmt(v) for p, v in zip(self.prefixes, flat, strict=True))
        return ("{" + body + "}").encode()


def check_sample(path: Any, closed: bool, names: frozenset, values: Mapping[str, Any]) -> None:
    """Refuse a sample for a closed log or without exactly the log's channels (one line)."""
    if closed:
        raise ArgumentError(f"MCAP log {path} is closed")
    if values.keys() != names:
        raise ArgumentError(
            "append needs exactly the channels of the log; unknown "
            f"{sorted(set(values) - names)}, missing {sorted(names - set(values))}"
        )


class McapLogWriter:
    """Write run-log samples as MCAP messages (module docstring), in the calling thread.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mcap`` file (replaced if it exists).
    channels : mapping
        As for `gnc.rt.runlog.LogWriter`; must include the scalar time channel ``t`` [s].
    meta : mapping
        JSON-serialisable run metadata (stored in the ``gnc.runlog`` record).
    epoch_ns : int, optional
        Added to ``round(t 1e9)`` for the messages' log time [ns] (default 0).
    yield_gil : bool, optional
        Release the interpreter lock after every message (``time.sleep(0)``), so that a
        writer thread holds up a waking control loop by one message (tens of us) rather than
        by the interpreter's switch interval (5 ms); `McapStream` sets it.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        channels: Mapping[str, Any],
        *,
        meta: Mapping[str, Any],
        epoch_ns: int = 0,
        yield_gil: bool = False,
    ) -> None:
        self.path = Path(path)
        self.meta = dict(meta)
        self.specs = channel_specs(channels, self.meta)
        t = self.specs.get("t")
        if t is None or t.shape != ():
            raise ArgumentError("an MCAP log needs the scalar time channel 't' [s]")
        if isinstance(epoch_ns, bool) or not isinstance(epoch_ns, int | np.integer):
            raise ArgumentError(f"epoch_ns must be an int [ns], got {epoch_ns!r}")
        self.epoch_ns = int(epoch_ns)
        self._yield = bool(yield_gil)
        header = header_bytes(self.specs, self.meta)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(self.path, "wb")  # closed in close()
        self._w = Writer(self._file)
        self._w.start(profile="", library="gnc")
        self._w.add_metadata(HEADER_RECORD, {"header": header.decode()})
        self._ids: dict[str, int] = {}
        self._enc: dict[str, _Encoder] = {}
        for name, spec in self.specs.items():
            schema = json.dumps(channel_schema(spec)).encode()
            sid = self._w.register_schema(f"gnc.{name}", "jsonschema", schema)
            self._ids[name] = self._w.register_channel(
                TOPIC_PREFIX + name, "json", sid, _channel_metadata(spec)
            )
            self._enc[name] = _Encoder(spec)
        self._names = frozenset(self.specs)
        self.n_samples = 0
        self._closed = False

    def append(self, **values: Any) -> None:
        """Write one sample of every channel (keyword per channel, as `LogWriter.append`).

        Raises
        ------
        ArgumentError
            Unknown or missing channel, a sample of the wrong shape, a negative or non-finite
            log time, or the writer is closed.
        """
        check_sample(self.path, self._closed, self._names, values)
        t = float(values["t"])
        if not math.isfinite(t):
            raise ArgumentError(f"log time t must be finite, got {t}")
        stamp = self.epoch_ns + round(t * 1e9)
        if stamp < 0:
            raise ArgumentError(f"log time {stamp} ns is negative (t = {t} s)")
        seq = self.n_samples
        for name, v in values.items():
            try:
                data = self._enc[name](v)
            except ArgumentError as exc:
                raise ArgumentError(f"channel {name}: {exc}") from None
            self._w.add_message(self._ids[name], stamp, data, stamp, seq)
            if self._yield:
                time.sleep(0)
        self.n_samples += 1

    def add_channel(
        self,
        topic: str,
        *,
        schema_name: str,
        schema_encoding: str,
        schema: bytes,
        message_encoding: str,
        metadata: Mapping[str, str] | None = None,
    ) -> int:
        """Register a further topic beside the channels (e.g. a ROS 2 ``cdr`` topic with its
        ``ros2msg`` schema); returns its id for `add_message`. `read_mcap` skips it."""
        if message_encoding == "json" and topic.startswith(TOPIC_PREFIX):
            raise ArgumentError(f"topic {topic}: JSON topics under {TOPIC_PREFIX} are channels")
        sid = self._w.register_schema(schema_name, schema_encoding, schema)
        return self._w.register_channel(topic, message_encoding, sid, dict(metadata or {}))

    def add_message(
        self, channel_id: int, log_time_ns: int, data: bytes, sequence: int = 0
    ) -> None:
        """Write one message of a topic of `add_channel` (log and publish time [ns])."""
        if self._closed:
            raise ArgumentError(f"MCAP log {self.path} is closed")
        self._w.add_message(channel_id, int(log_time_ns), data, int(log_time_ns), sequence)

    def close(self, extra: Mapping[str, Mapping[str, str]] | None = None) -> None:
        """Finish the file (``extra``: further metadata records, name -> string mapping).
        Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            for name, rec in (extra or {}).items():
                self._w.add_metadata(name, dict(rec))
            self._w.finish()
        finally:
            self._file.close()

    def __enter__(self) -> McapLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_mcap(
    log: RunLog,
    path: str | os.PathLike[str],
    *,
    epoch_ns: int | None = None,
    extra: Callable[[McapLogWriter, int], None] | None = None,
) -> Path:
    """Write a whole run log as MCAP; returns the path.

    Parameters
    ----------
    log : RunLog
        Must have the scalar channel ``t`` [s].
    path : str or os.PathLike
        The ``.mcap`` file (replaced).
    epoch_ns : int, optional
        Added to each sample's ``round(t 1e9)`` for its log time [ns]; default the log's
        ``meta["t0_unix_ns"]`` (the hardware loop records the Unix time of its tick 0), else 0.
    extra : callable, optional
        ``extra(writer, epoch_ns)`` adds further topics (`McapLogWriter.add_channel`) before
        the file is finished, e.g. `gnc.logexport.ros2.add_ros2_topics`.
    """
    if epoch_ns is None:
        epoch_ns = int(log.meta.get("t0_unix_ns", 0))
    with McapLogWriter(path, dict(log.channels), meta=dict(log.meta), epoch_ns=epoch_ns) as w:
        names = list(log.channels)
        cols = [log[n] for n in names]
        for i in range(len(log)):
            w.append(**{n: c[i] for n, c in zip(names, cols, strict=True)})
        if extra is not None:
            extra(w, epoch_ns)
    return Path(path)


def _decode(v: Any) -> Any:
    return math.nan if v is None else v


def read_mcap(path: str | os.PathLike[str]) -> RunLog:
    """Read an MCAP file written by `McapLogWriter` (or `write_mcap`) back into a run log.

    Raises
    ------
    ArgumentError
        The file has no ``gnc.runlog`` record, or a topic does not match its channel.
    """
    p = Path(path)
    with open(p, "rb") as f:
        reader = make_reader(f)
        header = None
        for rec in reader.iter_metadata():
            if rec.name == HEADER_RECORD:
                header = json.loads(rec.metadata["header"])
        if header is None or header.get("format") != "gnc.rt.runlog":
            raise ArgumentError(f"{p} is not an MCAP file of a gnc run log (no {HEADER_RECORD})")
        specs = {n: ChannelSpec.from_json(n, c) for n, c in header["channels"].items()}
        rows: dict[str, list[list[Any]]] = {n: [] for n in specs}
        keys = {n: _keys(s) for n, s in specs.items()}
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.message_encoding != "json" or not channel.topic.startswith(TOPIC_PREFIX):
                continue  # a further topic (ROS 2, ...), not a channel of the log
            name = channel.topic.removeprefix(TOPIC_PREFIX)
            if name not in specs:
                raise ArgumentError(f"{p}: topic {channel.topic} is not a channel of the log")
            doc = json.loads(message.data)
            rows[name].append([_decode(doc[k]) for k in keys[name]])
    lengths = {len(r) for r in rows.values()}
    if len(lengths) > 1:
        raise ArgumentError(f"{p}: topics hold different sample counts {sorted(lengths)}")
    data = {
        n: np.array(rows[n], dtype=s.dtype).reshape((len(rows[n]), *s.shape))
        for n, s in specs.items()
    }
    return RunLog(channels=specs, data=data, meta=header.get("meta", {}), complete=True)


_STOP = object()


class McapStream:
    """An `McapLogWriter` fed through a bounded queue from its own thread.

    `append` copies the sample and puts it on the queue without waiting; when the queue is
    full (the writer fell ``queue_size`` samples behind) the sample is dropped and counted
    (``n_dropped``). `close` drains the queue, records ``n_written`` / ``n_dropped`` in the
    ``gnc.mcap_stream`` metadata record and finishes the file. An error in the writer thread
    (e.g. a sample of the wrong shape) is raised by the next `append` or by `close`.

    Parameters
    ----------
    path, channels, meta, epoch_ns
        As for `McapLogWriter` (opened in the constructor, so a bad channel set fails at once).
    queue_size : int, optional
        Samples the queue holds (default 4096: 80 s at 50 Hz).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        channels: Mapping[str, Any],
        *,
        meta: Mapping[str, Any],
        epoch_ns: int = 0,
        queue_size: int = 4096,
    ) -> None:
        if isinstance(queue_size, bool) or not isinstance(queue_size, int) or queue_size < 1:
            raise ArgumentError(f"queue_size must be a positive int, got {queue_size!r}")
        self.writer = McapLogWriter(path, channels, meta=meta, epoch_ns=epoch_ns, yield_gil=True)
        self.path = self.writer.path
        self._q: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
        self.n_dropped = 0
        self.n_queued = 0
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._work, name="gnc-mcap", daemon=True)
        self._thread.start()

    @property
    def n_written(self) -> int:
        """Samples the writer thread has written so far."""
        return self.writer.n_samples

    def append(self, **values: Any) -> None:
        """Queue one sample (copied); never waits. Raises a writer-thread error, if any."""
        if self._error is not None:
            raise ArgumentError(f"MCAP writer {self.path} failed: {self._error}")
        if self._closed:
            raise ArgumentError(f"MCAP log {self.path} is closed")
        sample = {k: np.array(v) for k, v in values.items()}
        try:
            self._q.put_nowait(sample)
        except queue.Full:
            self.n_dropped += 1
            return
        self.n_queued += 1

    def _work(self) -> None:
        while True:
            item = self._q.get()
            if item is _STOP:
                return
            if self._error is not None:
                continue
            try:
                self.writer.append(**item)
            except Exception as exc:  # kept and raised in the loop's thread
                _log.error("MCAP writer %s failed: %s", self.path, exc)
                self._error = exc

    def close(self) -> None:
        """Drain the queue, write the counts and finish the file. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._q.put(_STOP)
        self._thread.join()
        counts = {"n_written": str(self.writer.n_samples), "n_dropped": str(self.n_dropped)}
        self.writer.close({STREAM_RECORD: counts})
        if self._error is not None:
            raise ArgumentError(f"MCAP writer {self.path} failed: {self._error}")
