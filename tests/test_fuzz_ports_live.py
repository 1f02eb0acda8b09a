"""A generated corpus of hostile datagrams flooded over loopback UDP into the pose and
command ports of a running loop (real clock, 50 Hz): the loop stays alive, holds its rate and
counts every datagram (sent == valid + dropped), issue 18 item 1.

The default run sends 10,000 datagrams per port at 2,000 per second and port (about 7 s); a
30,000-per-port soak (about 17 s) is marked slow (``pytest -m slow tests/test_fuzz_ports_live.py``).
Reproduce the figures of the report with ``python tests/test_fuzz_ports_live.py 10000``.
"""

from __future__ import annotations

import json
import multiprocessing
import socket
import struct
import sys
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from gnc.hardware.calibration import Calibration
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.fake import FakeStack
from gnc.hardware.interfaces import thrust_matrix_3dof
from gnc.hardware.loop import HardwareLoop, LoopConfig
from gnc.hardware.netproto import UdpCommandSource, UdpPoseSource, encode_command, encode_pose
from gnc.models import fleet

RATE = 50.0
DT = 1.0 / RATE


# ---- the corpus ----------------------------------------------------------------------------
def _flip(rng: np.random.Generator, data: bytes, fix_crc: bool) -> bytes:
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 4))):
        b[int(rng.integers(len(b)))] = int(rng.integers(256))
    if fix_crc:
        b[-4:] = struct.pack("<I", zlib.crc32(bytes(b[:-4])))
    return bytes(b)


def _junk(rng: np.random.Generator) -> bytes:
    r = rng.random()
    if r < 0.02:  # huge
        return bytes(rng.integers(0, 256, int(rng.integers(4097, 60000)), dtype=np.uint8))
    if r < 0.05:
        return b""
    return bytes(rng.integers(0, 256, int(rng.integers(1, 600)), dtype=np.uint8))


_HOSTILE_COMMANDS = [
    b'{"seq": 1e400}', b"[" * 3000 + b"]" * 3000, b'{"a":' * 40 + b"1" + b"}" * 40,
    b'{"arm": "false"}', b'{"arm": 1}', b'{"eta_ref": [1e200, 0, 0]}', b'{"eta_ref": [NaN,0,0]}',
    b'{"nu_ref": [Infinity, 0, 0]}', b"\xff\xfe\xfd", b'{"mode": "warp"}', b'{"mode": ["dp"]}',
    b'{"seq": 1' + b"0" * 4000 + b"}", b'{"seq": -5}', b'{"speed": 3}', b"null", b"3.5",
    b'{"eta_ref": [1, 2]}', b'{"arm": true, "arm": true}', b'{"disarm": "yes"}',
]  # fmt: skip


_JSON_VALUES = [None, True, "false", 1e308, -7, [1, 2, 3], {"a": 1}, "dp", [0.1, 0.2, "x"], 2**70]


def command_corpus(n: int, seed: int = 0) -> list[bytes]:
    """``n`` command datagrams: valid commands (increasing ``seq``), named hostile ones,
    random bytes, mutated and truncated valid JSON, random JSON documents."""
    rng = np.random.default_rng(seed)
    out: list[bytes] = []
    seq = 0
    for _ in range(n):
        r = rng.random()
        if r < 0.15:
            seq += 1
            fields = {"seq": seq, "mode": str(rng.choice(["dp", "idle", "velocity"]))}
            if rng.random() < 0.5:
                fields["eta_ref"] = rng.uniform([-3, -2, -3], [3, 2, 3])
            if rng.random() < 0.1:
                fields["arm" if rng.random() < 0.5 else "disarm"] = True
            out.append(encode_command(**fields))
        elif r < 0.35:
            out.append(_HOSTILE_COMMANDS[int(rng.integers(len(_HOSTILE_COMMANDS)))])
        elif r < 0.6:
            out.append(_junk(rng))
        elif r < 0.8:
            base = encode_command(mode="dp", eta_ref=[1.0, 0.5, 0.1], arm=bool(rng.random() < 0.1))
            cut = base[: int(rng.integers(0, len(base)))] if rng.random() < 0.5 else base
            out.append(_flip(rng, cut or b"{", fix_crc=False))
        else:
            keys, values = ["mode", "eta_ref", "nu_ref", "arm", "seq", "x"], _JSON_VALUES
            doc = {keys[int(rng.integers(len(keys)))]: values[int(rng.integers(len(values)))]
                   for _ in range(int(rng.integers(0, 5)))}  # fmt: skip
            out.append(json.dumps(doc, default=str).encode())
    return out


