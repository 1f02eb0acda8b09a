"""``gnc hardware``: the vessel's fixed-rate loop and the virtual vessel for HIL.

``gnc hardware run --vessel voyager --config hardware/configs/voyager.toml`` runs the loop
(pose source, command source, stack, PCA9685 or network sink, run log) until SIGINT/SIGTERM
(which also ends a tick's wait for a pose) or ``--duration``; ``gnc hardware virtual-vessel
--vessel voyager --config FILE`` runs the plant of the compiled bundle behind the same network
protocols; ``gnc hardware command --arm --mode dp --eta-ref 1,0.5,0`` sends one operator
command (signed when ``--key-env`` names a variable holding the shared key).
``--set section.key=VALUE`` (TOML value) overrides single settings, e.g.
``--set loop.pose_wait_s=0.5``.
"""

from __future__ import annotations

import argparse
import contextlib
import ipaddress
import logging
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np

from gnc.cli.view import add_view_arguments
from gnc.errors import ArgumentError, ConfigError
from gnc.rt.configfile import parse_toml
from gnc.rt.modes import ObserverKind

__all__ = ["register"]

log = logging.getLogger(__name__)


def _overrides(items: list[str]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        sec, dot, name = key.partition(".")
        if not sep or not dot:
            raise ArgumentError(f"--set needs section.key=value, got {item!r}")
        try:
            parsed = parse_toml(f"v = {value}", source=f"--set {item}")["v"]
        except ConfigError:
            parsed = value  # a bare string
        out.setdefault(sec, {})[name] = parsed
    return out


def _load(args: argparse.Namespace):
    from gnc.hardware.config import default_config_path, load_config

    path = Path(args.config) if args.config else default_config_path(args.vessel)
    cfg = load_config(path)
    if cfg.vessel and cfg.vessel != args.vessel:
        raise ArgumentError(f"config {path} is for vessel {cfg.vessel!r}, not {args.vessel!r}")
    return cfg.with_overrides(**_overrides(args.set))


def _runtime(args: argparse.Namespace):
    gains = getattr(args, "gains", None)
    if not args.bundle:
        if gains is not None:
            raise ArgumentError("--gains is checked against the library of --bundle: give both")
        return None
    from gnc.rt import runtime

    rt = runtime.load(args.bundle)
    if gains is not None:  # the vessel cannot rebuild: the library must hold the file's gains
        from gnc.rt.gainsfile import check_library_gains

        m = rt.manifest
        check_library_gains(
            gains, vessel=m.vessel or args.vessel, gains_toml=m.gains_toml,
            gains_sha256=m.gains_file_sha256, library=str(args.bundle),
        )  # fmt: skip
    return rt


def _specs(cfg, vessel: str, rt=None):
    if rt is not None and rt.manifest.layout is not None:
        from gnc.hardware.interfaces import ThrusterSpec

        return [ThrusterSpec.from_layout(e) for e in rt.manifest.layout.thrusters]
    if all("kind" in t for t in cfg.thrusters.values()):
        return cfg.thruster_specs(None)
    from gnc.models import fleet  # the fleet file (NumPy only)

    return cfg.thruster_specs(fleet.load(vessel).thrusters)


def _stop_flag() -> list[bool]:
    flag = [False]

    def handler(signum, frame):
        flag[0] = True

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    return flag


def _check_exposure(cfg) -> None:
    """Warn about a port bound beyond the loopback without a sender allow-list (or key)."""
    from gnc.hardware.netproto import parse_address

    for sec, keyed in (("pose", False), ("commands", True)):
        host = parse_address(cfg[sec]["bind"])[0]
        try:
            local = ipaddress.ip_address(host).is_loopback
        except ValueError:
            local = host == "localhost"
        open_to_all = not cfg[sec]["allow"]
        if keyed:
            open_to_all = open_to_all and not (cfg[sec]["hmac_key"] or cfg[sec]["hmac_key_env"])
        if not local and open_to_all:
            log.warning(
                "[%s] bind %s accepts datagrams from any host: set %s.allow%s",
                sec, cfg[sec]["bind"], sec, " or a key" if keyed else "",
            )  # fmt: skip


def _reference(name: str, text: str | None, ref: str, envelope) -> np.ndarray:
    from gnc.cli.simulate import parse_floats

    value = parse_floats(name, text, 3) if text else np.zeros(3)
    if envelope.violation(ref, value) is not None:
        raise ArgumentError(f"{name} {text} lies outside the [commands] set-point envelope")
    return value


def _make_stack(args: argparse.Namespace, specs, dt: float, rt=None):
    if args.stack == "fake":
        from gnc.hardware.fake import FakeStack
        from gnc.hardware.interfaces import thrust_matrix_3dof

        return FakeStack(thrust_matrix_3dof(specs), dt=dt), {"stack": "gnc.hardware.fake.FakeStack"}
    if rt is None:
        raise ArgumentError("--stack gnc needs --bundle (the compiled vessel bundle)")
    from gnc.hardware.gnc_stack import GncStackAdapter
    from gnc.rt.sequencer import GoalSequencer
    from gnc.rt.stack import ControlStack

    control_dt = float(rt.manifest.require_vessel("--stack gnc").control_dt)
    if abs(control_dt - dt) > 1e-12:
        raise ArgumentError(f"the bundle's control_dt is {control_dt} s, the loop's period {dt} s")
    stack = ControlStack(rt, observer=args.observer)
    meta: dict[str, Any] = {"stack": "gnc.rt.stack.ControlStack", "observer": args.observer}
    sequencer = None
    if args.scenario:
        from gnc.sim import scenario as scenarios  # the goal list of a named scenario

        sc = getattr(scenarios, args.scenario)(args.vessel)
        goals = sc.goals
        sequencer = GoalSequencer(
            np.array([g.eta for g in goals]), [g.pos_tol_m for g in goals],
            [g.yaw_tol_rad for g in goals], [g.hold_s for g in goals],
            [g.timeout_s for g in goals],
        )  # fmt: skip
        meta["scenario"] = sc.to_dict()
    return GncStackAdapter(stack, sequencer=sequencer), meta


def _log_dir(base: str, explicit: str | None, kind: str, vessel: str) -> Path:
    if explicit:
        return Path(explicit)
    stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
    return Path(base) / f"{vessel}_{kind}_{stamp}"


def _run(args: argparse.Namespace) -> int:
    from gnc.hardware.clock import MonotonicClock, SteppedClock, set_realtime_priority
    from gnc.hardware.config import (
        build_actuator_sink,
        build_calibration,
        build_command_source,
        build_imu,
        build_pose_source,
    )
    from gnc.hardware.interfaces import Command
    from gnc.hardware.loop import HardwareLoop

    cfg = _load(args)
    lc = cfg.loop
    rt = _runtime(args)
    specs = _specs(cfg, args.vessel, rt)
    cal = build_calibration(cfg, specs)
    stack, stack_meta = _make_stack(args, specs, lc.dt, rt)
    if rt is not None:
        stack_meta = {**stack_meta, "bundle_hash": rt.hash, "bundle": str(args.bundle)}
    hooks = []
    bridge = None
    if cfg["dds"]["enabled"]:  # cyclonedds is imported only here
        from gnc.hardware.dds import bridge_from_config

        bridge = bridge_from_config(cfg["dds"], cal.names, loopback=args.dds_loopback)
        hooks.append(bridge)
    viewer = None
    if args.view:  # the live view (gnc view): a hook that only queues each tick
        from gnc.cli.view import HardwareView

        viewer = HardwareView(args, {"vessel": args.vessel, **stack_meta})
        hooks.append(viewer.tap)
    eta_ref = _reference("--eta-ref", args.eta_ref, "eta_r", cfg.envelope)
    nu_ref = _reference("--nu-ref", args.nu_ref, "nu_d", cfg.envelope)
    if args.mode not in lc.modes:
        raise ArgumentError(f"--mode must be one of {', '.join(lc.modes)}, got {args.mode!r}")
    if args.mode == "mpc" and (rt is None or rt.manifest.mpc is None):
        raise ArgumentError(
            "--mode mpc needs an MPC bundle (--bundle of gnc.bundles.vessel_bundle(mpc=...))"
        )
    initial = Command(mode=args.mode, eta_ref=eta_ref, nu_ref=nu_ref)
    _check_exposure(cfg)
    with contextlib.ExitStack() as opened:  # closes what was opened if a later part fails
        sink = build_actuator_sink(cfg)
        opened.callback(sink.close)
        pose_source = build_pose_source(cfg)
        opened.callback(pose_source.close)
        commands = build_command_source(cfg, initial=initial)
        opened.callback(commands.close)
        if bridge is not None and bridge.command_readers:  # ROS 2 commands: the same path
            commands = bridge.command_source(commands, envelope=cfg.envelope, modes=lc.modes)
        imu = build_imu(cfg)
        loop = HardwareLoop(
            stack=stack,
            calibration=cal,
            pose_source=pose_source,
            actuator_sink=sink,
            config=lc,
            command_source=commands,
            imu=imu,
            clock=SteppedClock() if args.clock == "stepped" else MonotonicClock(),
            log_path=_log_dir(cfg["loop"]["log_dir"], args.log, "loop", args.vessel),
            mcap_path=args.mcap,
            meta={"vessel": args.vessel, "config": cfg.source, **stack_meta},
            initial_command=initial,
            hooks=hooks,
        )
        flag = _stop_flag()
        if args.rt_priority and not set_realtime_priority(args.rt_priority):
            log.warning("SCHED_FIFO %d not permitted; running at normal priority", args.rt_priority)
        print(f"gnc hardware run: logging to {loop.log_path}", flush=True)
        done = getattr(stack, "done", False)
        stats = loop.run(
            duration_s=args.duration, stop=lambda: flag[0] or getattr(stack, "done", done)
        )
        if viewer is not None:
            viewer.finish(loop.log_path)
        s = stats.summary()
        print(
            f"ticks {s['n_ticks']}, overruns {s['n_overruns']}, skipped {s['n_skipped']}, "
            f"trips {s['n_trips']}, jitter p99 {s['jitter_s']['p99'] * 1e3:.3f} ms, "
            f"compute p99 {s['compute_s']['p99'] * 1e3:.3f} ms, stalls {s['n_stalls']}, "
            f"input errors {s['n_input_errors']}, rejected poses {s['n_poses_rejected']}"
        )
        if loop.mcap is not None:
            print(f"MCAP {loop.mcap_path}: {loop.mcap.n_written} samples, "
                  f"{loop.mcap.n_dropped} dropped")  # fmt: skip
        rejected = getattr(getattr(stack, "stack", None), "n_rejected", None)
        if rejected:
            print(f"references rejected by the stack: {rejected}")
        for port, p in s["ports"].items():
            print(f"{port} port: {p['datagrams']} datagrams, {p['valid']} valid, dropped "
                  f"{p['dropped'] or 0}")  # fmt: skip
        return 0


def _command(args: argparse.Namespace) -> int:
    from gnc.hardware.netproto import UdpCommandSender
    from gnc.hardware.portguard import command_key

    fields: dict[str, Any] = {}
    if args.mode:
        fields["mode"] = args.mode
    from gnc.cli.simulate import parse_floats

    if args.eta_ref:
        fields["eta_ref"] = parse_floats("--eta-ref", args.eta_ref, 3)
    if args.nu_ref:
        fields["nu_ref"] = parse_floats("--nu-ref", args.nu_ref, 3)
    if args.arm and args.disarm:
        raise ArgumentError("--arm and --disarm exclude each other")
    if args.arm:
        fields["arm"] = True
    if args.disarm:
        fields["disarm"] = True
    key = command_key("", args.key_env) if args.key_env else None
    sender = UdpCommandSender(args.to, key=key)
    try:
        data = sender.send(**fields)
    except OSError as exc:
        raise ArgumentError(f"cannot send to {args.to}: {exc.strerror or exc}") from None
    finally:
        sender.close()
    print(data.decode(errors="replace").splitlines()[0])
    return 0


def _plant_function(vessel: str, dt: float, kind: str):
    """The plant step ``<vessel>_3dof_rk4_step`` from the compiled bundle (or casadi)."""
    from gnc.models import VesselModel, fleet, rk4

    params = fleet.load(vessel)
    step = rk4(VesselModel(params, dof=3), dt=dt)
    if kind in ("auto", "compiled"):
        try:
            from gnc.codegen import Bundle, build
            from gnc.rt import runtime

            lib = build(Bundle(name=vessel, functions=(step,), params=params), target="native")
            rt = runtime.load(lib.path)
            return rt[step.name()], {"plant": step.name(), "bundle_hash": str(lib.hash)}
        except ImportError:
            if kind == "compiled":
                raise
            log.warning("gnc.codegen / gnc.rt.runtime unavailable: plant runs as casadi Function")
    return step, {"plant": step.name(), "bundle_hash": "casadi"}


def _basin_plant(args: argparse.Namespace, rt, vv, plant_dt: float, x0: np.ndarray):
    """The bundle's basin plant step with the basin preset's hull and the fleet's actuators
    (no quantisation: the decoded pulses are quantised already)."""
    from gnc.errors import ArgumentError
    from gnc.hardware.virtual_vessel import BasinPlant
    from gnc.models import fleet
    from gnc.sim.plant import ActuatorOverride, PlantConfig, plant_vector
    from gnc.sim.presets import basin_hull

    if rt is None:
        raise ArgumentError("--tier basin needs --bundle (the vessel library with the basin plant)")
    params = fleet.load(args.vessel)
    cfg = PlantConfig(
        kind="basin", hull=basin_hull(args.vessel), actuators=ActuatorOverride(quantise=False)
    )
    name = rt.manifest.require_vessel("--tier basin").plant.basin_step
    plant = BasinPlant(
        rt[name],
        azimuths=[i for i, t in enumerate(params.thrusters) if t.kind == "azimuth"],
        p_plant=plant_vector(params, cfg, plant_dt),
        dt=plant_dt,
        nu_c=np.asarray(vv["nu_c"], float),
    )
    x12 = np.zeros(12)
    x12[[0, 1, 5, 6, 7, 11]] = x0[:6] if x0.size == 6 else x0[[0, 1, 5, 6, 7, 11]]
    meta = {"plant": name, "tier": "basin", "bundle_hash": rt.hash, "bundle": str(args.bundle)}
    return plant, x12, meta


def _virtual_vessel(args: argparse.Namespace) -> int:
    from gnc.hardware.config import build_calibration
    from gnc.hardware.virtual_vessel import RuntimePlant, VirtualVessel

    cfg = _load(args)
    vv = cfg["virtual_vessel"]
    rt = _runtime(args)
    specs = _specs(cfg, args.vessel, rt)
    cal = build_calibration(cfg, specs)
    if rt is not None:
        name = f"{args.vessel}_3dof_rk4_step"
        fn, plant_dt = rt[name], float(rt.manifest.plant_dt or vv["plant_dt"])
        meta = {"plant": name, "bundle_hash": rt.hash, "bundle": str(args.bundle)}
    else:
        plant_dt = float(vv["plant_dt"])
        fn, meta = _plant_function(args.vessel, plant_dt, args.plant)
    x0 = np.asarray(vv["x0"], float)
    if args.tier == "basin":
        plant, x0, meta = _basin_plant(args, rt, vv, plant_dt, x0)
    else:
        plant = RuntimePlant(fn, dt=plant_dt, nu_c=np.asarray(vv["nu_c"], float))
    vessel = VirtualVessel(
        plant=plant,
        calibration=cal,
        x0=x0,
        actuator_bind=vv["actuator_bind"],
        pose_target=vv["pose_target"],
        mode=vv["mode"],
        dt_loop=cfg.loop.dt,
        pose_std=tuple(vv["pose_std"]),
        seed=int(vv["seed"]),
        log_path=_log_dir(vv["log_dir"], args.log, "vessel", args.vessel),
        meta={"vessel": args.vessel, **meta},
    )
    flag = _stop_flag()
    print(f"gnc hardware virtual-vessel: listening on {vessel.address}", flush=True)
    vessel.run(duration_s=args.duration, stop=lambda: flag[0])
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``gnc hardware {run, command, virtual-vessel}``."""
    p = subparsers.add_parser("hardware", help="hardware loop, virtual vessel (HIL)")
    sub = p.add_subparsers(dest="hardware_command", required=True, metavar="ACTION")

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("--vessel", required=True, help="fleet name, e.g. voyager")
        q.add_argument("--config", help="hardware TOML (default: hardware/configs/<vessel>.toml)")
        q.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
        q.add_argument("--duration", type=float, default=None, help="seconds of loop/plant time")
        q.add_argument("--log", default=None, help="run-log directory (default: under log_dir)")
        q.add_argument("--bundle", default=None, help="compiled vessel library (gnc.rt.runtime)")
        q.add_argument("--gains", type=Path, default=None, metavar="FILE",
                       help="gains file the --bundle library must hold (built with gnc codegen "
                       "--gains FILE); refused if its gains differ")  # fmt: skip

    r = sub.add_parser("run", help="the fixed-rate loop")
    common(r)
    r.add_argument("--stack", choices=("gnc", "fake"), default="gnc",
                   help="gnc: gnc.rt.stack.ControlStack on --bundle; fake: tests only")  # fmt: skip
    r.add_argument(
        "--observer", choices=(ObserverKind.EKF.value, ObserverKind.PASSIVE.value), default="ekf"
    )
    r.add_argument("--scenario", default=None,
                   help="goal sequence of a sim.scenario factory, e.g. four_corner")  # fmt: skip
    r.add_argument("--clock", choices=("real", "stepped"), default="real",
                   help="stepped: faster than real time (HIL lock-step)")  # fmt: skip
    r.add_argument("--mode", default="idle", help="initial mode (dp, velocity, idle, mpc)")
    r.add_argument("--eta-ref", default=None, help="initial set-point x,y,psi [m, m, rad]")
    r.add_argument("--nu-ref", default=None, help="initial body velocity u,v,r [m/s, rad/s]")
    r.add_argument("--dds-loopback", action="store_true", help="Cyclone DDS on lo only")
    r.add_argument("--mcap", default=None, metavar="FILE",
                   help="also write the log as MCAP (Foxglove), from a writer process")  # fmt: skip
    r.add_argument("--rt-priority", type=int, default=0,
                   help="SCHED_FIFO priority 1-99 for the loop (needs CAP_SYS_NICE)")  # fmt: skip
    add_view_arguments(r)
    r.set_defaults(func=_run)

    c = sub.add_parser("command", help="send one operator command to the loop")
    c.add_argument("--to", default="127.0.0.1:25002", help="the loop's command port host:port")
    c.add_argument("--mode", default=None, help="controller mode (dp, velocity, idle, mpc)")
    c.add_argument("--eta-ref", default=None, help="set-point x,y,psi [m, m, rad]")
    c.add_argument("--nu-ref", default=None, help="body velocity u,v,r [m/s, rad/s]")
    c.add_argument("--arm", action="store_true", help="request leaving SAFE")
    c.add_argument("--disarm", action="store_true", help="force SAFE")
    c.add_argument("--key-env", default=None,
                   help="environment variable holding the shared HMAC key")  # fmt: skip
    c.set_defaults(func=_command)

    v = sub.add_parser("virtual-vessel", help="plant behind the network protocols (HIL)")
    common(v)
    v.add_argument("--plant", choices=("auto", "compiled", "casadi"), default="auto")
    v.add_argument(
        "--tier",
        choices=("ideal", "basin"),
        default="ideal",
        help="ideal: the 3 DOF model, the hull gets the decoded forces; basin: the bundle's "
        "6 DOF basin plant with actuator states and the basin preset's hull (needs --bundle)",
    )
    v.set_defaults(func=_virtual_vessel)
