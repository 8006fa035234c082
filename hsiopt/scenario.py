"""Scenarios for ``hsiopt plan`` and ``hsiopt run``: one JSON object, or a :class:`Scenario` in code.

Schema (format version 2; see docs/planner.md for the full description)::

    {
      "format_version": 2,
      "n_agents": 50,
      "current": {"vertices": [[0, 0], [10, 0], [5, 8]], "scale": 1.0, "theta_deg": 0.0,
                  "centroid": [0.0, 0.0]},
      "desired": {"vertices": [[...], ...], "scale": 11.6, "theta_deg": 50.0,
                  "centroid": [60.0, 40.0]},
      "horizon": 8,
      "radii": [10, 40, 150],
      "hid": {"Q": 1.0, "R": 100.0, "Qf": 1500.0},
      "kappa": [1e6, 0.05, 2e4],
      "alpha": 0.15, "kp": 0.03,
      "steps_per_goal": 150,
      "planner": "sequential",
      "seed": 0
    }

Required: ``n_agents`` (M; format version 1 called it ``agents``, and version 1 files are still
read), ``current``, ``desired``, ``horizon``, ``radii``. Every other key may be left out and then
takes its value from ``hs.defaults`` (:mod:`hsiopt.config`; the paper's values where it has one):
``hid`` (Q = 1, R = 100, Qf = 1500; also ``"A"``, ``"B"``; a scalar means a multiple of I, a list
the diagonal, a list of lists the full matrix), ``kappa`` = [1e6, 0.05, 2e4], ``alpha`` = 0.15,
``kp`` = 0.03, ``steps_per_goal`` = 150, ``planner`` = "sequential", ``seed`` = 0, the execution
options ``record_every`` = 10, ``initial_spread`` = 0 (standard deviation of a seeded random
perturbation of the initial positions, world units), ``graph_from`` = "target", and the planner
options ``dslqr_method`` = "pruned", ``assignment`` = "squared", ``scale_grid`` = 160,
``cost_index`` = "target" (``"paper"``: the paper's literal sum over l = 0..N-1) and
``connectivity`` = "logdet" (the paper's J_CON; ``"lambda2"``, ``"kirchhoff"``: hsiopt's options).
``provenance`` (optional) records which values come from the paper and which are hsiopt's
choices: ``{"paper": [keys...], "hsiopt": [keys...]}`` with dotted keys such as
``"current.vertices"``; every key named must exist in the scenario. The collision filter
``safety`` = null (ours, not the paper's: ``{"radius": d_safe, "sensing": r, "max_speed": v,
"max_acceleration": a, "mode": "centralised" | "decentralised"}``, all but radius optional; see
docs/safety.md). Unknown keys are errors (they are usually typos).

One validation: :func:`scenario_from_dict` reads the JSON types (an integer-valued JSON number is
an integer) and builds a :class:`Scenario`, whose constructor checks every value, so
``Scenario(n_agents=-5, alpha=float("nan"), ...)`` in code fails exactly as the same file does.

(About 600 lines: the dataclass, its JSON form and the one set of checks both go through belong
together; splitting them would make two homes for the rules.)
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from numbers import Integral, Real
from typing import Any

import numpy as np

from hsiopt._validation import (
    ALPHA,
    COUNT,
    KP,
    NONNEGATIVE,
    SEED,
    Interval,
    Options,
    check_param,
    check_params,
)
from hsiopt.config import defaults
from hsiopt.errors import FileFormatError, InputError, PolygonError, ProblemError

__all__ = ["FORMAT_VERSION", "Scenario", "scenario_from_dict", "load_scenario"]

#: 2: M is ``n_agents`` (version 1: ``agents``; still read), ``kappa`` is optional.
FORMAT_VERSION = 2

_INTENTION_KEYS = ("vertices", "scale", "theta_deg", "centroid")
_HID_KEYS = ("Q", "R", "Qf", "A", "B")

#: Options that default to an entry of hs.defaults (``None`` in the constructor).
_FROM_DEFAULTS = {
    "kappa": "costs.kappa",
    "alpha": "controller.alpha",
    "kp": "controller.kp",
    "steps_per_goal": "controller.steps_per_goal",
    "record_every": "controller.record_every",
    "graph_from": "controller.graph_from",
    "planner": "planner.planner",
    "dslqr_method": "planner.dslqr_method",
    "assignment": "planner.assignment",
    "scale_grid": "planner.scale_grid",
    "cost_index": "planner.cost_index",
    "connectivity": "planner.connectivity",
}

#: Every scalar parameter's constraint (the one definition; limits live in hs.defaults).
_MAGNITUDE = Interval(Real, 0, "limits.max_magnitude")
_CONSTRAINTS = {
    "n_agents": Interval(Integral, 2, "limits.max_scenario_agents"),
    "horizon": Interval(Integral, 1, "limits.max_plan_horizon"),
    "alpha": ALPHA,
    "kp": KP,
    "steps_per_goal": Interval(Integral, 1, "limits.max_controller_steps"),
    "record_every": COUNT,
    "seed": SEED,
    "initial_spread": NONNEGATIVE,
    "graph_from": Options("target", "current"),
    "planner": Options("sequential", "joint"),
    "dslqr_method": Options("exact", "brute", "pruned", "miqp"),
    "assignment": Options("distance", "squared"),
    "scale_grid": Interval(Integral, 2, "limits.max_scale_grid"),
    "cost_index": Options("target", "paper"),
    "connectivity": Options("logdet", "lambda2", "kirchhoff"),
}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: the two intentions, the planner's and the controller's parameters.

    Every parameter left as None takes the entry of ``hs.defaults`` named in the module docstring
    (the paper's values where it has one); every value is checked on construction.

    Parameters
    ----------
    n_agents : int
        M, 2 .. ``limits.max_scenario_agents``.
    current, desired : hsiopt.hid.dynamics.HIDState
        Intentions (vertices in drawn units, theta in radians, centroid in world units).
    horizon : int
        N.
    radii : array_like, shape (m,)
        Communication radius nu of every mode (world units); stored as an ndarray.
    kappa : tuple of 3 floats, optional
        (kappa1, kappa2, kappa3).
    hid : dict, optional
        ``{"Q", "R", "Qf", "A", "B"}``: numbers or arrays (A, B None = identity); missing weights
        from ``hs.defaults``.
    alpha, kp : float, optional
        Controller gains.
    steps_per_goal : int, optional
        Controller steps T per intermediate goal.
    planner : {"sequential", "joint"}, optional
        The paper's planner, or hsiopt's joint scale-and-mode planner.
    seed : int
        Seed of the initial perturbation (``initial_spread``).
    record_every : int, optional
        Keep positions every this many controller steps.
    initial_spread : float
        Standard deviation of the seeded perturbation of p(0), world units.
    graph_from : {"target", "current"}, optional
        Graph of each mode from the target formation or from p(t).
    dslqr_method : {"exact", "brute", "pruned", "miqp"}, optional
        DSLQR method of the sequential planner.
    assignment : {"distance", "squared"}, optional
        Slot assignment metric.
    scale_grid : int, optional
        Scale grid points per step of the joint planner.
    cost_index : {"target", "paper"}, optional
        ``"target"`` (hsiopt) or ``"paper"`` (the paper's sum over l = 0..N-1).
    connectivity : {"logdet", "lambda2", "kirchhoff"}, optional
        ``"logdet"`` (the paper's J_CON) or hsiopt's alternatives.
    safety : hsiopt.swarm.safety.SafetyConfig, optional
        Collision-avoidance filter of the execution (None: the paper's controller alone).
    description : str
        Free text.
    provenance : dict
        ``{"paper": [...], "hsiopt": [...]}``: which keys are the paper's values and which ours.
    source : str
        Where it was loaded from (for messages).

    Examples
    --------
    >>> current = hs.HIDState([[0, 0], [4, 0], [2, 3]], scale=1.0, theta=0.0, centroid=[0, 0])
    >>> desired = hs.HIDState([[0, 0], [4, 0], [4, 4], [0, 4]], 2.5, 0.785, [10, 5])
    >>> scenario = hs.Scenario(n_agents=16, current=current, desired=desired, horizon=4,
    ...                        radii=[1.5, 3.0, 30.0])
    >>> scenario.alpha, scenario.kappa
    (0.15, (1000000.0, 0.05, 20000.0))
    >>> hs.Scenario(n_agents=-5, current=current, desired=desired, horizon=4, radii=[1.5])
    Traceback (most recent call last):
    ...
    hsiopt.errors.InputError: n_agents must be an integer >= 2 and <= 10000, got -5
    """

    n_agents: int
    current: Any
    desired: Any
    horizon: int
    radii: np.ndarray
    kappa: tuple[float, float, float] | None = None
    hid: dict | None = None
    alpha: float | None = None
    kp: float | None = None
    steps_per_goal: int | None = None
    planner: str | None = None
    seed: int = 0
    record_every: int | None = None
    initial_spread: float = 0.0
    graph_from: str | None = None
    dslqr_method: str | None = None
    assignment: str | None = None
    scale_grid: int | None = None
    cost_index: str | None = None
    connectivity: str | None = None
    safety: Any = None
    description: str = ""
    provenance: dict = field(default_factory=dict, compare=False)
    source: str = field(default="scenario", compare=False)

    def __post_init__(self):
        values = {name: getattr(self, name) for name in (*_CONSTRAINTS, "kappa")}
        for name, key in _FROM_DEFAULTS.items():
            if values[name] is None:
                values[name] = defaults[key]
        values.update(check_params(values, _CONSTRAINTS))
        values["kappa"] = _kappa(values["kappa"])
        values["radii"] = _radii(self.radii)
        for name in ("current", "desired"):
            _check_intention(getattr(self, name), name)
        values["hid"] = _hid(self.hid, self.current, self.desired)
        _check_planner_limits(values)
        if not isinstance(self.description, str):
            raise InputError("description must be a string")
        if self.safety is not None:
            from hsiopt.swarm.safety import SafetyConfig

            if not isinstance(self.safety, SafetyConfig):
                raise InputError("safety must be a SafetyConfig (or None)")
        for name, value in values.items():
            object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        from hsiopt._repr import short_repr

        return short_repr(self, n_agents=self.n_agents, horizon=self.horizon, radii=self.radii,
                          planner=self.planner, alpha=self.alpha, kp=self.kp,
                          steps_per_goal=self.steps_per_goal, source=self.source)

    @property
    def agents(self) -> int:
        """M under its format-version-1 name (deprecated: use :attr:`n_agents`)."""
        return self.n_agents

    def plan(self):
        """Run the planner on this scenario; returns :class:`hsiopt.hid.planner.Plan`."""
        from hsiopt.hid.planner import plan_formation

        return plan_formation(
            self.current, self.desired, self.n_agents, self.horizon, self.radii, self.kappa,
            Q=self.hid["Q"], R=self.hid["R"], Qf=self.hid["Qf"], A=self.hid["A"], B=self.hid["B"],
            planner=self.planner, dslqr_method=self.dslqr_method, assignment=self.assignment,
            scale_grid=self.scale_grid, cost_index=self.cost_index, connectivity=self.connectivity,
        )

    def execute(self, plan=None, initial_positions=None):
        """Execute a plan with this scenario's controller options.

        Parameters
        ----------
        plan : hsiopt.hid.planner.Plan, optional
            The plan to run (default: :meth:`plan`). Its goals are executed with the scenario's
            ``alpha``, ``kp``, ``steps_per_goal``, ``record_every`` and ``graph_from``.
        initial_positions : array_like, shape (M, 2), optional
            p(0); default the plan's start formation, perturbed by the seeded
            ``initial_spread`` (as ``hsiopt run`` does).

        Returns
        -------
        hsiopt.interpreter.ExecutionResult
        """
        from hsiopt.interpreter import execute_plan

        plan = self.plan() if plan is None else plan
        p0 = initial_positions
        if p0 is None:
            p0 = plan.steps[0].positions
            if self.initial_spread > 0:
                rng = np.random.default_rng(self.seed)
                p0 = p0 + rng.normal(scale=self.initial_spread, size=p0.shape)
        return execute_plan(plan, alpha=self.alpha, kp=self.kp,
                            steps_per_goal=self.steps_per_goal, record_every=self.record_every,
                            initial_positions=p0, graph_from=self.graph_from, safety=self.safety)

    def to_dict(self) -> dict:
        """The JSON form (inverse of :func:`scenario_from_dict`)."""

        def intention(state):
            return {
                "vertices": state.vertices.tolist(),
                "scale": state.scale,
                "theta_deg": math.degrees(state.theta),
                "centroid": state.centroid.tolist(),
            }

        def weight(value):
            return None if value is None else np.asarray(value).tolist()

        hid = {k: weight(v) for k, v in self.hid.items() if v is not None}
        extra = {"provenance": {k: list(v) for k, v in self.provenance.items()}} \
            if self.provenance else {}
        return {
            "format_version": FORMAT_VERSION,
            "description": self.description,
            "n_agents": self.n_agents,
            "current": intention(self.current),
            "desired": intention(self.desired),
            "horizon": self.horizon,
            "hid": hid,
            "radii": self.radii.tolist(),
            "kappa": list(self.kappa),
            "alpha": self.alpha,
            "kp": self.kp,
            "steps_per_goal": self.steps_per_goal,
            "planner": self.planner,
            "seed": self.seed,
            "record_every": self.record_every,
            "initial_spread": self.initial_spread,
            "graph_from": self.graph_from,
            "dslqr_method": self.dslqr_method,
            "assignment": self.assignment,
            "scale_grid": self.scale_grid,
            "cost_index": self.cost_index,
            "connectivity": self.connectivity,
            **extra,
            **({} if self.safety is None else {"safety": self.safety.to_dict()}),
        }


