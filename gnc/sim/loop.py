"""The closed loop: plant -> sensors -> observer -> controllers -> mux -> allocation -> plant.

Everything that runs on the vessel runs here as the vessel bundle's compiled functions (or
its CasADi Functions, for comparison): each control period is one call of the bundle's
simulation period ``<vessel>_3dof_tick_<observer>_period_<n>dof`` (`gnc.tick`), i.e. the
fused control tick that `gnc.rt.stack.ControlStack` calls on the vessel, followed by the
period's plant RK4 steps (6 or 3 DOF) under the allocated thruster load plus the scenario's
disturbances. The tick state is the stack's own packed `ControlStack.state`, so the harness
and the hardware loop run one control law on one state layout.

Nothing of the run that does not depend on the state is computed in the loop: the
disturbance time series and every motion-capture sample's noise (`sim.sensors.Mocap.plan`)
are drawn before it, and the hardware commands (azimuth angles) are derived from the logged
forces after it. The loop itself adds the noise to the true pose and runs the goal
sequencer; the period reads its disturbance rows from, and writes its log row, true poses
and state into, the run's own arrays (`gnc.rt.stepping`: no copy per period). The log
(`gnc.rt.runlog.RunLog`) holds named arrays with units, the scenario and the bundle's
manifest hash, so its metrics can be recomputed from it alone.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from gnc.allocation.outputs import azimuth_angle_series
from gnc.errors import ArgumentError
from gnc.models import fleet
from gnc.models.params import STATE3_INDEX
from gnc.rt.angles import wrap_angle, wrap_float
from gnc.rt.log_channels import lookup
from gnc.rt.modes import Mode
from gnc.rt.runlog import RunLog
from gnc.rt.sequencer import GoalSequencer
from gnc.rt.stack import ControlStack
from gnc.rt.stepping import stepper
from gnc.sim.metrics import RunMetrics, VelocityRunMetrics, scenario_metrics
from gnc.sim.mission import MissionSequencer
from gnc.sim.mission_metrics import MissionMetrics
from gnc.sim.plant import plant_vector
from gnc.sim.scenario import Disturbance, Scenario
from gnc.sim.sensors import Mocap

__all__ = [
    "MocapFeed",
    "RunResult",
    "channel_units",
    "disturbance_series",
    "draw_inputs",
    "first_order_recursion",
    "goal_sequencer",
    "initial_reference",
    "log_arrays",
    "mission_arrays",
    "mission_sequencer",
    "mode_codes",
    "run",
    "run_meta",
    "start_mode",
]

_log = logging.getLogger(__name__)

#: Ticks between checks that the plant state is finite.
_CHECK_EVERY = 25


@dataclass(frozen=True)
class RunResult:
    """A finished run: its log (with meta) and the metrics computed from it (DP goals,
    velocity segments, or a mission's legs: `sim.mission_metrics.MissionMetrics`)."""

    log: RunLog
    metrics: RunMetrics | VelocityRunMetrics | MissionMetrics

    @property
    def passed(self) -> bool:
        """True if every leg passed."""
        return self.metrics.passed


def first_order_recursion(u: np.ndarray, phi: float) -> np.ndarray:
    """``y_s = phi y_(s-1) + u_s`` down each column, ``y_(-1) = 0`` (NumPy only).

    The same recursion, in the same floating-point operations, as
    ``scipy.signal.lfilter([1], [1, -phi], u, axis=0)``.

    Parameters
    ----------
    u : numpy.ndarray, shape (n, m)
        Input sequence, one column per channel.
    phi : float
        Pole of the first-order filter.

    Returns
    -------
    numpy.ndarray, shape (n, m)
    """
    u = np.asarray(u, dtype=float)
    y = np.empty_like(u)
    for j, column in enumerate(u.T.tolist()):
        prev = 0.0
        y[:, j] = [prev := value + phi * prev for value in column]
    return y


def disturbance_series(
    d: Disturbance, rng: np.random.Generator, n_steps: int, plant_dt: float
) -> np.ndarray:
    """External loads and current at every plant step, the ``env`` rows of a period.

    Parameters
    ----------
    d : Disturbance
    rng : numpy.random.Generator
        Stream of the random load (drawn only when ``d.random_force_std`` is non-zero).
    n_steps : int
        Plant steps.
    plant_dt : float
        Plant step [s].

    Returns
    -------
    numpy.ndarray, shape (n_steps, 8)
        Per step ``s`` (time ``s plant_dt``): ``[F_N, F_E, N_z]`` the constant NED load [N, N,
        N m], ``[w_X, w_Y, w_N]`` the first-order Gauss-Markov body load (stationary,
        ``w_s = phi w_(s-1) + sqrt(1 - phi^2) std n_s``, ``w_(-1) = 0``), ``[V_N, V_E]`` the
        current [m/s] with its slow sinusoidal speed variation.
    """
    env = np.zeros((n_steps, 8))
    env[:, 0:3] = d.force_ned
    std = np.asarray(d.random_force_std, dtype=float)
    if np.any(std > 0):
        phi = math.exp(-plant_dt / d.random_force_tau_s)
        white = rng.standard_normal((n_steps, 3)) * (math.sqrt(1.0 - phi**2) * std)
        env[:, 3:6] = first_order_recursion(white, phi)
    vc = np.asarray(d.current_ned, dtype=float)
    env[:, 6:8] = vc
    amp, period = d.current_variation
    if amp > 0.0:
        speed = float(np.hypot(*vc))
        direction = vc / speed if speed > 0 else np.array([1.0, 0.0])
        t = np.arange(n_steps) * plant_dt
        env[:, 6:8] += (amp * np.sin(2.0 * np.pi * t / period))[:, None] * direction
    return env


#: Log channel of a period-row output whose name differs.
_ROW_CHANNEL = {"accepted": "pose_accepted", "nu_ref": "nu_d", "alpha": "alpha_cmd"}


class MocapFeed:
    """Per tick: the motion-capture sample delivered in the tick's period, if any.

    Maps the drawn samples (`Mocap.plan`) onto the run's grid: sample ``j`` is taken at the
    first plant step at or after its instant and delivered at the first step at or after its
    delivery time; tick ``n`` (plant step ``n k``) uses the last sample delivered in the steps
    ``((n - 1) k, n k]`` (tick 0: step 0), like a streaming sensor polled every plant step.
    """

    def __init__(self, mocap: Mocap, n_ticks: int, k: int, plant_dt: float) -> None:
        plan = mocap.plan((n_ticks - 1) * k * plant_dt + 1e-9 * plant_dt)
        eps = 1e-9
        taken = np.ceil(plan.t_sample / plant_dt - eps).astype(np.int64)
        delivered = np.ceil(plan.t / plant_dt - eps).astype(np.int64)
        tick = np.ceil(delivered / k - eps).astype(np.int64)
        ok = (~plan.dropped) & (tick < n_ticks)
        self.sample = np.full(n_ticks, -1, dtype=np.int64)
        np.maximum.at(self.sample, tick[ok], np.flatnonzero(ok))
        has = self.sample >= 0
        self.step = np.where(has, taken[np.maximum(self.sample, 0)], -1)
        self.noise = np.zeros((n_ticks, 3))
        self.noise[has] = plan.noise[self.sample[has], :3]
        self._dropped_step = taken[plan.dropped]
        self._k = k

    def n_dropped(self, n_ticks: int) -> int:
        """Samples lost in dropouts whose instants fall at or before tick ``n_ticks - 1``."""
        return int(np.sum(self._dropped_step <= (n_ticks - 1) * self._k))


def draw_inputs(scenario: Scenario, n_ticks: int) -> tuple[np.ndarray, MocapFeed]:
    """Everything random of a run, drawn before it: the disturbance series (n_ticks k, 8)
    from the seed's first child stream and the motion-capture feed from the second (the
    harness and the whole runs of `gnc.sim.batch` draw them here alike)."""
    k = scenario.steps_per_control
    seeds = np.random.SeedSequence(scenario.seed).spawn(2)
    env = disturbance_series(
        scenario.disturbance, np.random.default_rng(seeds[0]), n_ticks * k, scenario.plant_dt
    )
    mc = scenario.mocap
    mocap = Mocap(
        [mc.pos_std_m, mc.pos_std_m, mc.yaw_std_rad],
        rng=np.random.default_rng(seeds[1]),
        rate_hz=mc.rate_hz,
        latency_s=mc.latency_s,
        dropout_rate=mc.dropout_prob,
    )
    return env, MocapFeed(mocap, n_ticks, k, scenario.plant_dt)


def goal_sequencer(scenario: Scenario) -> GoalSequencer:
    """The DP goal sequencer of a goal scenario (margins: 3 sigma of the mocap noise)."""
    goals, mc = scenario.goals, scenario.mocap
    return GoalSequencer(
        np.array([g.eta for g in goals]),
        [g.pos_tol_m for g in goals],
        [g.yaw_tol_rad for g in goals],
        [g.hold_s for g in goals],
        [g.timeout_s for g in goals],
        # The sequencer decides on the estimate; a 3-sigma margin of the motion-capture noise
        # makes its decision hold for the true pose too (none for the 'truth' observer).
        pos_margin_m=0.0 if scenario.observer == "truth" else 3.0 * mc.pos_std_m,
        yaw_margin_rad=0.0 if scenario.observer == "truth" else 3.0 * mc.yaw_std_rad,
    )


def _state_slice(stack: ControlStack, port: str) -> slice:
    """Where the tick state ``port`` lies in the packed state (`gnc.tick.tick_layout`)."""
    off = 0
    for name, size, _src in stack.tick_layout.state:
        if name == port:
            return slice(off, off + int(size))
        off += int(size)
    raise ArgumentError(f"{stack.tick_name} has no state {port!r}: rebuild the vessel bundle")


def mission_sequencer(scenario: Scenario) -> MissionSequencer:
    """The mission sequencer of a mission scenario (margins as `goal_sequencer`)."""
    mc = scenario.mocap
    truth = scenario.observer == "truth"  # margins as `goal_sequencer`
    return MissionSequencer(
        scenario.legs,
        scenario.x0,
        control_dt=scenario.control_dt,
        basin=scenario.basin,
        pos_margin_m=0.0 if truth else 3.0 * mc.pos_std_m,
        yaw_margin_rad=0.0 if truth else 3.0 * mc.yaw_std_rad,
    )


def _mission_tick(
    mission: MissionSequencer,
    t: float,
    x_hat: np.ndarray,
    part: dict[str, np.ndarray],
    codes: dict[str, float],
    row: np.ndarray,
) -> None:
    """Let the mission set this tick's mode and references; note them in ``row``:
    ``[mode, leg, goal (3), nu_d_dot (3), wp_from (2), wp_to (2), U_d]`` (NaN: not the
    current leg's kind)."""
    mission.update(t, x_hat)
    mode = mission.mode
    part["mode"][0] = codes[mode]
    part["eta_r"][:] = mission.eta_r
    part["nu_d"][:] = mission.nu_d
    part["nu_d_dot"][:] = mission.nu_d_dot
    part["wp_from"][:] = mission.wp_from
    part["wp_to"][:] = mission.wp_to
    part["U_d"][:] = mission.U_d
    row[0], row[1] = codes[mode], mission.leg
    if mode == "dp":
        row[2:5] = mission.eta_r
    row[5:8] = mission.nu_d_dot if mode == "velocity" else 0.0
    if mode == "path":
        row[8:10], row[10:12], row[12] = mission.wp_from, mission.wp_to, mission.U_d[0]


def mission_arrays(rows: np.ndarray) -> dict[str, np.ndarray]:
    """Log channels of a mission from the `_mission_tick` rows."""
    return {
        "mode": rows[:, 0],
        "leg": rows[:, 1],
        "goal": rows[:, 2:5],
        "nu_d_dot": rows[:, 5:8],
        "wp_from": rows[:, 8:10],
        "wp_to": rows[:, 10:12],
        "U_d": rows[:, 12],
    }


def initial_reference(stack: ControlStack, scenario: Scenario, mode: str) -> np.ndarray:
    """The tick's reference vector before the first tick (`gnc.tick.tick_layout` ``ref``).

    ``mode`` the start mode's code, ``eta_r`` the initial pose, ``nu_d`` the initial body
    velocity, the passive observer's ``omega_wave`` the scenario's sea peak frequency
    [rad/s] (0: calm); everything else zero.
    """
    x0 = np.asarray(scenario.x0, dtype=float)
    ref = np.zeros(sum(int(size) for _name, size in stack.tick_layout.ref))
    off = 0
    for name, size in stack.tick_layout.ref:
        part = ref[off : off + int(size)]
        off += int(size)
        if name == "mode":
            part[0] = Mode.parse(mode)
        elif name == "omega_wave":  # the passive observer's wave model
            part[0] = 0.0 if scenario.sea is None else scenario.sea.omega_p
        elif name == "eta_r":
            part[:] = x0[:3]
        elif name == "nu_d":
            part[:] = x0[3:]
    return ref


def channel_units(arrays: dict[str, np.ndarray]) -> dict[str, str]:
    """The unit of each log channel in ``arrays``, from the channel registry
    (`gnc.rt.log_channels.REGISTRY`, which also gives frames and descriptions).

    Raises
    ------
    ArgumentError
        A channel the registry does not know.
    """
    out = {}
    for name, values in arrays.items():
        d = lookup(name, np.shape(values)[1:])
        if d is None:
            raise ArgumentError(f"log channel {name!r} is not in gnc.rt.log_channels.REGISTRY")
        out[name] = d.unit
    return out


def _leg_modes(controller: str) -> dict[str, Mode]:
    """The modes DP and path legs run in on ``controller`` (``mpc``: ``mpc``, ``mpc_path``)."""
    mpc = controller == "mpc"
    return {"dp": Mode.MPC if mpc else Mode.DP, "path": Mode.MPC_PATH if mpc else Mode.PATH}


def start_mode(scenario: Scenario, controller: str) -> str:
    """The mode label a run starts in: the scenario's mode, DP and path legs on the
    ``controller``'s modes."""
    leg_mode = _leg_modes(controller).get(scenario.mode)
    return scenario.mode if leg_mode is None else leg_mode.label


def mode_codes(controller: str) -> dict[str, float]:
    """Mode code of each mission leg kind (and every mode label) for ``controller``."""
    codes = {m.label: float(m) for m in Mode}
    codes.update({kind: float(m) for kind, m in _leg_modes(controller).items()})
    return codes


def run_meta(
    scenario: Scenario,
    manifest: Any,
    stack: ControlStack,
    arrays: dict[str, np.ndarray],
    feed: MocapFeed,
    n_used: int,
    *,
    bundle_hash: object,
    legs: list[dict],
    mission: bool,
    controller: str,
) -> dict[str, Any]:
    """The meta block of a run's log (the harness's and the whole runs' alike).

    Parameters
    ----------
    scenario : Scenario
    manifest : gnc.rt.manifest.Manifest
        The vessel bundle's manifest.
    stack : ControlStack
        The run's stack (azimuth names).
    arrays : dict
        The log channels (``pose_accepted``, ``mpc_fallback``).
    feed : MocapFeed
    n_used : int
        Ticks run.
    bundle_hash : object
        The runtime's content hash.
    legs : list of dict
        The sequencer's finished legs: ``index``, ``kind`` (missions), ``t_start``, ``t_end``
        [s], ``passed``.
    mission : bool
        The run was a mission (``mission_legs`` added).
    controller : {'pid', 'mpc'}

    Returns
    -------
    dict
    """
    pose_valid = feed.sample[:n_used] >= 0
    gated = int(np.sum(pose_valid & (arrays["pose_accepted"] < 0.5)))
    meta: dict[str, Any] = {
        "scenario": scenario.to_dict(),
        "bundle_hash": bundle_hash,
        "vessel_display_name": manifest.display_name,
        "force_labels": list(manifest.layout.labels),
        "thruster_names": list(manifest.layout.names),
        "azimuth_names": stack.azimuth_names,
        "sequencer_legs": [
            {k: leg[k] for k in ("index", "t_start", "t_end", "passed")} for leg in legs
        ],
        "pose_gated": gated if scenario.observer == "ekf" else 0,
        "pose_invalid": 0,
        "mocap_dropped": feed.n_dropped(n_used),
        "controller": controller,
    }
    if "mpc_fallback" in arrays:
        meta["mpc_fallbacks"] = int(np.sum(arrays["mpc_fallback"] > 0.5))
    if mission:
        meta["mission_legs"] = [
            {k: leg[k] for k in ("index", "kind", "t_start", "t_end", "passed")} for leg in legs
        ]
    return meta


def run(
    scenario: Scenario,
    rt: Any,
    *,
    progress: bool = False,
    controller: str | None = None,
    on_tick: Callable[..., None] | None = None,
) -> RunResult:
    """Run one scenario on a runtime of the vessel bundle.

    Parameters
    ----------
    scenario : Scenario
    rt : runtime
        ``gnc.rt.runtime.load(...)`` of `gnc.bundles.vessel_bundle` (or ``casadi_runtime``);
        its ``manifest.control_dt`` and ``plant_dt`` must match the scenario's rates.
    progress : bool
        Show a progress bar (simulated ticks).
    on_tick : callable, optional
        Called after every tick as ``on_tick(t=, row=, act=, goal=, leg=)``: time [s], the
        period's ``row`` (`gnc.rt.manifest.TickLayout.row` order), the basin plant's ``act``
        (None on the ideal plant), the DP goal (NaN off DP legs) and the leg index, as views of
        the run's own arrays (written once, never copied); it must not block (the live view,
        `gnc.view.feed.SimTap`, only queues them).
    controller : {'pid', 'mpc'}, optional
        The controller of DP goals and legs and of path legs: ``mpc`` runs them in modes
        ``mpc`` and ``mpc_path`` (the MPC tick of an MPC bundle, `gnc.tick_mpc`), ``pid`` in
        ``dp`` and ``path``; default ``mpc`` on an MPC bundle, else ``pid``.

    Returns
    -------
    RunResult
    """
    manifest = rt.manifest.require_vessel("a simulation run")
    controller = controller or ("mpc" if manifest.mpc is not None else "pid")
    if controller not in ("pid", "mpc"):
        raise ArgumentError(f"controller must be 'pid' or 'mpc', got {controller!r}")
    if manifest.vessel != scenario.vessel:
        raise ArgumentError(
            f"the runtime is for {manifest.vessel!r}, the scenario for {scenario.vessel!r}"
        )
    for key, want in (("plant_dt", scenario.plant_dt), ("control_dt", scenario.control_dt)):
        have = float(getattr(manifest, key))
        if abs(have - want) > 1e-12:
            raise ArgumentError(f"bundle {key} = {have} s but the scenario needs {want} s")
    k = scenario.steps_per_control
    n_ticks = round(scenario.duration_s / scenario.control_dt) + 1
    env, feed = draw_inputs(scenario, n_ticks)
    env = env.reshape(-1)
    mode0 = start_mode(scenario, controller)  # an MPC tick without MPC: the stack refuses
    stack = ControlStack(rt, observer=scenario.observer, mode=mode0)
    x0 = np.asarray(scenario.x0, dtype=float)
    stack.reset(x0[:3], x0[3:])
    kind = scenario.plant.kind
    basin = kind in ("basin", "hifi")  # both tiers carry actuator states and p_plant
    key = kind if basin else str(scenario.plant_dof)
    if key not in stack.tick_layout.period:
        raise ArgumentError(
            f"the bundle has no {key!r} plant period: rebuild it"
            + (" with a hydrodynamic database (vessel_bundle(hydro=...))" if key == "hifi" else "")
        )
    period = rt[stack.tick_layout.period[key]]
    row_layout = stack.tick_layout.row
    rows = np.full((n_ticks, sum(int(n) for _name, n in row_layout)), np.nan)
    poses = np.empty(3 * (n_ticks * k + 1))  # true pose after every plant step
    poses[0:3] = x0[:3]
    # Per tick n the period reads env row n, writes its log row and its plant steps' poses
    # into row n of the run's arrays, and carries plant and tick state over to tick n + 1
    # (gnc.rt.stepping: on the compiled library, C pointers into these arrays, no copy).
    bound = {
        "env": env.reshape(n_ticks, 8 * k),
        "row": rows,
        "poses": poses[3:].reshape(n_ticks, 3 * k),  # row n: the poses of period n's steps
    }
    feedback = {"x_next": "x", "s_next": "s"}
    acts = None
    if basin:
        acts = np.full((n_ticks, int(np.prod(period.info.outputs["act"]))), np.nan)
        bound["act"] = acts
        feedback["a_next"] = "a"
    ref0 = initial_reference(stack, scenario, mode0)
    mission = mission_sequencer(scenario) if scenario.is_mission else None
    dp = scenario.mode == "dp" and mission is None
    ref_series = None if dp or mission else scenario.velocity_reference(n_ticks)
    if ref_series is not None:  # a velocity profile: every tick's reference known up front
        ref_rows = np.repeat(ref0[None, :], n_ticks, axis=0)
        ref_parts = _ref_parts(stack, ref_rows)
        ref_parts["nu_d"][:] = ref_series[:, 0:3]
        ref_parts["nu_d_dot"][:] = ref_series[:, 3:6]
        bound["ref"] = ref_rows
    with stepper(period, rows=bound, feedback=feedback) as st:
        return _run_ticks(
            scenario, rt, manifest, stack, st, controller, n_ticks, k, x0, basin, kind, feed,
            rows, poses, acts, ref0, mission, dp, ref_series, progress, on_tick,
        )  # fmt: skip


def _ref_parts(stack: ControlStack, ref: np.ndarray) -> dict[str, np.ndarray]:
    """Views of the tick reference's parts (`gnc.tick.tick_layout` ``ref``) in ``ref``
    (one vector, or one row per tick)."""
    part, off = {}, 0
    for name, size in stack.tick_layout.ref:
        part[name] = ref[..., off : off + int(size)]
        off += int(size)
    return part


def _run_ticks(
    scenario: Scenario,
    rt: Any,
    manifest: Any,
    stack: ControlStack,
    st: Any,
    controller: str,
    n_ticks: int,
    k: int,
    x0: np.ndarray,
    basin: bool,
    kind: str,
    feed: MocapFeed,
    rows: np.ndarray,
    poses: np.ndarray,
    acts: np.ndarray | None,
    ref0: np.ndarray,
    mission: MissionSequencer | None,
    dp: bool,
    ref_series: np.ndarray | None,
    progress: bool,
    on_tick: Callable[..., None] | None,
) -> RunResult:
    """The ticks of `run` on the period's stepper ``st``, then the log and the metrics."""
    row_layout = stack.tick_layout.row
    ins = st.inputs  # the stepper's own buffers of the inputs not bound to rows
    x = st.current_at("x", 0)
    x[:] = 0.0
    if scenario.plant_dof == 6:
        x[list(STATE3_INDEX)] = x0
    else:
        x[:] = x0
    t_in = None
    if basin:
        st.current_at("a", 0)[:] = 0.0  # at rest, servos at 0
        if kind == "hifi":
            from gnc.sim.hifi_inputs import hifi_plant_vector, load_hydro, sea_wave_vector

            record = manifest.hifi
            if record is None:
                raise ArgumentError("the bundle has no hifi plant: rebuild it with a database")
            p_plant = hifi_plant_vector(
                fleet.load(scenario.vessel), scenario.plant, scenario.plant_dt, record
            )
            db = load_hydro(scenario.vessel, scenario.plant.hydro)
            ins["wave"][:] = sea_wave_vector(scenario.sea, db, record, scenario.wind)
            t_in = ins["t"]
        else:
            p_plant = plant_vector(fleet.load(scenario.vessel), scenario.plant, scenario.plant_dt)
        if p_plant.shape != ins["p_plant"].shape:
            raise ArgumentError(
                f"the bundle's basin plant takes {ins['p_plant'].size} parameters, the "
                f"{scenario.vessel} fleet entry gives {p_plant.size}: rebuild the bundle"
            )
        ins["p_plant"][:] = p_plant
    pose, pose_valid = ins["pose"], ins["pose_valid"]
    pose[:] = 0.0
    pose_valid[:] = 0.0
    st.current_at("s", 0)[:] = stack.state
    thruster_names = list(manifest.layout.names)
    health = scenario.health_mask(n_ticks, thruster_names)
    mask = ins["mask"]
    mask[:] = health[0]
    changes = set(np.flatnonzero(np.any(np.diff(health, axis=0) != 0, axis=1)) + 1)
    part = None
    if "ref" in ins:
        ins["ref"][:] = ref0
        part = _ref_parts(stack, ins["ref"])
    seq = goal_sequencer(scenario) if dp else None
    legs = np.full(n_ticks, np.nan)
    goals = np.full((n_ticks, 3), np.nan)
    n_goals = len(scenario.goals)
    leg_of_tick = [0] * n_ticks if dp else None  # the sequencer's leg after each tick's update
    if mission is not None:
        codes = mode_codes(controller)
        # the LOS state inside the packed state: [ILOS integral, last r_d] (gnc.control.los)
        y_int = _state_slice(stack, "y_int")
        mission_log = np.full((n_ticks, 2 + 3 + 3 + 2 + 2 + 1), np.nan)
    x_hat = x0
    # per-tick hot path: Python ints and floats of the mocap plan, and memoryviews of the
    # run's arrays (a float in or out without a NumPy scalar; the same doubles): the pose is
    # summed and wrapped in float arithmetic, as NumPy's elementwise add does it, and the
    # sequencers read the estimate x_hat = rows[n, 6:12] of the last tick through a view
    sample_step, noise = feed.step.tolist(), feed.noise.tolist()
    poses_mv, pose_mv = memoryview(poses), memoryview(pose)
    rows_mv = memoryview(rows).cast("B").cast("d")
    width = rows.shape[1]
    leg_set = -1  # the leg whose goal eta_r holds
    valid_set = 0.0  # the value pose_valid holds
    step = st.step
    plant_dt = scenario.plant_dt
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_ticks, unit="tick", desc=scenario.name, leave=False)
    n = 0
    done = False
    for n in range(n_ticks):
        t_n = n * k * plant_dt
        if seq is not None:
            goal = seq.update(t_n, x_hat)
            leg_n = seq.leg  # n_goals once done
            if leg_n != leg_set:  # a goal changes only with its leg
                part["eta_r"][:] = goal  # type: ignore[index]
                leg_set = leg_n
            leg_of_tick[n] = leg_n  # type: ignore[index]
            done = leg_n >= n_goals
        elif mission is not None:
            _mission_tick(mission, t_n, x_hat, part, codes, mission_log[n])  # type: ignore[arg-type]
            if mission.reset_integral:
                # a new segment restarts the integral; a path leg's first tick also the r_d
                # memory of the rate limit (the vessel comes out of another mode at rest)
                st.current_at("s", n)[y_int if mission.segment == 0 else y_int.start] = 0.0
            done = mission.done
        i = 3 * sample_step[n]
        if i >= 0:
            zx, zy, zpsi = noise[n]
            pose_mv[0] = poses_mv[i] + zx
            pose_mv[1] = poses_mv[i + 1] + zy
            pose_mv[2] = wrap_float(poses_mv[i + 2] + zpsi)
            if valid_set != 1.0:
                pose_valid[0] = valid_set = 1.0
        elif valid_set != 0.0:
            pose_valid[0] = valid_set = 0.0
        if t_in is not None:
            t_in[0] = t_n
        if n in changes:
            mask[:] = health[n]
        step(n)
        x_hat = rows_mv[n * width + 6 : n * width + 12]
        if on_tick is not None:  # e.g. the live view (gnc.view.feed.SimTap)
            if seq is not None:
                legs[n] = leg_n
                goals[n] = goal
            on_tick(
                t=n * k * scenario.plant_dt,
                row=rows[n],
                act=None if acts is None else acts[n],
                goal=goals[n] if mission is None else mission_log[n, 2:5],
                leg=legs[n] if mission is None else mission_log[n, 1],
            )
        if bar is not None:
            bar.update(1)
        if done:
            break
        if n % _CHECK_EVERY == 0 and not math.isfinite(float(st.current_at("x", n + 1).sum())):
            raise ArgumentError(
                f"the plant state became non-finite by t = {(n + 1) * scenario.control_dt:.2f} s"
            )
    if bar is not None:
        bar.close()
    if not np.all(np.isfinite(rows[: n + 1])):
        bad = int(np.flatnonzero(~np.all(np.isfinite(rows[: n + 1]), axis=1))[0])
        raise ArgumentError(
            f"the closed loop became non-finite at t = {bad * scenario.control_dt:.2f} s"
        )
    n_used = n + 1
    arrays = log_arrays(rows[:n_used], row_layout, stack, scenario, feed, poses, n_used, k)
    if mission is not None:
        arrays.update(mission_arrays(mission_log[:n_used]))
    elif dp:
        leg_idx = np.array(leg_of_tick[:n_used], dtype=np.int64)
        legs[:n_used] = leg_idx  # leg_n = n_goals once done; the goal then the last one
        goals[:n_used] = seq.poses[np.minimum(leg_idx, n_goals - 1)]  # type: ignore[union-attr]
        arrays["goal"] = goals[:n_used]
        arrays["leg"] = legs[:n_used]
    else:
        arrays["nu_d_dot"] = ref_series[:n_used, 3:6]
        arrays["leg"] = scenario.segment_index(n_used)
    arrays["health"] = health[:n_used]
    if acts is not None:
        nf, n_az = arrays["f"].shape[1], len(stack.azimuth_names)
        arrays["f_act"] = acts[:n_used, :nf]
        arrays["alpha_act"] = acts[:n_used, nf : nf + n_az]
        arrays.setdefault("alpha_cmd", acts[:n_used, nf + n_az :])
    legs_done = [] if seq is None and mission is None else [
        {"index": r.index, "kind": getattr(r, "kind", None), "t_start": r.t_start,
         "t_end": r.t_end, "passed": r.passed}
        for r in (seq or mission).results  # type: ignore[union-attr]
    ]  # fmt: skip
    meta_out = run_meta(
        scenario, manifest, stack, arrays, feed, n_used, bundle_hash=getattr(rt, "hash", None),
        legs=legs_done, mission=mission is not None, controller=controller,
    )  # fmt: skip
    scenario_dict = meta_out["scenario"]
    units = channel_units(arrays)
    log = RunLog.from_arrays(arrays, units, meta=meta_out)
    metrics = scenario_metrics(log, scenario_dict)
    _log.info("%s: %d ticks, passed=%s", scenario.name, n_used, metrics.passed)
    return RunResult(log=log, metrics=metrics)


def log_arrays(
    rows: np.ndarray,
    row_layout: list,
    stack: ControlStack,
    scenario: Scenario,
    feed: MocapFeed,
    poses: np.ndarray,
    n_used: int,
    k: int,
) -> dict[str, np.ndarray]:
    """Named channels from the period rows, plus time, pose measurements and hardware angles."""
    arrays: dict[str, np.ndarray] = {"t": np.arange(n_used) * k * scenario.plant_dt}
    off = 0
    for name, size in row_layout:
        block = rows[:, off : off + int(size)]
        arrays[_ROW_CHANNEL.get(name, name)] = block[:, 0] if int(size) == 1 else block
        off += int(size)
    step = feed.step[:n_used]
    meas = np.full((n_used, 3), np.nan)
    has = step >= 0
    meas[has] = poses.reshape(-1, 3)[step[has]] + feed.noise[:n_used][has]
    meas[has, 2] = wrap_angle(meas[has, 2])
    arrays["pose_meas"] = meas
    # the servo angles the hardware would command: the allocator's own where it has them
    # (held at zero force, kept in the servo range), else derived from the forces
    arrays["alpha"] = azimuth_angle_series(
        arrays["f"], stack.layout, angles=arrays.get("alpha_cmd")
    )
    return arrays
