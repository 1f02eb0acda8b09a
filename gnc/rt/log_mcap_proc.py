"""MCAP from a control loop without sharing its interpreter: the writer in a child process.

`McapProcessStream` starts ``python -m gnc.rt.log_mcap_proc`` and sends it each sample as one
fixed-size binary row (a NumPy structured record of every channel, its exact bytes) through a
non-blocking pipe. A row of at most ``PIPE_BUF`` (4096) bytes is written atomically or not at
all: when the pipe is full (the writer fell behind) the sample is dropped and counted, so
`append` never waits, and the JSON encoding and the MCAP library's work (about a millisecond
per sample of the hardware loop's 25 channels) never hold the loop's interpreter lock. The
child writes the file with `gnc.rt.log_mcap.McapLogWriter` (the same layout as `write_mcap`)
and records ``n_written`` / ``n_dropped`` in the ``gnc.mcap_stream`` metadata record.

Protocol on the child's stdin: an 8-byte little-endian length and the JSON set-up (path,
run-log header, epoch), then rows, each ``b"R"`` + the record; at the end ``b"E"`` + the
dropped count (8 bytes). Only NumPy, ``mcap`` and the standard library (vessel side).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import select
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from gnc.errors import ArgumentError
from gnc.rt.log_mcap import STREAM_RECORD, McapLogWriter, check_sample
from gnc.rt.runlog import ChannelSpec, channel_specs, header_bytes

__all__ = ["McapProcessStream", "open_stream", "record_dtype"]

_ROW, _END = b"R", b"E"
#: The child reads what arrived every this many seconds (the pipe holds ~1000 samples).
_POLL_S = 0.05


def record_dtype(specs: Mapping[str, ChannelSpec]) -> np.dtype:
    """The packed structured dtype of one sample (a field per channel, its dtype and shape)."""
    return np.dtype([(n, s.dtype, s.shape) for n, s in specs.items()])


class McapProcessStream:
    """An MCAP writer in a child process, fed one row per sample (module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mcap`` file (the child creates it).
    channels : mapping
        As for `gnc.rt.runlog.LogWriter`; must include the scalar time channel ``t`` [s]; one
        sample must pack into at most 4095 bytes (about 500 float entries).
    meta : mapping
        JSON-serialisable run metadata.
    epoch_ns : int, optional
        Added to ``round(t 1e9)`` for the log time [ns].
    pipe_bytes : int, optional
        Pipe capacity asked of the kernel (Linux ``F_SETPIPE_SZ``; default 1 MiB, about a
        thousand samples of the hardware loop).

    Raises
    ------
    ArgumentError
        A sample too large for an atomic pipe write, or no channel ``t``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        channels: Mapping[str, Any],
        *,
        meta: Mapping[str, Any],
        epoch_ns: int = 0,
        pipe_bytes: int = 1 << 20,
    ) -> None:
        self.path = Path(path)
        specs = channel_specs(channels, dict(meta))
        if "t" not in specs or specs["t"].shape != ():
            raise ArgumentError("an MCAP log needs the scalar time channel 't' [s]")
        self.dtype = record_dtype(specs)
        if self.dtype.itemsize + 1 > select.PIPE_BUF:
            raise ArgumentError(
                f"one sample is {self.dtype.itemsize} bytes; the process stream sends at most "
                f"{select.PIPE_BUF - 1} (use gnc.rt.log_mcap.McapStream)"
            )
        setup = json.dumps(
            {
                "path": str(self.path),
                "header": header_bytes(specs, meta).decode(),
                "epoch_ns": int(epoch_ns),
            }
        ).encode()
        # its own session: the operator's Ctrl-C stops the loop, which then ends the stream
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "gnc.rt.log_mcap_proc"],
            stdin=subprocess.PIPE,
            close_fds=True,
            start_new_session=True,
        )
        stdin = self._proc.stdin
        if stdin is None:  # pragma: no cover - stdin=PIPE always gives one
            raise ArgumentError("the MCAP writer process has no input pipe")
        self._stdin = stdin
        self._fd = stdin.fileno()
        _write_all(self._fd, len(setup).to_bytes(8, "little") + setup)
        size = getattr(fcntl, "F_SETPIPE_SZ", None)  # Linux
        if size is not None:
            try:
                fcntl.fcntl(self._fd, size, int(pipe_bytes))
            except OSError:
                pass  # above /proc/sys/fs/pipe-max-size: the kernel's default stays
        os.set_blocking(self._fd, False)
        self._buf = np.zeros(1, dtype=self.dtype)
        self._names = frozenset(specs)
        self.n_sent = 0
        self.n_dropped = 0
        self._closed = False

    def append(self, **values: Any) -> None:
        """Send one sample (every channel by keyword); never waits: a full pipe drops it.

        Raises
        ------
        ArgumentError
            Unknown or missing channel, the writer process ended, or the stream is closed.
        """
        check_sample(self.path, self._closed, self._names, values)
        row = self._buf[0]
        for name, v in values.items():
            row[name] = v
        try:
            os.write(self._fd, _ROW + self._buf.tobytes())
        except BlockingIOError:
            self.n_dropped += 1
            return
        except BrokenPipeError:
            raise ArgumentError(
                f"the MCAP writer process of {self.path} ended (exit {self._proc.poll()})"
            ) from None
        self.n_sent += 1

    @property
    def n_written(self) -> int:
        """Samples handed to the writer process (it writes every one it receives)."""
        return self.n_sent

    def close(self, timeout_s: float = 60.0) -> None:
        """Send the end mark, wait for the child to finish the file. Idempotent.

        Raises
        ------
        ArgumentError
            The writer process failed or did not finish within ``timeout_s``.
        """
        if self._closed:
            return
        self._closed = True
        try:
            os.set_blocking(self._fd, True)
            _write_all(self._fd, _END + int(self.n_dropped).to_bytes(8, "little"))
        except BrokenPipeError:
            pass
        finally:
            self._stdin.close()
        try:
            rc = self._proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            raise ArgumentError(f"the MCAP writer of {self.path} did not finish") from None
        if rc != 0:
            raise ArgumentError(f"the MCAP writer of {self.path} failed (exit {rc})")