# --------------------------------------------------------------------------- the checks
def _kappa(value) -> tuple[float, float, float]:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise InputError(f"kappa must be three numbers (kappa1, kappa2, kappa3), got {value!r}")
    return tuple(check_param(k, f"kappa[{i}]", _POSITIVE_MAGNITUDE) for i, k in enumerate(value))


def _radii(value) -> np.ndarray:
    items = value.tolist() if isinstance(value, np.ndarray) else value
    if not isinstance(items, (list, tuple)) or not items:
        raise InputError("radii must be a non-empty list of numbers")
    if len(items) > defaults["limits.max_radii"]:
        raise InputError(f"radii holds {len(items)} radii, more than the supported "
                         f"{defaults['limits.max_radii']}")
    return np.array([check_param(r, f"radii[{i}]", _POSITIVE_MAGNITUDE)
                     for i, r in enumerate(items)])


def _check_intention(state, where: str) -> None:
    """``state`` is an HIDState of a usable polygon, positive scale, in the supported range."""
    from hsiopt.geometry import polygon_problem
    from hsiopt.hid.dynamics import HIDState

    if not isinstance(state, HIDState):
        raise InputError(f"{where} must be an HIDState (vertices, scale, theta, centroid)")
    problem = polygon_problem(state.vertices)
    if problem is not None:
        raise PolygonError(f"{where}.vertices: {problem}")
    largest = defaults["limits.max_magnitude"]
    check_param(state.scale, f"{where}.scale", _POSITIVE_MAGNITUDE)
    check_param(abs(state.theta), f"{where}.theta", _MAGNITUDE)
    for k, value in enumerate(np.abs(state.centroid)):
        check_param(float(value), f"{where}.centroid[{k}] (magnitude)", _MAGNITUDE)
    if state.scale * float(np.max(np.abs(state.vertices))) > largest:
        raise InputError(f"{where}: scale x vertices reaches beyond {largest:g}")


