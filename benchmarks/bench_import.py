"""Start-up cost of ``import hsiopt`` and ``hsiopt --help`` as ratios to a bare interpreter.

Issue 11 asks that the curated lazy API (``import hsiopt as hs``) leaves both no slower. Each
command runs ``--rounds`` times in fresh processes, interleaved with the baseline
``python -c pass`` so that the load of a shared machine hits all of them alike; the report is
the median wall time and the median of the per-round ratios to the baseline. ``--tree DIR``
times another checkout (e.g. ``main``) in the same run, by putting DIR first on ``sys.path``.

Bytecode: an installed package imports from cached ``.pyc`` files. The benchmark therefore runs
with ``PYTHONPYCACHEPREFIX`` pointed at a temporary folder (no checkout is written to) and
``PYTHONDONTWRITEBYTECODE`` removed, warms the cache with one untimed round, and reports that
("cached"); ``--no-cache`` times the compile-every-time case instead (what a shell with
``PYTHONDONTWRITEBYTECODE=1`` sees; it grows with the amount of source imported).

    python benchmarks/bench_import.py [--rounds 21] [--tree ../main] [--no-cache] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def _time(cmd, env) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def commands(tree: str | None) -> dict[str, list[str]]:
    prefix = f"import sys; sys.path.insert(0, {tree!r}); " if tree else ""
    label = f" [{os.path.basename(os.path.normpath(tree))}]" if tree else ""
    return {
        f"import hsiopt{label}": [sys.executable, "-c", prefix + "import hsiopt"],
        f"hsiopt --help{label}": [sys.executable, "-c",
                                  prefix + "import sys; sys.argv = ['hsiopt', '--help']; "
                                  "from hsiopt.cli import main; main()"],
    }


def main(rounds: int = 21, trees=(None,), cached: bool = True) -> dict:
    import tempfile

    env = dict(os.environ)
    cache = tempfile.TemporaryDirectory(prefix="hsiopt-bench-pycache-")
    if cached:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = cache.name
    else:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    baseline = [sys.executable, "-c", "pass"]
    cmds: dict[str, list[str]] = {}
    for tree in trees:
        cmds.update(commands(tree))
    for cmd in [baseline, *cmds.values()]:  # warm the bytecode cache (and the page cache)
        _time(cmd, env)
    times: dict[str, list[float]] = {name: [] for name in ["python -c pass", *cmds]}
    ratios: dict[str, list[float]] = {name: [] for name in cmds}
    for _ in range(rounds):
        base = _time(baseline, env)
        times["python -c pass"].append(base)
        for name, cmd in cmds.items():
            t = _time(cmd, env)
            times[name].append(t)
            ratios[name].append(t / base)
    cache.cleanup()
    return {
        "rounds": rounds,
        "bytecode": "cached" if cached else "compiled every run",
        "median_ms": {name: 1e3 * statistics.median(v) for name, v in times.items()},
        "median_ratio_to_bare_python": {name: statistics.median(v) for name, v in ratios.items()},
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=21)
    parser.add_argument("--tree", action="append", default=[],
                        help="also time this checkout (its hsiopt/ first on sys.path)")
    parser.add_argument("--no-cache", action="store_true",
                        help="compile every run (PYTHONDONTWRITEBYTECODE=1)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    report = main(args.rounds, trees=[None, *args.tree], cached=not args.no_cache)
    if args.json:
        print(json.dumps(report))
    else:
        for name, ms in report["median_ms"].items():
            ratio = report["median_ratio_to_bare_python"].get(name)
            print(f"{name:32s} {ms:8.1f} ms" + (f"   x{ratio:.2f} of bare python" if ratio else ""))
