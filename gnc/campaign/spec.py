"""The campaign file: a base scenario, varied parameters, a sampling design, requirements.

A campaign file (TOML, read by the strict loader `gnc.rt.configfile`)::

    name = "four_corner_mismatch"
    scenario = "../scenarios/four_corner_basin.toml"   # relative to this file
    plant = "basin"          # optional plant preset (gnc.sim.presets), before the parameters
    method = "lhs"           # grid | lhs | sobol | random
    samples = 64             # points of lhs / sobol / random (a grid: its product)
    replicates = 1           # noise seeds per point
    seed = 0                 # of the design and of every run's seed
    executor = "harness"     # harness | whole | auto (gnc.campaign.runner.EXECUTORS)

    [fixed]                  # parameters set to one value in every run
    max_duration_s = 60.0

    [parameters]             # varied: name = {distribution, low, high, mean, std, values, n}
    "plant.hull.mass_scale" = { distribution = "uniform", low = 0.8, high = 1.2 }
    "mocap.latency_s" = { distribution = "choice", values = [0.0, 0.02, 0.04] }

    [[requirements]]         # Signal Temporal Logic over the run's signals (gnc.campaign.stl)
    name = "hold_after_20s"
    formula = "always((leg_time >= 20) implies (pos_err < 0.25))"

A parameter name is a path into the scenario (`gnc.sim.scenario.Scenario.to_dict`): a field
(``observer``, ``max_duration_s``), a sub-table's field (``mocap.dropout_prob``,
``plant.hull.mass_scale``, ``plant.actuators.time_constant_s``, ``sea.Hs`` where the scenario
has a ``[sea]``), one element of a vector (``plant.hull.damping_scale[1]``,
``disturbance.current_ned[0]``, ``goals[2].pos_tol_m``), or a derived one:
``current.speed_m_s`` and ``current.direction_deg`` (the mean current in NED, degrees from north
towards east), ``failure.<thruster>`` (the time [s] at which that thruster fails; negative: it
does not). Values are in the field's unit. `parameter_names` lists them for a scenario.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from gnc.campaign.sampling import METHODS, Parameter, design, run_seed
from gnc.campaign.stl import Requirement
from gnc.errors import ArgumentError, GncError
from gnc.rt import configfile
from gnc.rt.configfile import ArrayOf, Float, Int, Passthrough, Str, Table
from gnc.sim.scenario import Scenario

__all__ = ["CampaignSpec", "RunPlan", "apply_parameters", "parameter_names"]

#: Scenario fields that fix the compiled bundle or the run's identity: not campaign parameters.
_FIXED_FIELDS = frozenset(
    {"name", "vessel", "plant_dt", "control_rate_hz", "plant_dof", "plant.kind", "plant.hydro"}
)
#: One step of a parameter path: a name, an index ``[i]`` or a dot.
_TOKEN = re.compile(r"([A-Za-z_]\w*)|\[(\d+)\]|\.")


def _leaves(obj: object, prefix: str) -> list[str]:
    if isinstance(obj, dict):
        out: list[str] = []
        for k, v in obj.items():
            if k == "kind" and prefix.startswith("legs"):
                continue
            out += _leaves(v, f"{prefix}.{k}" if prefix else str(k))
        return out
    if isinstance(obj, (list, tuple)):
        out = []
        for i, v in enumerate(obj):
            out += _leaves(v, f"{prefix}[{i}]")
        return out
    return [] if prefix in _FIXED_FIELDS else [prefix]


def _derived(scenario: Scenario) -> list[str]:
    from gnc.models import fleet

    names = ["current.speed_m_s", "current.direction_deg"]
    names += [f"failure.{t.name}" for t in fleet.load(scenario.vessel).thrusters]
    return names


def parameter_names(scenario: Scenario) -> tuple[str, ...]:
    """Every parameter name a campaign on ``scenario`` may vary or fix (module docstring)."""
    return (*_leaves(_listed(scenario.to_dict()), ""), *_derived(scenario))


def _listed(obj: object) -> object:
    """A deep copy with tuples as lists (mutable, JSON-like)."""
    if isinstance(obj, dict):
        return {k: _listed(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_listed(v) for v in obj]
    return obj


def _path(name: str) -> list[str | int]:
    parts: list[str | int] = []
    pos = 0
    for m in _TOKEN.finditer(name):
        if m.start() != pos:
            break
        pos = m.end()
        if m.group(1) is not None:
            parts.append(m.group(1))
        elif m.group(2) is not None:
            parts.append(int(m.group(2)))
    if pos != len(name):
        raise ArgumentError(f"parameter name {name!r} is not a path like plant.hull.mass_scale")
    return parts


def _coerce(old: object, value: object, name: str) -> object:
    """``value`` in the type of the base value it replaces (int fields stay int)."""
    if isinstance(old, bool):
        return bool(value)
    if isinstance(old, int) and isinstance(value, float):
        if not math.isfinite(value):
            raise ArgumentError(f"parameter {name} must be finite, got {value!r}")
        return round(value)
    return value


def _unknown(name: str, valid: tuple[str, ...]) -> ArgumentError:
    close = difflib.get_close_matches(name, valid, 1, 0.5)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return ArgumentError(f"unknown campaign parameter {name!r}{hint}; valid: {', '.join(valid)}")


def apply_parameters(
    scenario: Scenario, values: dict[str, object], *, valid: tuple[str, ...] | None = None
) -> Scenario:
    """``scenario`` with the named parameters set (module docstring for the names);
    ``valid``: `parameter_names` of ``scenario`` if already known.

    Raises
    ------
    gnc.errors.ArgumentError
        An unknown name (the message lists the valid ones), or a value the scenario refuses.
    """
    valid = parameter_names(scenario) if valid is None else valid
    d = _listed(scenario.to_dict())
    failures = [list(f) for f in d["thruster_failures"]]
    for name, value in values.items():
        if name not in valid:
            raise _unknown(name, valid)
        if isinstance(value, float) and not math.isfinite(value):
            raise ArgumentError(f"parameter {name} must be finite, got {value!r}")
        if name.startswith("current."):
            vn, ve = d["disturbance"]["current_ned"]
            speed, direction = math.hypot(vn, ve), math.atan2(ve, vn)
            if name == "current.speed_m_s":
                speed = float(value)
            else:
                direction = math.radians(float(value))
            d["disturbance"]["current_ned"] = [
                speed * math.cos(direction),
                speed * math.sin(direction),
            ]
            continue
        if name.startswith("failure."):
            thruster = name.partition(".")[2]
            failures = [f for f in failures if f[1] != thruster]
            if float(value) >= 0.0:
                failures.append([float(value), thruster])
            continue
        parts = _path(name)
        node = d
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = _coerce(node[parts[-1]], value, name)
    d["thruster_failures"] = sorted(failures)
    try:
        return Scenario.from_dict(d)
    except GncError as exc:
        shown = ", ".join(f"{k} = {v!r}" for k, v in values.items())
        raise ArgumentError(f"scenario with {shown}: {exc}") from None


@dataclass(frozen=True)
class RunPlan:
    """One run of a campaign: its id, design point, replicate, seed, values and scenario."""

    run_id: int
    sample: int
    replicate: int
    seed: int
    values: dict
    scenario: Scenario


_PARAM_SPEC = Table(
    {
        "distribution": Str(choices=("uniform", "normal", "choice")),
        "low": Float(),
        "high": Float(),
        "mean": Float(),
        "std": Float(min=0.0),
        "values": Passthrough(),
        "n": Int(min=2),
    }
)
_SCHEMA = Table(
    {
        "name": Str(),
        "scenario": Str(),
        "plant": Str(choices=("ideal", "basin", "hifi")),
        "method": Str(choices=METHODS),
        "samples": Int(min=1, max=10_000_000),
        "replicates": Int(min=1, max=100_000),
        "seed": Int(min=0),
        "stl_rate_hz": Float(min=0.0),
        "keep_worst": Int(min=0),
        "executor": Str(choices=("harness", "whole", "auto")),
        "fixed": Table(extra=True),
        "parameters": Table(extra=True),
        "requirements": ArrayOf(
            Table({"name": Str(), "formula": Str()}, required=("name", "formula"))
        ),
    },
    required=("name", "scenario"),
)


@dataclass(frozen=True)
class CampaignSpec:
    """A campaign, as data (module docstring for the file).

    Parameters
    ----------
    name : str
    scenario : Scenario
        The base scenario (plant preset applied, ``fixed`` values set).
    parameters : tuple of Parameter
    method : {'grid', 'lhs', 'sobol', 'random'}
    samples : int or None
        Design points (``None`` on a grid: its product).
    replicates : int
        Runs per design point, each with its own seed.
    seed : int
        Seed of the design and of the runs' seeds (`gnc.campaign.sampling.run_seed`).
    requirements : tuple of Requirement
    stl_rate_hz : float
        Rate [Hz] at which the requirements are monitored (the log decimated to it); 0: the
        log's own rate (the control rate).
    keep_worst : int
        Logs of the k runs with the lowest robustness kept by default.
    fixed : dict
        The ``[fixed]`` values (already in ``scenario``; kept for the record).
    executor : {'harness', 'whole', 'auto'}
        How each run is executed (`gnc.campaign.runner.EXECUTORS`).
    """

    name: str
    scenario: Scenario
    parameters: tuple[Parameter, ...] = ()
    method: str = "lhs"
    samples: int | None = 16
    replicates: int = 1
    seed: int = 0
    requirements: tuple[Requirement, ...] = ()
    stl_rate_hz: float = 10.0
    keep_worst: int = 5
    fixed: dict = field(default_factory=dict)
    executor: str = "harness"

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", tuple(self.parameters))
        object.__setattr__(self, "requirements", tuple(self.requirements))
        valid = parameter_names(self.scenario)
        seen: set[str] = set()
        for p in self.parameters:
            if p.name not in valid:
                raise _unknown(p.name, valid)
            if p.name in seen:
                raise ArgumentError(f"parameter {p.name} is given twice")
            seen.add(p.name)
        names = [r.name for r in self.requirements]
        if len(set(names)) != len(names):
            raise ArgumentError(f"requirement names must be unique, got {names}")
        if self.executor not in ("harness", "whole", "auto"):
            raise ArgumentError(
                f"executor must be one of harness, whole, auto, got {self.executor!r}"
            )
        if self.method not in METHODS:
            raise ArgumentError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")

    @classmethod
    def from_toml(cls, path: str | Path) -> CampaignSpec:
        """Read a campaign file; the base scenario path is relative to the file."""
        from gnc.sim.presets import apply_preset

        path = Path(path)
        data = configfile.read_toml(path, what="campaign file")
        data = configfile.validate(data, _SCHEMA, source=f"campaign file {path}")
        try:
            base = Scenario.from_toml(path.parent / data["scenario"])
            if "plant" in data:
                base = apply_preset(base, data["plant"])
            fixed = dict(data.get("fixed", {}))
            base = apply_parameters(base, fixed)
            params = []
            for name, table in data.get("parameters", {}).items():
                table = configfile.validate(
                    table, _PARAM_SPEC, source=f"campaign file {path} [parameters] {name}"
                )
                params.append(Parameter(name=name, **table))
            reqs = tuple(Requirement(**r) for r in data.get("requirements", ()))
            return cls(
                name=data["name"],
                scenario=base,
                parameters=tuple(params),
                method=data.get("method", "lhs"),
                samples=data.get("samples", None if data.get("method") == "grid" else 16),
                replicates=data.get("replicates", 1),
                seed=data.get("seed", 0),
                requirements=reqs,
                stl_rate_hz=data.get("stl_rate_hz", 10.0),
                keep_worst=data.get("keep_worst", 5),
                fixed=fixed,
                executor=data.get("executor", "harness"),
            )
        except GncError as exc:
            raise ArgumentError(f"campaign file {path}: {exc}") from None

    def to_dict(self) -> dict:
        """JSON form: the base scenario, the design and the requirements."""
        return {
            "name": self.name,
            "scenario": self.scenario.to_dict(),
            "parameters": [
                {k: v for k, v in vars(p).items() if v not in (None, ())} for p in self.parameters
            ],
            "method": self.method,
            "samples": self.samples,
            "replicates": self.replicates,
            "seed": self.seed,
            "requirements": [{"name": r.name, "formula": r.formula} for r in self.requirements],
            "stl_rate_hz": self.stl_rate_hz,
            "keep_worst": self.keep_worst,
            "fixed": self.fixed,
            "executor": self.executor,
        }

    @property
    def fingerprint(self) -> str:
        """SHA-256 of `to_dict` (a results folder belongs to one campaign)."""
        text = json.dumps(self.to_dict(), sort_keys=True, default=list)
        return hashlib.sha256(text.encode()).hexdigest()

    def plan(self) -> list[RunPlan]:
        """Every run: design point ``i``, replicate ``r`` is run ``i * replicates + r``; its
        seed (scenario and sea) is `run_seed` of it unless ``seed`` is a parameter."""
        points = design(self.parameters, method=self.method, samples=self.samples, seed=self.seed)  # type: ignore[arg-type]
        runs = []
        valid = parameter_names(self.scenario)
        for i, values in enumerate(points):
            for r in range(self.replicates):
                rid = i * self.replicates + r
                seed = run_seed(self.seed, rid)
                full = {"seed": seed, **values}
                if self.scenario.sea is not None and "sea.seed" not in values:
                    full["sea.seed"] = seed
                sc = apply_parameters(self.scenario, full, valid=valid)
                runs.append(RunPlan(rid, i, r, int(full["seed"]), dict(values), sc))
        return runs