def _hid(value, current, desired) -> dict:
    """The HID weights with the defaults filled in, checked for the matched state dimension."""
    from hsiopt.matrices import square_matrix, weight_matrix

    value = {} if value is None else value
    if not isinstance(value, dict):
        raise InputError("hid must be an object with keys Q, R, Qf (and optionally A, B)")
    unknown = sorted(set(value) - set(_HID_KEYS))
    if unknown:
        raise InputError(f"hid has unknown key {unknown[0]!r}")
    hid = {name: value.get(name, defaults.get(f"hid.{name}")) for name in _HID_KEYS}
    n = 2 * max(current.n_vertices, desired.n_vertices) + 4
    for name in ("Q", "R", "Qf"):
        weight_matrix(hid[name], n, f"hid.{name}", definite=(name == "R"))
    for name in ("A", "B"):
        if hid[name] is not None:
            square_matrix(hid[name], n, f"hid.{name}")
    for name, weight in hid.items():
        if weight is not None and np.ndim(weight) == 0:
            hid[name] = check_param(weight, f"hid.{name}", Interval(Real))
    return hid


def _check_planner_limits(values: dict) -> None:
    n = values["n_agents"]
    if values["planner"] == "joint" and n > defaults["limits.max_joint_agents"]:
        raise InputError(f"the joint planner evaluates up to {defaults['limits.max_joint_agents']} "
                         f"agents (one graph per scale cell and radius), got {n}; use the "
                         "sequential planner")
    if values["connectivity"] != "logdet" and n > defaults["limits.max_spectral_agents"]:
        raise InputError(f"connectivity {values['connectivity']!r} is computed densely and "
                         f"supports at most {defaults['limits.max_spectral_agents']} agents, got "
                         f"{n}; use 'logdet'")


