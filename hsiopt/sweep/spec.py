"""Sweep files: parse and validate ``SWEEP.json`` and generate its points.

A sweep file is one JSON object (format version 1)::

    {"task": "stability",
     "base": {"polygon": "0,0;10,0;5,8", "agents": 50, "scale": 10},
     "grid": {"radius": [10, 40, 150], "kp": [0.01, 0.03, 0.1]},
     "seed": 0}

Keys
----
``task``
    The ``hsiopt`` command each point runs (:data:`hsiopt.sweep.tasks.TASKS`).
``base``
    Options shared by every point: the command's long options with ``-`` written ``_`` (flags
    are ``true``/``false``; positional inputs by name, e.g. ``scenario``). A file input is a path
    (relative to the sweep file's folder) or inline (a JSON object; a list of ``[x, y]`` rows for
    a CSV input). Keys ``scenario.<key>`` / ``problem.<key>`` (dotted, nested) change one entry of
    a JSON input.
``grid``
    Parameter lists; the points are their Cartesian product (the last key varies fastest).
``random``
    ``{"count": n, "<name>": {"low": a, "high": b, "scale": "linear" | "log", "integer": false},
    "<name>": [choice, ...]}``: ``n`` points with independent uniform draws (log-uniform for
    ``"log"``; a list is a uniform choice). Exactly one of ``grid`` and ``random`` is given.
``replicates``
    Each point is run this many times (default 1), each with its own seed.
``seed``
    The sweep's seed (default 0).
``description``, ``format_version``
    Free text; 1.

Seeds (our choice, documented in docs/sweeps.md): point ``i`` gets the seed
``SeedSequence(seed, spawn_key=(i,)).generate_state(1)[0]`` (the ``i``-th child numpy's
``SeedSequence.spawn`` would give) and its random parameters are drawn from the child
``spawn_key=(i, 0)``. Both depend only on the sweep's seed and the point's index, so the table is
the same whatever runs the points and in whatever order, and a larger ``count`` keeps the first
points.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hsiopt.config import defaults
from hsiopt.errors import FileFormatError, InputError

#: Format version of sweep files and of the results table.
FORMAT_VERSION = 1

# The most points one sweep may have: ``hs.defaults["limits.max_sweep_points"]`` (10^6).

_KEYS = ("format_version", "description", "task", "base", "grid", "random", "replicates", "seed")


@dataclass(frozen=True)
class Point:
    """One point of a sweep: one run of the task.

    Attributes
    ----------
    index : int
        Position in the sweep, 0-based (``sweep.point`` in the table).
    params : dict
        The point's parameters as written in the sweep file (``param.<name>`` columns).
    seed : int
        The point's seed, 0 <= seed < 2**32 (derived, or the explicit seed option the task took).
    key : str
        Content hash of (task, resolved options, seed): identifies a finished point on a rerun.
    options : dict
        The point's own options with file inputs read (``base`` is shipped once, not per point).
    """

    index: int
    params: dict
    seed: int
    key: str
    options: dict


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file (see the module docstring). Build with :func:`load_sweep`.

    ``base`` holds the options with file inputs read (inline content); ``base_as_written`` the
    options as in the file.
    """

    task: str
    base: dict
    base_as_written: dict
    grid: dict | None
    random: dict | None
    replicates: int = 1
    seed: int = 0
    description: str = ""
    source: str = "sweep"
    folder: str = "."

    @property
    def parameter_names(self) -> list[str]:
        """Names of the varied parameters, in the file's order."""
        varied = self.grid if self.grid is not None else self.random["ranges"]
        return list(varied)

    @property
    def n_points(self) -> int:
        """Number of points (grid size or count, times replicates)."""
        if self.grid is not None:
            return math.prod(len(v) for v in self.grid.values()) * self.replicates
        return self.random["count"] * self.replicates

    def parameter_sets(self):
        """Yield ``(index, params)`` for every point, in index order (params as written)."""
        import numpy as np

        if self.grid is not None:
            names = list(self.grid)
            combos = itertools.product(*(self.grid[n] for n in names))
            for j, values in enumerate(combos):
                for r in range(self.replicates):
                    yield j * self.replicates + r, dict(zip(names, values))
            return
        ranges = self.random["ranges"]
        for i in range(self.n_points):
            child = np.random.SeedSequence(self.seed, spawn_key=(i // self.replicates, 0))
            rng = np.random.default_rng(child)
            yield i, {name: _draw(rng, rule) for name, rule in ranges.items()}

    def to_dict(self) -> dict:
        """The sweep as written (JSON-able), for the table's metadata."""
        out = {"format_version": FORMAT_VERSION, "task": self.task, "base": self.base_as_written,
               "seed": self.seed, "replicates": self.replicates}
        if self.grid is not None:
            out["grid"] = self.grid
        else:
            out["random"] = {"count": self.random["count"], **self.random["ranges"]}
        if self.description:
            out["description"] = self.description
        return out


def point_seed(sweep_seed: int, index: int) -> int:
    """The seed of point ``index``: the first 32-bit word of its ``SeedSequence`` child.

    Equal to ``SeedSequence(sweep_seed).spawn(index + 1)[index].generate_state(1)[0]``.
    """
    import numpy as np

    return int(np.random.SeedSequence(sweep_seed, spawn_key=(index,)).generate_state(1)[0])


def content_hash(obj: Any) -> str:
    """Hex SHA-256 of the canonical JSON of ``obj`` (sorted keys), 20 characters."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _draw(rng, rule):
    if isinstance(rule, list):
        return copy.deepcopy(rule[int(rng.integers(len(rule)))])
    low, high = rule["low"], rule["high"]
    if rule["scale"] == "log":
        value = math.exp(rng.uniform(math.log(low), math.log(high)))
    else:
        value = float(rng.uniform(low, high))
    if rule["integer"]:
        return int(min(max(round(value), math.ceil(low)), math.floor(high)))
    return float(min(max(value, low), high))


# ----------------------------------------------------------------------------- parsing


def load_sweep(path: str | os.PathLike) -> SweepSpec:
    """Read and validate a sweep file; file inputs it names are read relative to its folder.

    Raises
    ------
    FileFormatError
        Not readable, not JSON, or an unsupported ``format_version``.
    InputError
        An unknown key, task or parameter, an empty grid, a bad range or a bad value.
    """
    from hsiopt.io import load_json

    data = load_json(path, name="sweep")
    return parse_sweep(data, source=str(path), folder=str(Path(path).resolve().parent))


def parse_sweep(data: Any, source: str = "sweep", folder: str | os.PathLike = ".") -> SweepSpec:
    """Validate a parsed sweep object (see :func:`load_sweep`); paths are relative to ``folder``."""
    from hsiopt.sweep.tasks import TASKS, check_option_names, resolve_inputs

    if not isinstance(data, dict):
        raise FileFormatError(f"{source}: a sweep file must be a JSON object")
    version = data.get("format_version", FORMAT_VERSION)
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= FORMAT_VERSION:
        raise FileFormatError(f"{source}: unsupported format_version {version!r} (this hsiopt reads 1)")
    unknown = [k for k in data if k not in _KEYS]
    if unknown:
        raise InputError(f"{source}: unknown key {unknown[0]!r} (allowed: {', '.join(_KEYS)})")
    task = data.get("task")
    if task not in TASKS:
        raise InputError(f"{source}: unknown task {task!r}; choose from {', '.join(TASKS)}")
    base = data.get("base", {})
    if not isinstance(base, dict):
        raise InputError(f"{source}: 'base' must be an object of options")
    seed = _integer(data.get("seed", 0), f"{source}: seed", 0, 2**63 - 1)
    replicates = _integer(data.get("replicates", 1), f"{source}: replicates", 1,
                          defaults["limits.max_sweep_points"])
    description = data.get("description", "")
    if not isinstance(description, str):
        raise InputError(f"{source}: 'description' must be a string")
    has_grid, has_random = "grid" in data, "random" in data
    if has_grid == has_random:
        raise InputError(f"{source}: give exactly one of 'grid' and 'random'")
    grid = random = None
    if has_grid:
        grid = _parse_grid(data["grid"], source)
        varied = list(grid)
    else:
        random = _parse_random(data["random"], source)
        varied = list(random["ranges"])
    both = [k for k in varied if k in base]
    if both:
        raise InputError(f"{source}: parameter {both[0]!r} is in both 'base' and the points")
    check_option_names(task, list(base) + varied, source)
    spec = SweepSpec(task=task, base=resolve_inputs(task, base, folder, source),
                     base_as_written=base, grid=grid, random=random, replicates=replicates,
                     seed=seed, description=description, source=source, folder=str(folder))
    if spec.n_points > defaults["limits.max_sweep_points"]:
        raise InputError(f"{source}: {spec.n_points} points; at most "
                         f"{defaults['limits.max_sweep_points']} per sweep")
    return spec


def _integer(value, where: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise InputError(f"{where} must be an integer in {low} .. {high}, got {value!r}")
    return value


def _check_value(value, where: str) -> None:
    """A parameter value must be JSON-plain and finite (no NaN sneaks into a point)."""
    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"{where} must be finite, got {value!r}")
    if isinstance(value, (list, dict)):
        for item in (value.values() if isinstance(value, dict) else value):
            _check_value(item, where)


def _parse_grid(grid, source: str) -> dict:
    if not isinstance(grid, dict) or not grid:
        raise InputError(f"{source}: empty grid: 'grid' must name at least one parameter with a "
                         "list of values")
    out = {}
    for name, values in grid.items():
        if not isinstance(values, list):
            raise InputError(f"{source}: grid[{name!r}] must be a list of values")
        if not values:
            raise InputError(f"{source}: empty grid: grid[{name!r}] has no values")
        for v in values:
            _check_value(v, f"{source}: grid[{name!r}]")
        out[name] = values
    return out


def _parse_random(random, source: str) -> dict:
    if not isinstance(random, dict):
        raise InputError(f"{source}: 'random' must be an object with 'count' and ranges")
    count = _integer(random.get("count"), f"{source}: random.count", 1,
                     defaults["limits.max_sweep_points"])
    ranges = {}
    for name, rule in random.items():
        if name == "count":
            continue
        where = f"{source}: random[{name!r}]"
        if isinstance(rule, list):
            if not rule:
                raise InputError(f"{where}: an empty list of choices")
            _check_value(rule, where)
            ranges[name] = rule
            continue
        if not isinstance(rule, dict):
            raise InputError(f"{where} must be a list of choices or {{'low', 'high', 'scale'}}")
        extra = sorted(set(rule) - {"low", "high", "scale", "integer"})
        if extra:
            raise InputError(f"{where}: unknown key {extra[0]!r} (low, high, scale, integer)")
        low, high = rule.get("low"), rule.get("high")
        for bound, label in ((low, "low"), (high, "high")):
            if isinstance(bound, bool) or not isinstance(bound, (int, float)) or not math.isfinite(bound):
                raise InputError(f"{where}.{label} must be a finite number, got {bound!r}")
        if not low <= high:
            raise InputError(f"{where}: low {low!r} is above high {high!r}")
        scale = rule.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise InputError(f"{where}.scale must be 'linear' or 'log', got {scale!r}")
        if scale == "log" and low <= 0:
            raise InputError(f"{where}: a log range needs low > 0, got {low!r}")
        integer = rule.get("integer", False)
        if not isinstance(integer, bool):
            raise InputError(f"{where}.integer must be true or false")
        if integer and math.floor(high) < math.ceil(low):
            raise InputError(f"{where}: no integer between {low!r} and {high!r}")
        ranges[name] = {"low": float(low), "high": float(high), "scale": scale, "integer": integer}
    if not ranges:
        raise InputError(f"{source}: empty grid: 'random' names no parameter to draw")
    return {"count": count, "ranges": ranges}