def pose_corpus(n: int, seed: int = 1) -> list[bytes]:
    """``n`` pose datagrams: valid packets (mostly increasing ``seq``, some replays and
    out-of-order), random bytes, bit flips with and without a repaired CRC, other bodies,
    NaN poses."""
    rng = np.random.default_rng(seed)
    out: list[bytes] = []
    seq = 0
    for _ in range(n):
        r = rng.random()
        eta = np.array([*rng.uniform(-1, 1, 2), 0, 0, 0, rng.uniform(-3, 3)])
        if r < 0.3:
            seq += 1
            out.append(encode_pose(eta, t_source=seq * DT, seq=seq))
        elif r < 0.4:
            out.append(encode_pose(eta, t_source=0.0, seq=max(0, seq - int(rng.integers(0, 5)))))
        elif r < 0.6:
            out.append(_junk(rng))
        elif r < 0.8:  # (a flip the repaired CRC lets through is a replay: an old seq)
            flipped = _flip(rng, encode_pose(eta, t_source=0.0, seq=seq), bool(rng.random() < 0.5))
            out.append(flipped)
        elif r < 0.9:
            out.append(encode_pose(eta, t_source=0.0, seq=seq, body_id=int(rng.integers(1, 9))))
        else:
            bad = eta.copy()
            bad[int(rng.integers(6))] = rng.choice([np.nan, np.inf, 1e300])
            out.append(encode_pose(bad, t_source=0.0, seq=seq))
    return out


# ---- the live run --------------------------------------------------------------------------
class TimedSink:
    """Records the real time of every frame (tick period statistics)."""

    def __init__(self, n_channels: int) -> None:
        self.n_channels = n_channels
        self.times: list[float] = []

    def write(self, t: float, pulses_us: np.ndarray, *, armed: bool) -> None:
        self.times.append(time.monotonic())

    def close(self) -> None:
        pass


def _kernel_drops(port: int) -> int:
    """Datagrams the kernel dropped on the UDP socket bound to ``port`` (/proc/net/udp)."""
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        cols = line.split()
        if int(cols[1].split(":")[1], 16) == port:
            return int(cols[-1])
    return 0


def _calibration() -> Calibration:
    cfg = load_config(default_config_path("voyager"))
    return build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))


def _send(corpora: dict, targets: dict, rate_per_port: float, go) -> None:
    """The sender process: both corpora, interleaved, paced at ``rate_per_port``."""
    go.wait(10.0)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t_start = time.monotonic()
    n = len(corpora["pose"])
    for i in range(n):
        for port in ("pose", "command"):
            tx.sendto(corpora[port][i], targets[port])
        due = t_start + (i + 1) / rate_per_port
        while time.monotonic() < due:
            time.sleep(max(0.0, min(0.002, due - time.monotonic())))
    tx.close()