def open_stream(
    path: str | os.PathLike[str],
    channels: Mapping[str, Any],
    *,
    meta: Mapping[str, Any],
    epoch_ns: int = 0,
) -> Any:
    """The MCAP stream of a control loop: `McapProcessStream`, or the thread-fed
    `gnc.rt.log_mcap.McapStream` where a sample is too large for an atomic pipe write.
    Both have ``append(**sample)``, ``close()``, ``n_written`` and ``n_dropped``."""
    specs = channel_specs(channels, dict(meta))
    if record_dtype(specs).itemsize + 1 <= select.PIPE_BUF:
        return McapProcessStream(path, specs, meta=meta, epoch_ns=epoch_ns)
    from gnc.rt.log_mcap import McapStream

    return McapStream(path, specs, meta=meta, epoch_ns=epoch_ns)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


class _Polled:
    """The child's input, read by polling (it sleeps ``poll_s`` between reads of whatever
    arrived) so that the loop's pipe writes never wake it: a woken reader would preempt the
    writing loop on its CPU for the length of its work."""

    def __init__(self, fd: int, poll_s: float) -> None:
        self.fd, self.poll_s = fd, poll_s
        os.set_blocking(fd, False)
        self.buf = bytearray()
        self.eof = False

    def read(self, n: int) -> bytes:
        """Exactly ``n`` bytes (fewer only at the end of the input)."""
        while len(self.buf) < n and not self.eof:
            try:
                chunk = os.read(self.fd, 1 << 20)
            except BlockingIOError:
                time.sleep(self.poll_s)
                continue
            if chunk:
                self.buf += chunk
            else:
                self.eof = True
        out = bytes(self.buf[:n])
        del self.buf[:n]
        return out


def _read_exact(f: Any, n: int) -> bytes:
    data = f.read(n)
    if len(data) != n:
        raise EOFError(f"expected {n} bytes, got {len(data)}")
    return data


def _child(stream: Any) -> int:
    """The writer process: set-up, rows until the end mark (or EOF), finish the file."""
    n = int.from_bytes(_read_exact(stream, 8), "little")
    setup = json.loads(_read_exact(stream, n))
    header = json.loads(setup["header"])
    specs = {k: ChannelSpec.from_json(k, c) for k, c in header["channels"].items()}
    dtype = record_dtype(specs)
    names = list(specs)
    dropped = "unknown (the loop ended without its end mark)"
    with McapLogWriter(setup["path"], specs, meta=header["meta"], epoch_ns=setup["epoch_ns"]) as w:
        try:
            while True:
                tag = stream.read(1)
                if tag == _ROW:
                    rec = np.frombuffer(_read_exact(stream, dtype.itemsize), dtype=dtype)[0]
                    w.append(**{k: rec[k] for k in names})
                elif tag == _END:
                    dropped = str(int.from_bytes(_read_exact(stream, 8), "little"))
                    break
                elif tag == b"":
                    break
                else:
                    raise ValueError(f"unknown record tag {tag!r}")
        except EOFError:
            pass  # a killed loop: keep what arrived
        w.close({STREAM_RECORD: {"n_written": str(w.n_samples), "n_dropped": dropped}})
    return 0


if __name__ == "__main__":  # the child: python -m gnc.rt.log_mcap_proc
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # it ends at the loop's end mark or EOF
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:  # background work: the control loop preempts it whenever it wakes
        os.nice(10)
    except OSError:  # pragma: no cover - a system refusing nice
        pass
    try:
        sys.exit(_child(_Polled(sys.stdin.fileno(), _POLL_S)))
    except OSError as exc:
        if exc.errno == errno.EPIPE:
            sys.exit(0)
        raise
