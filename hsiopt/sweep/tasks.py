"""The sweep's tasks: each point runs an ``hsiopt`` command's own code path.

A point's options (``base`` plus its parameters) become the command line of the task's command
(``radius=40`` becomes ``--radius 40``); it is parsed by that command's own parser and run by its
own handler with ``--json``, and the JSON object the command would print becomes the row's output
columns (nested objects flattened with ``.``). So a sweep row and ``hsiopt <task> ... --json``
agree by construction, and every check of the command's options applies to sweep points too.

File inputs (``positions``, ``shape``, ``initial``, ``scenario``, ``problem``) are read once by the
driver and shipped inline; the worker writes them to a temporary folder, so workers need no shared
file system. ``hsiopt run`` writes its traces into that temporary folder, which is removed after
the point (the row keeps the command's summary).
"""

from __future__ import annotations

import copy
import functools
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hsiopt.errors import FileFormatError, InputError


@dataclass(frozen=True)
class Task:
    """How one ``hsiopt`` command runs as a sweep task.

    Attributes
    ----------
    command : str
        The subcommand (``hsiopt <command>``).
    files : dict
        Option name -> ``"csv"`` or ``"json"`` for the options that name an input file.
    seed_option : str or None
        Where the point's seed goes (an option, or a dotted key of a JSON input), if anywhere.
    output : str or None
        An output file option the command requires; the sweep points it into a temporary folder.
    validator : str or None
        ``"module:function"`` that validates a JSON input object (``function(obj, source=...)``).
    """

    command: str
    files: dict
    seed_option: str | None = None
    output: str | None = None
    validator: str | None = None


#: The tasks a sweep can run.
TASKS = {
    "stability": Task("stability", files={"positions": "csv"}),
    "simulate": Task("simulate", files={"slots": "csv", "shape": "csv", "initial": "csv"},
                     seed_option="seed"),
    "plan": Task("plan", files={"scenario": "json"}, seed_option="scenario.seed",
                 validator="hsiopt.scenario:scenario_from_dict"),
    "run": Task("run", files={"scenario": "json"}, seed_option="scenario.seed", output="out",
                validator="hsiopt.scenario:scenario_from_dict"),
    "dslqr": Task("dslqr", files={"problem": "json"},
                  validator="hsiopt.dslqr.problem:SwitchedLQRProblem.from_dict"),
}

#: Options of the commands that are not sweep parameters (the sweep sets or forbids them).
_NOT_PARAMETERS = {"help", "json", "out"}


def _raising_parser_class():
    from hsiopt.cli._common import CliParser

    class RaisingParser(CliParser):
        """The command's parser, with usage errors raised as :class:`InputError`."""

        def error(self, message):  # noqa: D401 - argparse API
            raise InputError(message)

    return RaisingParser


@functools.cache
def command_parser(task: str):
    """The argparse parser of ``hsiopt <task>``, raising :class:`InputError` on a usage error."""
    import importlib

    top = _raising_parser_class()(prog="hsiopt")
    subparsers = top.add_subparsers(dest="command")
    importlib.import_module(f"hsiopt.cli.{TASKS[task].command}").register(subparsers)
    return subparsers.choices[TASKS[task].command]


def parameters(task: str) -> dict:
    """The sweepable options of ``task``: name -> argparse action (positionals included).

    An option is named by its ``dest`` (the glossary's name, ``n_agents``) or by any of its long
    spellings (``agents`` for ``--agents``, the name before 0.2), so older sweep files still run.
    """
    actions = {}
    for action in command_parser(task)._actions:
        if action.dest in _NOT_PARAMETERS or action.dest.startswith("_"):
            continue
        actions[action.dest] = action
        for flag in action.option_strings:
            if flag.startswith("--"):
                actions.setdefault(flag[2:].replace("-", "_"), action)
    return actions


def check_option_names(task: str, names, source: str = "sweep") -> None:
    """Raise :class:`InputError` naming the first key that is not an option of ``task``."""
    known = parameters(task)
    files = TASKS[task].files
    for name in names:
        head = name.split(".", 1)[0]
        if "." in name:
            if files.get(head) != "json":
                inputs = ", ".join(k for k, v in files.items() if v == "json") or "none"
                raise InputError(f"{source}: unknown parameter {name!r} of task {task!r}: dotted "
                                 f"keys change a JSON input ({inputs})")
            continue
        if name not in known:
            hint = " (the sweep writes it)" if name == "out" else ""
            raise InputError(f"{source}: unknown parameter {name!r} of task {task!r}{hint}; options: "
                             f"{', '.join(sorted(known))}")


