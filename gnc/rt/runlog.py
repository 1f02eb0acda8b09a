"""The run-log format shared by the simulation harness and the hardware loop.

A run log is a directory::

    <path>/
        header.json          channels (shape per sample, unit, dtype, frame, description,
                             component names) and free-form meta
        chunk_000000.npz     samples 0 .. n0-1 of every channel (one array per channel)
        chunk_000001.npz     the next flush
        ...
        closed.json          written by `LogWriter.close`: total sample count

Every file is written atomically (temporary file, ``fsync``, ``os.replace``, ``fsync`` of the
directory), so a process killed at any instant leaves a log whose complete chunks load; it
loses at most the samples appended since the last flush. `RunLog.load` reads a closed log and a
crashed, partially flushed one alike (``log.complete`` tells which).

Each channel carries structured metadata: ``unit`` (one unit, or one per component, in the
grammar of `gnc.rt.log_channels.parse_unit`), ``frame`` (``NED``, ``body``, ``path``,
``none``; one or one per component), ``description`` and the component names. A channel whose
name is in the registry `gnc.rt.log_channels.REGISTRY` gets them when the log is written (a
unit the writer gives is kept if it parses; free text is replaced by the registry's unit). A
log written before the metadata existed still loads: its channels have ``frame`` and
``description`` None, and `RunLog.metadata_note` names them.

Only NumPy and the standard library are used, so the same code runs on the vessel.

Examples
--------
>>> import tempfile, os
>>> d = tempfile.mkdtemp()
>>> chans = {"t": ((), "s"), "x": ((6,), "m, m, rad, m/s, m/s, rad/s")}
>>> with LogWriter(os.path.join(d, "run"), chans, meta={"scenario": "demo"}) as w:
...     for k in range(3):
...         w.append(t=0.1 * k, x=np.full(6, k))
>>> log = RunLog.load(os.path.join(d, "run"))
>>> len(log), log["x"].shape, log.units["t"], log.meta["scenario"]
(3, (3, 6), 's', 'demo')
>>> log.channels["x"].frame, log.channels["x"].component_names()[:3]
('NED, NED, NED, body, body, body', ('north', 'east', 'psi'))
"""

from __future__ import annotations

import io
import json
import os
import re
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, DimensionError, check_positive, check_shape
from gnc.rt.log_channels import FRAMES, lookup, split_list, unit_is_valid

__all__ = [
    "FORMAT_VERSION",
    "ChannelSpec",
    "LogWriter",
    "RunLog",
    "channel_specs",
    "describe",
    "header_bytes",
]

#: Version of the on-disk layout written into ``header.json``.
FORMAT_VERSION = 1

_HEADER = "header.json"
_CLOSED = "closed.json"
_NPZ_HEADER = "__header__"
_CHUNK_RE = re.compile(r"^chunk_(\d{6})\.npz$")