def flood(n_per_port: int, *, rate_per_port: float = 2000.0) -> dict:
    """Run the loop on the real clock while another process sends both corpora; the
    figures of the run."""
    cal = _calibration()
    poses = UdpPoseSource("127.0.0.1:0")
    commands = UdpCommandSource("127.0.0.1:0")
    for src in (poses, commands):
        src.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    sink = TimedSink(cal.n_channels)
    loop = HardwareLoop(
        stack=FakeStack(thrust_matrix_3dof(cal.specs), dt=DT),
        calibration=cal,
        pose_source=poses,
        actuator_sink=sink,
        config=LoopConfig(rate_hz=RATE, stale_pose_s=0.5),
        command_source=commands,
    )
    done = threading.Event()
    failure: list[BaseException] = []

    def run() -> None:
        try:
            loop.run(stop=done.is_set)
        except BaseException as exc:  # reported by the test: the loop must never raise
            failure.append(exc)

    corpora = {"pose": pose_corpus(n_per_port), "command": command_corpus(n_per_port)}
    targets = {"pose": poses.address, "command": commands.address}
    sent = {"pose": n_per_port, "command": n_per_port}
    ctx = multiprocessing.get_context("fork")  # forked before the loop's threads start
    go = ctx.Event()
    sender = ctx.Process(target=_send, args=(corpora, targets, rate_per_port, go), daemon=True)
    sender.start()
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        go.set()
        sender.join(timeout=n_per_port / rate_per_port + 30.0)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and thread.is_alive():
            counted = poses.stats.n_datagrams, commands.stats.n_datagrams
            drops = _kernel_drops(poses.address[1]), _kernel_drops(commands.address[1])
            if counted[0] + drops[0] >= sent["pose"] and counted[1] + drops[1] >= sent["command"]:
                break
            time.sleep(0.05)
        alive = thread.is_alive()
        kernel = {"pose": _kernel_drops(poses.address[1]),
                  "command": _kernel_drops(commands.address[1])}  # fmt: skip
    finally:
        done.set()
        thread.join(timeout=5.0)
        if sender.is_alive():
            sender.kill()
        poses.close()
        commands.close()
    periods = np.diff(np.asarray(sink.times[1:-1]))  # between tick frames (not the shutdown one)
    return {
        "alive": alive and not failure,
        "failure": failure,
        "sent": sent,
        "kernel_drops": kernel,
        "ports": {"pose": poses.stats, "command": commands.stats},
        "period_mean_s": float(periods.mean()),
        "period_max_s": float(periods.max()),
        "period_p99_s": float(np.percentile(periods, 99)),
        "compute_p99_s": float(np.percentile(loop.stats.compute_s, 99)),
        "n_ticks": loop.stats.n_ticks,
        "n_skipped": loop.stats.n_skipped,
        "n_stalls": loop.stats.n_stalls,
    }


def _check(fig: dict) -> None:
    assert fig["alive"], fig["failure"]
    for port in ("pose", "command"):
        st = fig["ports"][port]
        assert fig["kernel_drops"][port] == 0, f"the kernel dropped {port} datagrams (pacing)"
        assert st.n_datagrams == fig["sent"][port] == st.n_valid + st.n_dropped
        assert "internal" not in st.dropped
        assert st.n_valid > 0 and st.n_dropped > 0
    # rate held: the mean period within 2 % of 1/rate, reading the ports costs little
    assert abs(fig["period_mean_s"] - DT) < 0.02 * DT
    assert fig["compute_p99_s"] < 0.5 * DT


def test_corpus_generators_cover_both_outcomes():
    rng_cmds, rng_poses = command_corpus(300), pose_corpus(300)
    assert len(set(rng_cmds)) > 200 and len(set(rng_poses)) > 150
    assert command_corpus(50) == command_corpus(50)  # fixed seed


def test_live_loop_counts_10000_hostile_datagrams_per_port():
    fig = flood(10_000)
    _check(fig)


@pytest.mark.slow
def test_live_loop_soak_30000_hostile_datagrams_per_port():
    fig = flood(30_000)
    _check(fig)


if __name__ == "__main__":  # the figures of the report
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    f = flood(n)
    for p in ("pose", "command"):
        s = f["ports"][p]
        drops = dict(sorted(s.dropped.items()))
        print(f"{p}: sent {f['sent'][p]}, valid {s.n_valid}, dropped {s.n_dropped} {drops}, "
              f"kernel drops {f['kernel_drops'][p]}")  # fmt: skip
    ms = {k: f[k] * 1e3 for k in ("period_mean_s", "period_p99_s", "period_max_s", "compute_p99_s")}
    print(f"ticks {f['n_ticks']}, skipped {f['n_skipped']}, stalls {f['n_stalls']}, period mean "
          f"{ms['period_mean_s']:.3f} ms, p99 {ms['period_p99_s']:.3f} ms, max "
          f"{ms['period_max_s']:.3f} ms, compute p99 {ms['compute_p99_s']:.3f} ms")  # fmt: skip
