"""``hsiopt reproduce``: regenerate the paper's figures (and the extra studies) into ``paper_figs/``."""

from __future__ import annotations

import sys
from pathlib import Path

from hsiopt.cli._common import add_json_flag, emit, nonnegative_int


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="regenerate every figure of the paper (and the extra studies) into paper_figs/",
        description=(
            "Run the study scripts in studies/ (from a clone of hsiopt) and write each one's PNG "
            "figures and the numbers behind them into OUT/<study>/."
        ),
    )
    parser.add_argument("--out", default="paper_figs", help="output folder (default: paper_figs)")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="seed passed to every study")
    parser.add_argument("--quick", action="store_true", help="small, fast versions of every study")
    parser.add_argument("--only", default=None, help="comma-separated study names to run")
    parser.add_argument("--paper-only", action="store_true", help="only the paper's figures")
    parser.add_argument("--studies-dir", default=None,
                        help="folder that contains the studies/ package (default: current folder)")
    add_json_flag(parser)
    parser.set_defaults(handler=run)


def _import_studies(studies_dir: str | None):
    import importlib

    from hsiopt.errors import InputError

    root = Path(studies_dir) if studies_dir else Path.cwd()
    if not (root / "studies" / "__init__.py").is_file():
        raise InputError(
            f"no studies/ package in {str(root)!r}: run 'hsiopt reproduce' from a clone of hsiopt "
            "or pass --studies-dir"
        )
    if str(root.resolve()) not in sys.path:
        sys.path.insert(0, str(root.resolve()))
    package = importlib.import_module("studies")
    if not hasattr(package, "ALL_STUDIES"):
        raise InputError(f"{root / 'studies'} is not hsiopt's studies package")
    return package


def run(args) -> int:
    import importlib
    import time

    from hsiopt.errors import InputError

    package = _import_studies(args.studies_dir)
    names = list(package.PAPER_STUDIES if args.paper_only else package.ALL_STUDIES)
    if args.only is not None:
        wanted = [n.strip() for n in args.only.split(",") if n.strip()]
        if not wanted:
            raise InputError(f"--only names no study, got {args.only!r}; choose from "
                             f"{', '.join(package.ALL_STUDIES)}")
        unknown = [n for n in wanted if n not in package.ALL_STUDIES]
        if unknown:
            raise InputError(
                f"unknown study {unknown[0]!r}; choose from {', '.join(package.ALL_STUDIES)}"
            )
        names = wanted
    out_root = Path(args.out)
    results = {}
    for name in names:
        module = importlib.import_module(f"studies.{name}")
        out_dir = out_root / name
        out_dir.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        summary = module.main(str(out_dir), seed=args.seed, quick=args.quick)
        seconds = time.perf_counter() - start
        files = sorted(str(p.relative_to(out_root)) for p in out_dir.rglob("*") if p.is_file())
        results[name] = {"seconds": round(seconds, 2), "files": files, "summary": summary}
        if not args.json:
            print(f"{name}: {len(files)} files in {out_dir} ({seconds:.1f} s)", file=sys.stderr)
    payload = {"out": str(out_root), "quick": args.quick, "seed": args.seed, "studies": results}
    lines = [f"wrote {sum(len(r['files']) for r in results.values())} files into {out_root}/"]
    for name, r in results.items():
        pngs = [f for f in r["files"] if f.endswith(".png")]
        lines.append(f"  {name}: {', '.join(pngs) if pngs else '(no figures)'}")
    return emit(args, payload, "\n".join(lines))