@dataclass(frozen=True)
class ChannelSpec:
    """One logged channel: per-sample shape, unit string, dtype and structured metadata.

    ``frame``, ``description`` and ``components`` are None where the log does not describe the
    channel (an old log, or a channel outside the registry); ``components`` names the
    entries of a 1-D sample (None: indices).
    """

    name: str
    shape: tuple[int, ...]
    unit: str
    dtype: str = "float64"
    frame: str | None = None
    description: str | None = None
    components: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ArgumentError(f"channel name must be an identifier, got {self.name!r}")
        try:
            shape = tuple(int(s) for s in self.shape)
        except (TypeError, ValueError) as exc:
            raise ArgumentError(
                f"channel {self.name}: shape must be a tuple of ints, got {self.shape!r}"
            ) from exc
        if any(s < 0 for s in shape):
            raise ArgumentError(f"channel {self.name}: shape must be non-negative, got {shape}")
        object.__setattr__(self, "shape", shape)
        if not isinstance(self.unit, str):
            raise ArgumentError(f"channel {self.name}: unit must be a string, got {self.unit!r}")
        try:
            dt = np.dtype(self.dtype)
        except TypeError as exc:
            raise ArgumentError(f"channel {self.name}: unknown dtype {self.dtype!r}") from exc
        if dt.kind not in "biuf":
            raise ArgumentError(
                f"channel {self.name}: dtype must be bool, integer or float, got {self.dtype!r}"
            )
        object.__setattr__(self, "dtype", dt.name)
        n = self.size
        if self.frame is not None:
            frames = split_list(self.frame, n)
            if frames is None or any(f not in FRAMES for f in frames):
                raise ArgumentError(
                    f"channel {self.name}: frame must be one of {', '.join(FRAMES)} "
                    f"(or one per component), got {self.frame!r}"
                )
        if self.components is not None:
            comps = tuple(str(c) for c in self.components)
            if len(shape) != 1 or len(comps) != n or len(set(comps)) != n:
                raise ArgumentError(
                    f"channel {self.name}: components must name each of the {n} entries of a "
                    f"1-D sample once, got {comps!r}"
                )
            if not all(c.isidentifier() for c in comps):
                raise ArgumentError(f"channel {self.name}: component names must be identifiers")
            object.__setattr__(self, "components", comps)

    @property
    def size(self) -> int:
        """Number of scalar entries of one sample (1 for a scalar)."""
        return int(np.prod(self.shape, dtype=np.int64)) if self.shape else 1

    @property
    def described(self) -> bool:
        """True if the channel has a frame, a description and a parseable unit per entry."""
        units = split_list(self.unit, self.size)
        return (
            self.frame is not None
            and self.description is not None
            and units is not None
            and all(unit_is_valid(u) for u in units)
        )

    def component_names(self) -> tuple[str, ...]:
        """Name of each scalar entry of a sample, C order: the ``components``, else the index
        (``"0"``, ``"1"``, ...; ``"0_1"`` for a 2-D sample); ``()`` for a scalar."""
        if not self.shape:
            return ()
        if self.components is not None:
            return self.components
        return tuple("_".join(str(i) for i in idx) for idx in np.ndindex(*self.shape))

    def component_units(self) -> tuple[str, ...]:
        """Unit of each scalar entry (the unit string repeated when it does not split into one
        per entry)."""
        return split_list(self.unit, self.size) or (self.unit,) * self.size

    def component_frames(self) -> tuple[str, ...]:
        """Frame of each scalar entry (``""`` where the channel has no frame)."""
        if self.frame is None:
            return ("",) * self.size
        return split_list(self.frame, self.size) or (self.frame,) * self.size

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {"shape": list(self.shape), "unit": self.unit, "dtype": self.dtype}
        if self.frame is not None:
            doc["frame"] = self.frame
        if self.description is not None:
            doc["description"] = self.description
        if self.components is not None:
            doc["components"] = list(self.components)
        return doc

    @classmethod
    def from_json(cls, name: str, doc: Mapping[str, Any]) -> ChannelSpec:
        """The spec of ``header.json``'s entry ``doc`` (the metadata keys are optional)."""
        comps = doc.get("components")
        return cls(
            name,
            tuple(doc["shape"]),
            doc["unit"],
            doc["dtype"],
            frame=doc.get("frame"),
            description=doc.get("description"),
            components=None if comps is None else tuple(comps),
        )


def describe(spec: ChannelSpec, meta: Mapping[str, Any] | None = None) -> ChannelSpec:
    """``spec`` with the registry's frame, description and components attached (and the
    registry's unit where the spec's own does not parse); unchanged if it already has a
    frame or its name and shape are not in `gnc.rt.log_channels.REGISTRY`."""
    if spec.frame is not None:
        return spec
    d = lookup(spec.name, spec.shape, meta)
    if d is None:
        return spec
    own = split_list(spec.unit, spec.size)
    keep = own is not None and all(unit_is_valid(u) for u in own)
    return replace(
        spec,
        unit=spec.unit if keep else d.unit,
        frame=d.frame,
        description=d.description,
        components=d.components or None,
    )