def resolve_inputs(task: str, options: dict, folder, source: str = "sweep") -> dict:
    """Copy of ``options`` with file inputs read: CSV as text, JSON as an object.

    A string is a path relative to ``folder``; a list of rows (CSV) or an object (JSON) is inline.
    """
    from hsiopt.io import load_json, read_text_file

    out = dict(options)
    for name, kind in TASKS[task].files.items():
        if name not in options or options[name] is None:
            continue
        value = options[name]
        if isinstance(value, str):
            path = Path(folder) / value
            if kind == "json":
                out[name] = load_json(path, name=name)
            else:
                try:
                    out[name] = read_text_file(path, f"{name} file")
                except FileFormatError as exc:
                    raise FileFormatError(f"{source}: {exc}") from None
        elif kind == "json" and isinstance(value, dict):
            out[name] = value
        elif kind == "csv" and isinstance(value, list):
            out[name] = _rows_to_csv(value, f"{source}: {name}")
        else:
            want = "a path or an object" if kind == "json" else "a path or a list of [x, y] rows"
            raise InputError(f"{source}: {name} must be {want}, got {type(value).__name__}")
    return out


def _rows_to_csv(rows, where: str) -> str:
    import math

    lines = []
    for row in rows:
        if (not isinstance(row, list) or not row
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)):
            raise InputError(f"{where}: every inline row must be a list of numbers, got {row!r}")
        if not all(math.isfinite(v) for v in row):
            raise InputError(f"{where}: inline rows must be finite, got {row!r}")
        lines.append(",".join(repr(float(v)) for v in row))
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- points


def make_points(spec) -> list:
    """The :class:`~hsiopt.sweep.spec.Point` s of a validated :class:`~hsiopt.sweep.spec.SweepSpec`."""
    from hsiopt.sweep.spec import Point, content_hash, point_seed

    task = TASKS[spec.task]
    base_hash = content_hash(spec.base)
    cache: dict = {}
    points = []
    for index, params in spec.parameter_sets():
        options = {}
        for name, value in params.items():
            if name in task.files:
                marker = json.dumps(value, sort_keys=True)
                if (name, marker) not in cache:
                    cache[name, marker] = resolve_inputs(spec.task, {name: value}, spec.folder,
                                                         spec.source)[name]
                value = cache[name, marker]
            options[name] = value
        explicit = {**spec.base, **options}.get(task.seed_option) if task.seed_option else None
        if explicit is not None:
            if isinstance(explicit, bool) or not isinstance(explicit, int) or explicit < 0:
                raise InputError(f"{spec.source}: {task.seed_option} must be an integer >= 0, "
                                 f"got {explicit!r}")
            seed = explicit
        else:
            seed = point_seed(spec.seed, index)
        key = content_hash({"task": spec.task, "base": base_hash, "options": options, "seed": seed})
        points.append(Point(index=index, params=params, seed=seed, key=key, options=options))
    return points


def validate_points(spec, points) -> None:
    """Check the points' options with the command's own parser before any work is done.

    The first point is checked whole, then every distinct value of every parameter with the
    other options of the first point (argparse checks each value on its own; checks that combine
    options belong to the command and show up as a failing point). JSON inputs changed by dotted
    keys go through the input's validator (``scenario_from_dict``, ``SwitchedLQRProblem.from_dict``).

    Raises
    ------
    InputError
        Naming the point, the parameter and the problem.
    """
    if not points:
        return
    first = points[0]
    trials = [(first, None, None)]
    seen = set()
    for point in points[1:]:
        for name, value in point.options.items():
            marker = (name, json.dumps(value, sort_keys=True))
            if marker not in seen:
                seen.add(marker)
                trials.append((point, name, value))
    for point, name, value in trials:
        options = {**spec.base, **first.options}
        if name is not None:
            options[name] = value
        try:
            _parse(spec.task, options, first.seed, paths=None)
        except InputError as exc:
            where = "" if name is None else f" ({name} = {json.dumps(point.params.get(name, value))})"
            raise InputError(f"{spec.source}: point {point.index}{where}: {exc}") from None


def _validator(task: str):
    import importlib

    target = TASKS[task].validator
    module, _, attr = target.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _apply_overrides(task: str, options: dict, seed: int) -> dict:
    """Options with dotted keys applied to copies of their JSON inputs and the seed put in place."""
    spec = TASKS[task]
    options = dict(options)
    if spec.seed_option and spec.seed_option not in options:
        options[spec.seed_option] = seed
    dotted = {k: options.pop(k) for k in list(options) if "." in k}
    changed = set()
    for key, value in dotted.items():
        head, *path = key.split(".")
        if head not in options:
            raise InputError(f"{key}: the task has no {head} input")
        if head not in changed:
            options[head] = copy.deepcopy(options[head])
            changed.add(head)
        node = options[head]
        for part in path[:-1]:
            if not isinstance(node, dict) or part not in node:
                raise InputError(f"{key}: {head} has no entry {part!r}")
            node = node[part]
        if not isinstance(node, dict):
            raise InputError(f"{key}: {'.'.join([head, *path[:-1]])} is not an object")
        node[path[-1]] = copy.deepcopy(value)
    return options