_POSITIVE_MAGNITUDE = Interval(Real, 0, "limits.max_magnitude", closed="right")


# --------------------------------------------------------------------------- the JSON form
def _json_value(value, where: str):
    """A JSON number as Python's ``int`` when it is integer-valued (JSON has one number type);
    a boolean, a string or an object where a number belongs is refused."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where} must be a number, got {type(value).__name__}")
    if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
        return int(value)
    return value


def _numeric_array(value, where: str) -> np.ndarray:
    largest = defaults["limits.max_magnitude"]

    def check(item, path):
        if isinstance(item, list):
            for i, sub in enumerate(item):
                check(sub, f"{path}[{i}]")
            return
        item = _json_value(item, path)
        if not math.isfinite(float(item)):
            raise InputError(f"{path} must be finite, got {item!r}")
        if abs(float(item)) > largest:
            raise InputError(f"{path} must be at most {largest:g} in magnitude, got {item!r}")

    check(value, where)
    try:
        return np.asarray(value, dtype=float)
    except ValueError:
        raise InputError(f"{where} is a ragged array") from None


def _intention(data, where: str):
    from hsiopt.hid.dynamics import HIDState

    if not isinstance(data, dict):
        raise InputError(f"{where} must be an object with keys {', '.join(_INTENTION_KEYS)}")
    missing = [k for k in _INTENTION_KEYS if k not in data]
    if missing:
        raise InputError(f"{where} is missing key {missing[0]!r}")
    unknown = sorted(set(data) - set(_INTENTION_KEYS))
    if unknown:
        raise InputError(f"{where} has unknown key {unknown[0]!r}")
    vertices = _numeric_array(data["vertices"], f"{where}.vertices")
    if vertices.ndim != 2 or vertices.shape[1] != 2:
        raise PolygonError(f"{where}.vertices must be a list of [x, y] pairs")
    scale = check_param(_json_value(data["scale"], f"{where}.scale"), f"{where}.scale",
                        _POSITIVE_MAGNITUDE)
    theta_deg = check_param(_json_value(data["theta_deg"], f"{where}.theta_deg"),
                            f"{where}.theta_deg", Interval(Real))
    centroid = _numeric_array(data["centroid"], f"{where}.centroid")
    if centroid.shape != (2,):
        raise InputError(f"{where}.centroid must be [x, y]")
    return HIDState(vertices, scale, math.radians(theta_deg), centroid)


def _weight(value, where: str):
    if value is None or isinstance(value, list):
        return None if value is None else _numeric_array(value, where)
    return _json_value(value, where)


def scenario_from_dict(data: Any, source: str = "scenario") -> Scenario:
    """Validate a parsed scenario JSON object (format version 1 or 2).

    Parameters
    ----------
    data : dict
        The parsed JSON object (:func:`hsiopt.io.load_json`).
    source : str
        Where it came from; messages start with it.

    Returns
    -------
    Scenario

    Raises
    ------
    FileFormatError
        Not an object, or an unsupported ``format_version``.
    InputError, PolygonError, ProblemError
        A missing or unknown key, a wrong type, NaN/inf, or a bad polygon; the message names the
        key.

    Examples
    --------
    >>> scenario = hs.scenario_from_dict({
    ...     "format_version": 1, "agents": 16, "horizon": 4, "radii": [1.5, 3, 30],
    ...     "current": {"vertices": [[0, 0], [4, 0], [2, 3]], "scale": 1, "theta_deg": 0,
    ...                 "centroid": [0, 0]},
    ...     "desired": {"vertices": [[0, 0], [4, 0], [4, 4], [0, 4]], "scale": 2.5,
    ...                 "theta_deg": 45, "centroid": [10, 5]}})
    >>> scenario.n_agents, scenario.to_dict()["format_version"]
    (16, 2)
    """
    if not isinstance(data, dict):
        raise FileFormatError(f"{source}: a scenario must be a JSON object")
    try:
        return _from_dict(data, source)
    except (InputError, ProblemError) as exc:
        if str(exc).startswith(source):
            raise
        error = type(exc)(f"{source}: {exc}")
        error.parameter = getattr(exc, "parameter", None)
        raise error from None


_OPTIONAL = ("format_version", "description", "provenance", "hid", "seed", "initial_spread",
             "safety", *_FROM_DEFAULTS)


def _from_dict(data: dict, source: str) -> Scenario:
    version = data.get("format_version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise FileFormatError(f"{source}: format_version must be a positive integer")
    if version > FORMAT_VERSION:
        raise FileFormatError(
            f"{source}: format_version {version} is newer than this hsiopt supports ({FORMAT_VERSION})"
        )
    data = dict(data)
    if "agents" in data:  # format version 1's name of M
        if "n_agents" in data:
            raise InputError("both 'n_agents' and its format-version-1 name 'agents'")
        data["n_agents"] = data.pop("agents")
    required = ("n_agents", "current", "desired", "horizon", "radii")
    missing = [k for k in required if k not in data]
    if missing:
        raise InputError(f"missing key {missing[0]!r}")
    unknown = sorted(set(data) - set(required) - set(_OPTIONAL))
    if unknown:
        raise InputError(f"unknown key {unknown[0]!r}")
    current = _intention(data["current"], "current")
    desired = _intention(data["desired"], "desired")
    hid = data.get("hid")
    if isinstance(hid, dict):
        hid = {k: _weight(v, f"hid.{k}") for k, v in hid.items()}
    radii = data["radii"]
    if isinstance(radii, list):
        radii = [_json_value(r, f"radii[{i}]") for i, r in enumerate(radii)]
    kappa = data.get("kappa")
    if isinstance(kappa, list):
        kappa = [_json_value(k, f"kappa[{i}]") for i, k in enumerate(kappa)]
    scalars = {}
    for name in (*_CONSTRAINTS, "seed", "initial_spread"):
        if name in data and name not in ("graph_from", "planner", "dslqr_method", "assignment",
                                         "cost_index", "connectivity"):
            scalars[name] = _json_value(data[name], name)
        elif name in data:
            scalars[name] = data[name]
    safety = None
    if data.get("safety") is not None:
        from hsiopt.swarm.safety import SafetyConfig

        safety = SafetyConfig.from_dict(data["safety"])
    return Scenario(current=current, desired=desired, radii=radii, kappa=kappa, hid=hid,
                    safety=safety, description=data.get("description", ""),
                    provenance=_provenance(data.get("provenance"), data), source=source,
                    **scalars)


def _provenance(value, data: dict) -> dict:
    """Validate ``{"paper": [...], "hsiopt": [...]}``: lists of (dotted) keys of this scenario."""
    if value is None:
        return {}
    if not isinstance(value, dict) or set(value) - {"paper", "hsiopt"}:
        raise InputError('provenance must be an object with the keys "paper" and/or "hsiopt"')
    out = {}
    seen: set[str] = set()
    for side, keys in value.items():
        if not isinstance(keys, list) or not all(isinstance(k, str) for k in keys):
            raise InputError(f"provenance.{side} must be a list of key names")
        for key in keys:
            node = data
            for part in key.split("."):
                if not isinstance(node, dict) or part not in node:
                    raise InputError(f"provenance.{side} names {key!r}, which the scenario "
                                     "does not have")
                node = node[part]
            if key in seen:
                raise InputError(f"provenance names {key!r} twice")
            seen.add(key)
        out[side] = list(keys)
    return out


def load_scenario(path: str | os.PathLike) -> Scenario:
    """Load and validate a scenario JSON file (see the module docstring for the schema).

    Parameters
    ----------
    path : str or path
        The JSON file (format version 1 or 2).

    Returns
    -------
    Scenario

    Examples
    --------
    >>> hs.load_scenario("examples/scenario_small.json").n_agents  # doctest: +SKIP
    16
    """
    from hsiopt.io import load_json

    data = load_json(path, name="scenario")
    return scenario_from_dict(data, source=str(path))