def channel_specs(channels: Mapping[str, Any], meta: Mapping[str, Any]) -> dict[str, ChannelSpec]:
    """Normalise ``{name: (shape, unit[, dtype])}`` (or `ChannelSpec`) into specs described by
    the registry (`describe`; ``meta`` names the components, e.g. ``thrusters``).

    Raises
    ------
    ArgumentError
        Not a non-empty mapping, or a malformed spec.
    """
    if not isinstance(channels, Mapping) or not channels:
        raise ArgumentError(f"channels must be a non-empty mapping, got {channels!r}")
    out: dict[str, ChannelSpec] = {}
    for name, spec in channels.items():
        if isinstance(spec, ChannelSpec):
            out[name] = describe(replace(spec, name=name), meta)
            continue
        if not isinstance(spec, tuple | list) or len(spec) not in (2, 3):
            raise ArgumentError(
                f"channel {name}: spec must be (shape, unit) or (shape, unit, dtype), got {spec!r}"
            )
        shape = (spec[0],) if isinstance(spec[0], int) else spec[0]
        out[name] = describe(ChannelSpec(name, shape, *spec[1:]), meta)
    return out


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: Path, data: bytes, *, durable: bool) -> None:
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            if durable:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    if durable:
        _fsync_dir(path.parent)


def _npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def header_bytes(specs: Mapping[str, ChannelSpec], meta: Mapping[str, Any]) -> bytes:
    """The JSON of ``header.json``: format, version, channel specs and run metadata.

    Raises
    ------
    ArgumentError
        ``meta`` is not JSON-serialisable.
    """
    doc = {
        "format": "gnc.rt.runlog",
        "version": FORMAT_VERSION,
        "channels": {n: s.to_json() for n, s in specs.items()},
        "meta": dict(meta),
    }
    try:
        return json.dumps(doc, indent=1, sort_keys=False).encode()
    except TypeError as exc:
        raise ArgumentError(f"meta must be JSON-serialisable: {exc}") from exc


def _prepare_dir(path: Path, *, overwrite: bool) -> None:
    if path.exists():
        if not path.is_dir():
            raise ArgumentError(f"log path {path} exists and is not a directory")
        existing = [p for p in path.iterdir()]
        if existing and not overwrite:
            raise ArgumentError(f"log directory {path} is not empty (pass overwrite=True)")
        for p in existing:
            if p.name == _HEADER or p.name == _CLOSED or _CHUNK_RE.match(p.name):
                p.unlink()
            elif p.name.startswith(".") and p.name.endswith(".tmp"):
                p.unlink()
            else:
                raise ArgumentError(f"log directory {path} holds a foreign file {p.name}")
    path.mkdir(parents=True, exist_ok=True)


