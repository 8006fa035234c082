"""Helpers shared by the subcommand modules (standard library only at import time)."""

from __future__ import annotations

import argparse
import math
import re
import sys
from typing import Any


class CliParser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr and exit status 2.

    A value that starts with ``-`` and a digit (``--polygon "-1,0;2,0;0,3"``, ``--centroid -20,5``,
    ``--scale -1e3``) is read as the option's value, not as an unknown option: argparse's own
    negative-number rule accepts only plain numbers such as ``-3`` or ``-0.5``, and asks for
    ``--polygon=-1,0;...`` otherwise. No hsiopt option looks like a negative number, so nothing
    becomes ambiguous.
    """

    _NEGATIVE_VALUE = re.compile(r"^-\.?\d")

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = self._NEGATIVE_VALUE

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def add_command_group(subparsers, name: str, **keywords):
    """A command with subcommands (``hsiopt NAME SUBCOMMAND``); returns its subparsers.

    ``hsiopt NAME`` alone prints the group's help (``group_parser``); errors name ``hsiopt NAME
    SUBCOMMAND`` (each subcommand sets ``command_path``).
    """
    group = subparsers.add_parser(name, **keywords)
    group.set_defaults(group_parser=group, command_path=name)
    return group.add_subparsers(dest=f"{name}_command", metavar="SUBCOMMAND", parser_class=CliParser)


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    """Add the ``--json`` flag every analysis command takes."""
    parser.add_argument(
        "--json", action="store_true", help="print exactly one JSON object on stdout"
    )


def emit(args: argparse.Namespace, payload: dict[str, Any], text: str | None = None) -> int:
    """Print ``payload`` as one JSON object (``--json``) or ``text`` (default: key: value lines).

    NaN and infinities become JSON ``null``; numpy types are converted. If ``args.emit_to`` is
    set (a callable; :mod:`hsiopt.sweep.tasks` sets it), the payload is handed to it instead of
    printed, so a sweep point gets exactly the object ``--json`` would print.
    """
    from hsiopt.io import dumps_json, to_jsonable

    sink = getattr(args, "emit_to", None)
    if sink is not None:
        sink(payload)
        return 0

    if getattr(args, "json", False):
        sys.stdout.write(dumps_json(payload) + "\n")
    else:
        if text is None:
            lines = []
            for key, value in to_jsonable(payload).items():
                if isinstance(value, list) and len(value) > 8:
                    value = f"[{len(value)} values]"
                lines.append(f"{key}: {value}")
            text = "\n".join(lines)
        sys.stdout.write(text.rstrip("\n") + "\n")
    sys.stdout.flush()
    return 0


def arg_type(constraint, unit: str = ""):
    """argparse type from a constraint of :mod:`hsiopt._validation` (one definition of each rule).

    The text is parsed strictly (:mod:`hsiopt._text`: plain decimal numbers, ASCII digits) as an
    integer or a finite number, as the constraint's kind says, then checked against its bounds:
    ``arg_type(COUNT)`` refuses ``"0"`` with ``must be >= 1, got '0'``.
    """
    from numbers import Integral

    from hsiopt._text import strict_float, strict_int

    integer = constraint.kind is Integral

    def parse(text: str):
        try:
            value = strict_int(text) if integer else strict_float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not {'an integer' if integer else 'a number'}: {text!r}") from None
        if not integer and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if not constraint.is_satisfied_by(value):
            raise argparse.ArgumentTypeError(f"must be {constraint.bounds(value)}{unit}, "
                                             f"got {text!r}")
        return constraint.convert(value)

    parse.__name__ = "integer" if integer else "number"  # argparse names the type in messages
    return parse


def _lazy_type(constraint_name: str, doc: str):
    """An argparse type that builds :func:`arg_type` on first use (``--help`` stays fast)."""
    import functools

    @functools.cache
    def build():
        from hsiopt import _validation

        return arg_type(getattr(_validation, constraint_name))

    def parse(text: str):
        return build()(text)

    parse.__name__ = "integer" if constraint_name in ("COUNT", "SEED") else "number"
    parse.__doc__ = doc
    return parse


positive_float = _lazy_type("POSITIVE", "argparse type: a finite number > 0.")
nonnegative_float = _lazy_type("NONNEGATIVE", "argparse type: a finite number >= 0.")
finite_float = _lazy_type("FINITE", "argparse type: a finite number.")
positive_int = _lazy_type("COUNT", "argparse type: an integer >= 1.")
nonnegative_int = _lazy_type("SEED", "argparse type: an integer >= 0.")


def positive_at_most(high: float, unit: str = ""):
    """argparse type factory: a finite number in (0, high] (physical quantities with a sane range)."""
    import functools

    @functools.cache
    def build():
        from numbers import Real

        from hsiopt._validation import Interval

        return arg_type(Interval(Real, 0, high, closed="right"), unit)

    def parse(text: str):
        return build()(text)

    parse.__name__ = "number"
    return parse


def add_agents_option(parser: argparse.ArgumentParser, *extra: str, **keywords) -> None:
    """``--n-agents`` (M, the glossary's name; ``--agents`` and ``extra`` spellings accepted too),
    stored as ``args.n_agents``."""
    keywords.setdefault("help", "number of agents M")
    parser.add_argument("--n-agents", "--agents", *extra, dest="n_agents", type=positive_int,
                        metavar="M", **keywords)


def add_gain_options(parser: argparse.ArgumentParser, kp_help: str = "centroid feedback gain") -> None:
    """``--alpha`` and ``--kp``; their defaults are ``hs.defaults`` (read by the library)."""
    from hsiopt.config import defaults

    parser.add_argument("--alpha", type=_lazy_type("ALPHA", "argparse type: a gain alpha."), default=None,
                        help=f"JOR gain alpha (default {defaults['controller.alpha']:g}, the paper's)")
    parser.add_argument("--kp", type=_lazy_type("KP", "argparse type: a gain k_p."), default=None,
                        help=f"{kp_help} k_p (default {defaults['controller.kp']:g}, the paper's)")


def sample_rate(text: str) -> float:
    """argparse type: a sampling rate in Hz, 1 <= rate <= 1e6 (the Myo's EMG is 200 Hz)."""
    value = positive_float(text)
    if not 1.0 <= value <= 1e6:
        raise argparse.ArgumentTypeError(f"must be a rate in 1 .. 1e6 Hz, got {text!r}")
    return value


def check_output_path(output, inputs=(), option: str = "--out") -> None:
    """Refuse an output path before any work is done, so no input and no result is lost.

    Raises :class:`hsiopt.errors.InputError` if ``output`` is an existing directory, its folder
    does not exist, or it names the same file as one of ``inputs`` (writing would destroy it),
    and :class:`hsiopt.errors.OutputError` if it exists but is not a regular file (a device,
    a FIFO) or its folder cannot take a new file (read-only, full:
    :func:`hsiopt.io.check_writable_folder`).
    """
    import os
    from pathlib import Path

    from hsiopt.errors import InputError, OutputError

    out = Path(output)
    if out.is_dir():
        raise InputError(f"{option} {str(out)!r} is a directory, not a file")
    folder = out.parent
    if not folder.is_dir():
        raise InputError(f"{option} {str(out)!r}: folder {str(folder)!r} does not exist")
    if out.exists():
        for source in inputs:
            if source is None:
                continue
            try:
                same = os.path.samefile(out, source)
            except OSError:
                continue
            if same:
                raise InputError(f"{option} {str(out)!r} is the input file {str(source)!r}; "
                                 "refusing to overwrite it")
        if not out.is_file():
            raise OutputError(f"{option} {str(out)!r} is not a regular file; outputs are regular "
                              "files (written to a temporary file and renamed)")
    from hsiopt.io import check_writable_folder

    check_writable_folder(out, option=option)


def _options_for(args: argparse.Namespace, parameter) -> list[str]:
    """The command's options that set the library parameter(s) an error names.

    ``--name-with-dashes`` when the command has an option of that dest; a command whose options
    are named differently maps them with ``parser.set_defaults(option_names={parameter: flag})``.
    """
    names = getattr(args, "option_names", None) or {}
    found = []
    for name in ((parameter,) if isinstance(parameter, str) else parameter or ()):
        if name in names:
            found.append(names[name])
        elif hasattr(args, name):
            found.append("--" + name.replace("_", "-"))
    return found


def report_error(args: argparse.Namespace, exc: BaseException) -> int:
    """Print one line for ``exc`` on stderr and return the exit status.

    Input problems (:class:`hsiopt.errors.HsioptError`, ``OSError`` on a file the user named)
    give status 2; anything else is an internal error (status 1), still on one line. Set
    ``HSIOPT_DEBUG=1`` to see the traceback instead.
    """
    from hsiopt.errors import HsioptError

    command = getattr(args, "command_path", None) or getattr(args, "command", None) or ""
    prog = f"hsiopt {command}".strip()
    if isinstance(exc, HsioptError):
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        options = _options_for(args, getattr(exc, "parameter", None))
        if options:
            message += f"; see {', '.join(options)}"
        print(f"{prog}: error: {message}", file=sys.stderr)
        return 2
    if isinstance(exc, OSError):
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"{prog}: error: cannot access{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    message = str(exc).splitlines()[0] if str(exc) else ""
    print(
        f"{prog}: internal error: {type(exc).__name__}: {message} "
        "(please report; HSIOPT_DEBUG=1 shows the traceback)",
        file=sys.stderr,
    )
    return 1