def _argv(task: str, options: dict, paths: dict | None) -> list[str]:
    """The command line of ``hsiopt <task>`` for resolved options (file inputs at ``paths``)."""
    actions = parameters(task)
    files = TASKS[task].files
    positional, argv = [], []
    for name, value in options.items():
        action = actions[name]
        if name in files:
            value = "input" if paths is None else paths[name]
        if value is None:
            continue
        if not action.option_strings:
            positional.append(str(value))
            continue
        spelled = "--" + name.replace("_", "-")
        flag = spelled if spelled in action.option_strings else next(
            (s for s in action.option_strings if s.startswith("--")), action.option_strings[0])
        if action.nargs == 0:  # store_true / store_false
            if not isinstance(value, bool):
                raise InputError(f"{name} is a flag: true or false, got {value!r}")
            if value != action.default:
                argv.append(flag)
            continue
        if isinstance(value, bool) or isinstance(value, (list, dict)):
            raise InputError(f"{name} takes one value, got {json.dumps(value)}")
        argv += [flag, repr(value) if isinstance(value, float) else str(value)]
    return [*positional, *argv]


def _parse(task: str, options: dict, seed: int, paths: dict | None):
    """Apply overrides, validate JSON inputs, and parse the command line (no work done)."""
    options = _apply_overrides(task, options, seed)
    if TASKS[task].validator is not None:
        validate = _validator(task)
        for name, kind in TASKS[task].files.items():
            if kind == "json" and isinstance(options.get(name), dict):
                validate(options[name], source=name)
    argv = _argv(task, options, paths)
    if TASKS[task].output is not None:
        argv += [f"--{TASKS[task].output}", "output" if paths is None else paths["_output"]]
    args = command_parser(task).parse_args([*argv, "--json"])
    return options, args


# ----------------------------------------------------------------------------- running


def run_task(task: str, options: dict, seed: int = 0) -> dict:
    """Run one point of ``task`` and return the JSON object ``hsiopt <task> ... --json`` prints.

    Parameters
    ----------
    task : str
        A key of :data:`TASKS`.
    options : dict
        Resolved options (file inputs inline, see :func:`resolve_inputs`), dotted keys allowed.
    seed : int
        Passed to the task's seed option unless ``options`` sets it.

    Raises
    ------
    HsioptError
        Whatever the command raises on bad input.
    """
    import tempfile
    import warnings

    from hsiopt.io import dumps_json

    with tempfile.TemporaryDirectory(prefix="hsiopt-sweep-") as folder:
        applied = _apply_overrides(task, options, seed)
        paths = {"_output": os.path.join(folder, "output.json")}
        for name, kind in TASKS[task].files.items():
            if applied.get(name) is None:
                continue
            paths[name] = os.path.join(folder, f"{name}.{kind}")
            content = applied[name] if kind == "csv" else dumps_json(applied[name])
            Path(paths[name]).write_text(content)
        _, args = _parse(task, options, seed, paths)
        captured = []
        args.emit_to = captured.append
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # as the CLI does (hsiopt.cli.main)
            args.handler(args)
    if len(captured) != 1:
        raise RuntimeError(f"hsiopt {task} emitted {len(captured)} JSON objects, expected 1")
    return json.loads(dumps_json(captured[0]))


def flatten(payload: dict, prefix: str = "") -> dict:
    """Nested objects flattened to ``a.b`` keys; lists and scalars are kept as they are."""
    out = {}
    for key, value in payload.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def worker_name() -> str:
    """The Dask worker's address, or ``in-process`` outside a worker."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "in-process"


def run_point(task: str, base: dict, point) -> dict:
    """One row of the results table for ``point`` (never raises for a failing task).

    Returns
    -------
    dict
        ``sweep.point``, ``sweep.key``, ``sweep.seed``, ``param.<name>`` for every parameter, the
        command's JSON outputs (flattened), ``sweep.seconds`` (wall time of the task),
        ``sweep.worker`` and ``sweep.error`` (``None``, or one line ``Type: message``).
    """
    row: dict[str, Any] = {"sweep.point": point.index, "sweep.key": point.key, "sweep.seed": point.seed}
    row.update({f"param.{k}": v for k, v in point.params.items()})
    start = time.perf_counter()
    error = None
    try:
        outputs = run_task(task, {**base, **point.options}, point.seed)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a failing point is reported in its row
        text = str(exc).splitlines()[0] if str(exc) else ""
        error = f"{type(exc).__name__}: {text}".rstrip(": ")
        outputs = {}
    for name, value in flatten(outputs).items():
        row.setdefault(name, value)
    row["sweep.seconds"] = time.perf_counter() - start
    row["sweep.worker"] = worker_name()
    row["sweep.error"] = error
    return row