class LogWriter:
    """Append samples tick by tick into a preallocated buffer, flushed in durable chunks.

    Parameters
    ----------
    path : str or os.PathLike
        Log directory (created; must be empty or absent unless ``overwrite``).
    channels : mapping
        ``{name: (shape, unit)}``, ``{name: (shape, unit, dtype)}`` or `ChannelSpec`; ``shape``
        is the shape of one sample (``()`` for a scalar), ``unit`` a unit string (e.g.
        ``"N"``, ``"m, m, rad"``), ``dtype`` bool / int / float (default ``float64``). Channels
        named in `gnc.rt.log_channels.REGISTRY` get its frame, description and components.
    meta : mapping
        JSON-serialisable run metadata (scenario, vessel, bundle manifest hash, ...).
    flush_every : int, optional
        Samples per chunk; the buffer is written to disk when it is full (default 500).
    durable : bool, optional
        ``fsync`` each chunk (default True). A killed process then loses at most the samples
        since the last flush; an OS crash too.
    overwrite : bool, optional
        Replace an existing log in ``path``.

    Notes
    -----
    `append` takes every channel by keyword, checks names and shapes and copies the values
    into the buffer: no allocation per tick besides that copy.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        channels: Mapping[str, Any],
        *,
        meta: Mapping[str, Any],
        flush_every: int = 500,
        durable: bool = True,
        overwrite: bool = False,
    ) -> None:
        self.path = Path(path)
        self.meta = dict(meta)
        self.specs = channel_specs(channels, self.meta)
        if isinstance(flush_every, bool) or not isinstance(flush_every, int | np.integer):
            raise ArgumentError(f"flush_every must be a positive int, got {flush_every!r}")
        check_positive("flush_every", flush_every)
        self.flush_every = int(flush_every)
        self.durable = bool(durable)
        header = header_bytes(self.specs, self.meta)
        _prepare_dir(self.path, overwrite=overwrite)
        _atomic_write(self.path / _HEADER, header, durable=self.durable)
        self._buf = {
            n: np.zeros((self.flush_every, *s.shape), dtype=s.dtype) for n, s in self.specs.items()
        }
        self._names = frozenset(self.specs)
        self._fill = 0
        self._chunk = 0
        self._flushed = 0
        self._closed = False

    def __len__(self) -> int:
        """Samples appended so far (flushed or not)."""
        return self._flushed + self._fill

    @property
    def n_flushed(self) -> int:
        """Samples already written durably to disk."""
        return self._flushed

    def append(self, **values: Any) -> None:
        """Append one sample of every channel, e.g. ``w.append(t=0.01, x=x, tau=tau)``.

        Raises
        ------
        ArgumentError
            Unknown or missing channel, or the writer is closed.
        DimensionError
            A value does not have the channel's sample shape.
        """
        if self._closed:
            raise ArgumentError(f"log {self.path} is closed")
        if values.keys() != self._names:
            given = set(values)
            unknown = sorted(given - self._names)
            missing = sorted(self._names - given)
            raise ArgumentError(
                "append needs exactly the channels of the log; "
                f"unknown {unknown}, missing {missing}"
            )
        i = self._fill
        for name, v in values.items():
            buf = self._buf[name]
            if np.shape(v) != buf.shape[1:]:
                check_shape(name, v, buf.shape[1:])
                raise DimensionError(f"{name} must have shape {buf.shape[1:]}")  # pragma: no cover
            buf[i] = v
        self._fill = i + 1
        if self._fill == self.flush_every:
            self.flush()

    def flush(self) -> None:
        """Write the buffered samples as the next chunk (atomic; durable if ``durable``)."""
        if self._fill == 0:
            return
        n = self._fill
        data = _npz_bytes({k: b[:n] for k, b in self._buf.items()})
        _atomic_write(self.path / f"chunk_{self._chunk:06d}.npz", data, durable=self.durable)
        self._chunk += 1
        self._flushed += n
        self._fill = 0

    def close(self) -> None:
        """Flush and mark the log complete. Idempotent."""
        if self._closed:
            return
        self.flush()
        doc = {"n_samples": self._flushed, "n_chunks": self._chunk}
        _atomic_write(self.path / _CLOSED, json.dumps(doc).encode(), durable=self.durable)
        self._closed = True

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class RunLog:
    """A loaded (or in-memory) run: arrays of shape ``(N, *shape)`` per channel.

    Use ``log["x"]`` for a channel, ``log.units["x"]``, ``log.meta``, ``log.channels`` (the
    `ChannelSpec` per name) and ``len(log)`` (samples N). ``complete`` is False for a log whose
    writer never closed (a crashed run); its data are every chunk flushed before the crash.
    """

    channels: Mapping[str, ChannelSpec]
    data: Mapping[str, np.ndarray]
    meta: Mapping[str, Any] = field(default_factory=dict)
    complete: bool = True

    def __post_init__(self) -> None:
        lengths = {n: a.shape[0] for n, a in self.data.items()}
        if set(self.data) != set(self.channels):
            raise ArgumentError(
                f"data channels {sorted(self.data)} differ from specs {sorted(self.channels)}"
            )
        if len(set(lengths.values())) > 1:
            raise DimensionError(f"every channel must have the same length, got {lengths}")
        for n, a in self.data.items():
            s = self.channels[n]
            if a.shape[1:] != s.shape:
                raise DimensionError(f"{n} must be (N, *{s.shape}), got {a.shape}")
            a.setflags(write=False)
        object.__setattr__(self, "channels", MappingProxyType(dict(self.channels)))
        object.__setattr__(self, "data", MappingProxyType(dict(self.data)))
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[name]
        except KeyError:
            raise ArgumentError(
                f"no channel {name!r} in log; channels are {', '.join(self.channels)}"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self.data

    def __len__(self) -> int:
        return next(iter(self.data.values())).shape[0] if self.data else 0

    @property
    def units(self) -> Mapping[str, str]:
        """Unit string per channel."""
        return MappingProxyType({n: s.unit for n, s in self.channels.items()})

    @property
    def missing_metadata(self) -> tuple[str, ...]:
        """Channels without a frame, a description or a parseable unit (`ChannelSpec.described`)."""
        return tuple(n for n, s in self.channels.items() if not s.described)

    def metadata_note(self) -> str | None:
        """One line naming the channels that lack structured metadata (None if none do)."""
        missing = self.missing_metadata
        if not missing:
            return None
        return (
            f"{len(missing)} of {len(self.channels)} channels lack unit/frame metadata "
            f"(a log written before channel metadata, or channels outside "
            f"gnc.rt.log_channels.REGISTRY): {', '.join(missing)}"
        )

    @classmethod
    def from_arrays(
        cls,
        arrays: Mapping[str, Any],
        units: Mapping[str, str | ChannelSpec],
        *,
        meta: Mapping[str, Any] | None = None,
    ) -> RunLog:
        """A log from arrays held in memory: ``arrays[name]`` has shape ``(N, *sample_shape)``.

        Parameters
        ----------
        arrays : mapping of str to array_like
            One array per channel, all with the same first dimension N (samples).
        units : mapping of str to str or ChannelSpec
            Unit per channel (same keys as ``arrays``), or its spec (frame, description and
            components kept; shape and dtype from the array).
        meta : mapping, optional
            JSON-serialisable run metadata (its ``force_labels``, ``thrusters``, ... name the
            components of registry channels).
        """
        if set(arrays) != set(units):
            raise ArgumentError(
                f"arrays and units need the same channels, got {sorted(arrays)} and {sorted(units)}"
            )
        data: dict[str, np.ndarray] = {}
        specs: dict[str, ChannelSpec] = {}
        meta = dict(meta or {})
        for n, a in arrays.items():
            arr = np.array(a)
            if arr.dtype.kind not in "biuf":
                arr = arr.astype(float)
            if arr.ndim < 1:
                raise DimensionError(f"{n} must be (N, ...), got a scalar")
            data[n] = arr
            u = units[n]
            spec = (
                replace(u, name=n, shape=arr.shape[1:], dtype=arr.dtype.name)
                if isinstance(u, ChannelSpec)
                else ChannelSpec(n, arr.shape[1:], u, arr.dtype.name)
            )
            specs[n] = describe(spec, meta)
        return cls(channels=specs, data=data, meta=meta, complete=True)

    def save(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> None:
        """Write this log, loadable with `load`.

        A path ending in ``.npz`` gives ONE file (every channel, plus the header JSON under
        the key ``__header__``); any other path gives the log directory (one chunk).
        """
        p = Path(path)
        header = header_bytes(self.channels, self.meta)
        if p.suffix == ".npz":
            if p.exists() and not overwrite:
                raise ArgumentError(f"{p} exists; pass overwrite=True to replace it")
            arrays = dict(self.data)
            arrays[_NPZ_HEADER] = np.frombuffer(header, dtype=np.uint8)
            p.parent.mkdir(parents=True, exist_ok=True)
            _atomic_write(p, _npz_bytes(arrays), durable=True)
            return
        _prepare_dir(p, overwrite=overwrite)
        _atomic_write(p / _HEADER, header, durable=True)
        n = len(self)
        if n:
            _atomic_write(p / "chunk_000000.npz", _npz_bytes(self.data), durable=True)
        doc = {"n_samples": n, "n_chunks": 1 if n else 0}
        _atomic_write(p / _CLOSED, json.dumps(doc).encode(), durable=True)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> RunLog:
        """Load a log directory written by `LogWriter` or `save` (closed or crashed).

        Raises
        ------
        ArgumentError
            ``path`` is not a run log, or a chunk is missing or inconsistent.
        """
        p = Path(path)
        if p.suffix == ".npz" and p.is_file():
            return cls._load_file(p)
        try:
            doc = json.loads((p / _HEADER).read_text())
        except FileNotFoundError:
            raise ArgumentError(f"{p} is not a run log (no {_HEADER})") from None
        except json.JSONDecodeError as exc:
            raise ArgumentError(f"{p / _HEADER} is not valid JSON: {exc}") from exc
        if doc.get("format") != "gnc.rt.runlog":
            raise ArgumentError(f"{p / _HEADER} is not a gnc run-log header")
        if doc.get("version") != FORMAT_VERSION:
            raise ArgumentError(
                f"{p}: run-log format version {doc.get('version')!r}, this reader knows "
                f"{FORMAT_VERSION}"
            )
        specs = {n: ChannelSpec.from_json(n, c) for n, c in doc["channels"].items()}
        indices = sorted(
            int(m.group(1)) for q in p.iterdir() if (m := _CHUNK_RE.match(q.name)) is not None
        )
        if indices != list(range(len(indices))):
            raise ArgumentError(f"{p}: chunk files are not contiguous, found indices {indices}")
        parts: dict[str, list[np.ndarray]] = {n: [] for n in specs}
        for i in indices:
            with np.load(p / f"chunk_{i:06d}.npz", allow_pickle=False) as z:
                if set(z.files) != set(specs):
                    raise ArgumentError(f"{p}: chunk {i} holds channels {sorted(z.files)}")
                for n in specs:
                    parts[n].append(z[n])
        data = {
            n: (
                np.concatenate(parts[n], axis=0)
                if parts[n]
                else np.zeros((0, *s.shape), dtype=s.dtype)
            )
            for n, s in specs.items()
        }
        complete = (p / _CLOSED).exists()
        if complete:
            closed = json.loads((p / _CLOSED).read_text())
            n_data = next(iter(data.values())).shape[0]
            if closed.get("n_samples") != n_data:
                raise ArgumentError(
                    f"{p}: closed log claims {closed.get('n_samples')} samples, "
                    f"chunks hold {n_data}"
                )
        return cls(channels=specs, data=data, meta=doc.get("meta", {}), complete=complete)

    @classmethod
    def _load_file(cls, p: Path) -> RunLog:
        with np.load(p, allow_pickle=False) as z:
            if _NPZ_HEADER not in z.files:
                raise ArgumentError(f"{p} is not a single-file gnc run log (no {_NPZ_HEADER})")
            doc = json.loads(z[_NPZ_HEADER].tobytes().decode())
            if doc.get("format") != "gnc.rt.runlog" or doc.get("version") != FORMAT_VERSION:
                raise ArgumentError(f"{p}: not a gnc run log of format version {FORMAT_VERSION}")
            specs = {n: ChannelSpec.from_json(n, c) for n, c in doc["channels"].items()}
            missing = set(specs) - set(z.files)
            if missing:
                raise ArgumentError(f"{p}: channels {sorted(missing)} are missing")
            data = {n: z[n] for n in specs}
        return cls(channels=specs, data=data, meta=doc.get("meta", {}), complete=True)
