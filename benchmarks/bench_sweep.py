"""Sweeps on Dask: speed-up of a local cluster over serial, and the cost of scheduling a task.

Targets (issue 13, section 4):

* a 200-point stability sweep with 2 local workers at least 1.6x faster than serial (2 cores);
* scheduling overhead per task under 20 ms;
* ``hsiopt reproduce`` full run, serial against a local cluster (``--reproduce``; minutes).

Measured as a user runs them: ``hsiopt sweep SWEEP.json --out DIR --scheduler none`` (the
baseline, same run) against ``--workers 2`` (a LocalCluster started by the command), each a fresh
process, wall time around the whole command (cluster start-up included; the sweep's own
``seconds`` and the tasks' summed ``sweep.seconds`` are printed too). The two alternate for
``--rounds`` rounds, so a change of the shared machine's load hits both.

Baselines of the machine itself, each round: two CPU-bound Python loops in two processes against
one (``parallel_capacity``: 2.0 when both cores are free, less when other jobs share them), and two
serial runs of the same sweep started together against one (``workload_capacity``: what any
scheduler could gain with two processes for this numpy-heavy workload; below 2 when the two vCPUs
share a physical core's floating-point units or the memory system).

Overhead per task, two ways: (a) the engine alone, ``run_tasks`` of 2000 no-op tasks on a
2-worker cluster that is already up (wall / tasks); (b) the sweep's own per-point cost in the
200-point run, ``(seconds - start-up - sum(task seconds) / workers) / points`` (driver, Parquet
writes, gathering, progress bar; the cluster's start-up is reported on its own).

Workloads (:data:`WORKLOADS`, our choices; ``--workloads example,light``): ``example`` is the
base of the issue's own example sweep (M = 50, the command's default k_p scan, ~0.5 s a point);
``light`` is M = 30 with a coarse scan (~70 ms a point), where the fixed costs (cluster start-up,
the workers' first imports, the driver's Dask work on the same two cores) weigh most.

Run with ``python -m benchmarks.bench_sweep [--points 200] [--rounds 2] [--workloads A,B]
[--no-pairs] [--reproduce [--only A,B]]`` (``--reproduce-only`` skips the sweep figures).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_SPEEDUP = 1.6
TARGET_OVERHEAD_MS = 20.0
ROOT = Path(__file__).resolve().parents[1]


#: The workloads (our choices of point size; the issue fixes only "a 200-point stability sweep").
#: ``example``: the base of the issue's own example sweep (the paper's triangle, M = 50, s = 10,
#: the ``stability`` command's default k_p scan), about 0.5 s a point on a quiet core.
#: ``light``: M = 30 with a coarse scan (10 points, tol 1e-3), about 70 ms a point, below the
#: ~100 ms a task that Dask's best-practices guide names as the size at which its overhead stops
#: mattering.
WORKLOADS = {
    "example": {"polygon": "0,0;10,0;5,8", "agents": 50, "scale": 10},
    "light": {"polygon": "0,0;10,0;5,8", "agents": 30, "scale": 10, "scan_points": 10, "tol": 1e-3},
}


def stability_sweep(points: int, workload: str = "light") -> dict:
    """``points`` stability points of ``workload`` (:data:`WORKLOADS`): random log-uniform radius
    15-150 and k_p 0.005-0.9, alpha in {0.15, 0.5}."""
    return {"task": "stability", "seed": 0, "base": dict(WORKLOADS[workload]),
            "random": {"count": points, "radius": {"low": 15, "high": 150, "scale": "log"},
                       "kp": {"low": 0.005, "high": 0.9, "scale": "log"}, "alpha": [0.15, 0.5]}}


def _sweep_command(sweep: Path, out: Path, *options) -> tuple[float, dict]:
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "hsiopt", "sweep", str(sweep), "--out", str(out),
                             "--json", "--no-progress", *options], capture_output=True, text=True)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"hsiopt sweep failed: {result.stderr.strip()}")
    report = json.loads(result.stdout)
    from hsiopt.sweep.store import read_results

    rows = read_results(out / "results.parquet")
    report["task_seconds"] = sum(r["sweep.seconds"] for r in rows)
    report["errors"] = sum(1 for r in rows if r["sweep.error"])
    return wall, report


def speedup(points: int, rounds: int, workload: str = "light", with_pairs: bool = True) -> dict:
    folder = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    sweep = folder / "sweep.json"
    sweep.write_text(json.dumps(stability_sweep(points, workload)))
    serial, local, capacity, pairs = [], [], [], []
    for r in range(rounds):
        capacity.append(parallel_capacity())
        wall_s, rep_s = _sweep_command(sweep, folder / "serial", "--scheduler", "none")
        pairs.append(_two_serial_at_once(sweep, folder) if with_pairs else None)
        wall_l, rep_l = _sweep_command(sweep, folder / "local", "--workers", "2", "--dashboard", "none")
        serial.append((wall_s, rep_s))
        local.append((wall_l, rep_l))
        per_point = (rep_l["seconds"] - rep_l["startup_seconds"] - rep_l["task_seconds"] / 2) / points
        pair_text = (f"{2 * wall_s / pairs[-1]:.2f}x (this sweep, two serial runs at once: "
                     f"{pairs[-1]:.1f} s)" if pairs[-1] else "not measured (--no-pairs)")
        print(f"{workload} round {r + 1}: serial {wall_s:6.1f} s (sweep {rep_s['seconds']:.1f} s, tasks "
              f"{rep_s['task_seconds']:.1f} s) | 2 workers {wall_l:6.1f} s (sweep "
              f"{rep_l['seconds']:.1f} s of which start-up {rep_l['startup_seconds']:.1f} s, tasks "
              f"{rep_l['task_seconds']:.1f} s) | speed-up "
              f"{wall_s / wall_l:.2f}x, sweep overhead {1e3 * per_point:.1f} ms/point; two "
              f"processes could gain {capacity[-1]:.2f}x (CPU-bound loop), {pair_text}",
              flush=True)
    shutil.rmtree(folder, ignore_errors=True)
    best_serial = min(w for w, _ in serial)
    best_local = min(w for w, _ in local)
    overhead = min((rep["seconds"] - rep["startup_seconds"] - rep["task_seconds"] / 2) / points
                   for _, rep in local)
    return {"workload": workload, "base": WORKLOADS[workload], "points": points,
            "serial_s": best_serial, "local_s": best_local,
            "speedup": best_serial / best_local,
            "parallel_capacity": max(capacity),
            "workload_capacity": max((2 * w / p for (w, _), p in zip(serial, pairs) if p),
                                     default=None),
            "local_startup_s": min(rep["startup_seconds"] for _, rep in local),
            "sweep_overhead_ms": 1e3 * overhead,
            "errors": sum(rep["errors"] for _, rep in serial + local)}


SPIN = ("import time\nt = time.perf_counter()\nx = 0\nfor i in range(10_000_000):\n    x += i\n"
        "print(time.perf_counter() - t)")


def parallel_capacity() -> float:
    """What two processes can gain here right now: 2 x (one CPU-bound loop alone) / (the same
    loop, two at once in two processes). 2.0 on an idle 2-core machine; less when other jobs
    share the cores (the speed-up target is only reachable when this is near 2)."""
    def spin(n):
        procs = [subprocess.Popen([sys.executable, "-c", SPIN], stdout=subprocess.PIPE, text=True)
                 for _ in range(n)]
        return max(float(p.communicate()[0]) for p in procs)

    alone, together = spin(1), spin(2)
    return 2.0 * alone / together


def _two_serial_at_once(sweep: Path, folder: Path) -> float:
    """Wall time of two ``--scheduler none`` runs of the same sweep started together: the best any
    scheduler can do with two processes on this machine is 2 x serial / this."""
    for name in ("pair0", "pair1"):
        shutil.rmtree(folder / name, ignore_errors=True)
    start = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-m", "hsiopt", "sweep", str(sweep), "--out",
                               str(folder / name), "--scheduler", "none", "--no-progress", "--json"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for name in ("pair0", "pair1")]
    for proc in procs:
        proc.wait()
    return time.perf_counter() - start


def noop(x):
    return x


def engine_overhead(tasks: int = 2000) -> dict:
    from hsiopt.sweep.engine import dask_client, run_tasks

    with dask_client("local", workers=2, dashboard=None) as client:
        list(run_tasks(noop, range(50), client))  # warm-up
        start = time.perf_counter()
        done = sum(1 for _ in run_tasks(noop, range(tasks), client))
        wall = time.perf_counter() - start
    assert done == tasks
    return {"tasks": tasks, "wall_s": wall, "per_task_ms": 1e3 * wall / tasks}


def reproduce(only: str | None = None) -> dict:
    """``hsiopt reproduce`` (full, not --quick) with ``--scheduler none`` and then ``local``."""
    out = {}
    for scheduler in ("none", "local"):
        folder = Path(tempfile.mkdtemp(prefix=f"bench-reproduce-{scheduler}-"))
        start = time.perf_counter()
        command = [sys.executable, "-m", "hsiopt", "reproduce", "--out", str(folder), "--scheduler",
                   scheduler, "--dashboard", "none", "--json"] + (["--only", only] if only else [])
        result = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - start
        if result.returncode != 0:
            raise SystemExit(f"hsiopt reproduce failed: {result.stderr.strip()[-500:]}")
        studies = json.loads(result.stdout)["studies"]
        out[scheduler] = {"wall_s": wall, **{n: s["seconds"] for n, s in studies.items()}}
        print(f"reproduce --scheduler {scheduler}: {wall:.1f} s  "
              + ", ".join(f"{n} {s['seconds']:.1f} s" for n, s in studies.items()))
        shutil.rmtree(folder, ignore_errors=True)
    out["speedup"] = out["none"]["wall_s"] / out["local"]["wall_s"]
    print(f"reproduce speed-up with a local cluster: {out['speedup']:.2f}x")
    return out


def main(points: int = 200, rounds: int = 2, with_reproduce: bool = False,
         only: str | None = None, skip_sweep: bool = False,
         workloads: tuple[str, ...] = ("example", "light"), with_pairs: bool = True) -> dict:
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    result = {}
    if skip_sweep:
        result["reproduce"] = reproduce(only)
        return result
    for workload in workloads:
        s = result[f"speedup_{workload}"] = speedup(points, rounds, workload, with_pairs)
        pair_text = (f", two serial runs of this sweep at most {s['workload_capacity']:.2f}x"
                     if s["workload_capacity"] else "")
        print(f"{points}-point stability sweep, workload {workload} {s['base']}: serial "
              f"{s['serial_s']:.1f} s, 2 local workers {s['local_s']:.1f} s (best of {rounds}): "
              f"{s['speedup']:.2f}x (target >= {TARGET_SPEEDUP}x: "
              f"{'met' if s['speedup'] >= TARGET_SPEEDUP else 'NOT met'}); two CPU-bound processes "
              f"gained at most {s['parallel_capacity']:.2f}x{pair_text} in the same rounds",
              flush=True)
    e = engine_overhead()
    result["engine"] = e
    sweep_overhead = max(result[f"speedup_{w}"]["sweep_overhead_ms"] for w in workloads)
    print(f"engine overhead: {e['tasks']} no-op tasks on 2 workers in {e['wall_s']:.2f} s = "
          f"{e['per_task_ms']:.2f} ms per task; sweep's own overhead at most {sweep_overhead:.1f} "
          f"ms per point (target < {TARGET_OVERHEAD_MS:g} ms: "
          f"{'met' if max(e['per_task_ms'], sweep_overhead) < TARGET_OVERHEAD_MS else 'NOT met'})")
    if with_reproduce:
        result["reproduce"] = reproduce(only)
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--reproduce", action="store_true", help="also time hsiopt reproduce (minutes)")
    parser.add_argument("--only", default=None, help="studies for --reproduce (hsiopt reproduce --only)")
    parser.add_argument("--reproduce-only", action="store_true", help="time only hsiopt reproduce")
    parser.add_argument("--workloads", default="example,light",
                        help="comma-separated: example (the issue's base, M = 50), light (M = 30, "
                             "coarse scan)")
    parser.add_argument("--no-pairs", action="store_true",
                        help="skip the two-serial-runs-at-once baseline (it doubles the time)")
    args = parser.parse_args()
    names = tuple(w.strip() for w in args.workloads.split(",") if w.strip())
    unknown = [w for w in names if w not in WORKLOADS]
    if unknown or not names:
        parser.error(f"--workloads: unknown {', '.join(unknown) or '(none given)'}; "
                     f"choose from {', '.join(WORKLOADS)}")
    main(args.points, args.rounds, args.reproduce or args.reproduce_only, args.only,
         args.reproduce_only, names, not args.no_pairs)
