"""Planner timings: whole ``hsiopt plan`` processes against M (issue 9, item 9) and their parts.

Targets (issue 9, item 9), on ``examples/scenario_paper.json`` with ``agents`` changed:

- M = 1500 within 5x the M = 50 plan, whole process (``hsiopt plan --json`` in a subprocess,
  imports included), measured in the same run;
- M = 10 000 within 2 minutes.

Also reported (no target): the sparse slot assignment against the dense one at M = 1500 (time,
and how far the sparse optimum is from the dense one), the dense LAPACK J_CON against SuperLU on a
dense graph, the DSLQR mode-selection methods against the per-step argmin (issue 3), and at
M = 10 000 each dense graph's log tau (complement / envelope) against LAPACK's dense Cholesky and
LAPMOD against scipy's sparse assignment.

    python -m benchmarks.bench_planner [--agents 50,1500,10000] [--repeats 3] [--skip-parts]
                                       [--baseline ../main]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._timing import best_of

ROOT = Path(__file__).resolve().parents[1]



def _plan_process(agents: int, folder: str, root: Path = ROOT) -> float:
    """Wall time of one ``python -m hsiopt plan --json`` in ``root`` (its ``hsiopt`` is imported:
    ``-m`` puts the working directory first on the path)."""
    data = json.loads((ROOT / "examples" / "scenario_paper.json").read_text())
    data["n_agents"] = agents
    path = Path(folder) / f"scenario_{agents}.json"
    path.write_text(json.dumps(data))
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hsiopt", "plan", str(path), "--json"], check=True,
                   stdout=subprocess.DEVNULL, cwd=root)
    return time.perf_counter() - start


def whole_process(agents_list, repeats: int, baseline: Path | None = None) -> None:
    """Best-of-``repeats`` wall time of ``hsiopt plan`` per M, interleaved so load hits all alike;
    with ``baseline`` (another checkout, e.g. of main) the same plan there, right after each."""
    roots = {"this": ROOT} if baseline is None else {"this": ROOT, "baseline": baseline}
    times = {(name, m): [] for name in roots for m in agents_list}
    loads = []
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(repeats):
            for m in agents_list:
                for name, root in roots.items():
                    loads.append(os.getloadavg()[0])
                    times[name, m].append(_plan_process(m, folder, root))
    loads.append(os.getloadavg()[0])
    print(f"load average during the runs: {min(loads):.1f}-{max(loads):.1f} "
          f"on {os.cpu_count()} CPUs")
    for name in roots:
        base = min(times[name, agents_list[0]])
        for m in agents_list:
            best = min(times[name, m])
            extra = ""
            if name == "this" and baseline is not None:
                extra = f", baseline / this {min(times['baseline', m]) / best:5.2f}x"
            print(f"{name:8s} hsiopt plan, M = {m:6d}: best {best:7.2f} s of {len(times[name, m])} "
                  f"(all: {', '.join(f'{t:.2f}' for t in times[name, m])}), {best / base:5.2f}x "
                  f"M = {agents_list[0]}{extra}")
    mine = {m: min(times["this", m]) for m in agents_list}
    if 1500 in mine:
        ratio = mine[1500] / mine[agents_list[0]]
        print(f"target M = 1500 within 5x M = {agents_list[0]}: {ratio:.2f}x -> "
              f"{'met' if ratio <= 5 else 'NOT met'}")
    if 10_000 in mine:
        best = mine[10_000]
        print(f"target M = 10000 within 120 s: {best:.1f} s -> {'met' if best <= 120 else 'NOT met'}")


def parts() -> None:
    from scipy.spatial.distance import cdist

    from hsiopt.graphs.costs import operating_cost
    from hsiopt.graphs.disk import disk_graph
    from hsiopt.graphs.operating import operating_costs
    from hsiopt.hid.formation import fill_polygon
    from hsiopt.hid.planner import (
        _hid_with_valid_shapes,
        assign_slots,
        rotation_matrix,
        select_modes,
    )
    from hsiopt.scenario import load_scenario, scenario_from_dict

    data = load_scenario(ROOT / "examples" / "scenario_paper.json").to_dict()
    data["n_agents"] = 1500
    case = scenario_from_dict(data)
    _, hid, _ = _hid_with_valid_shapes(case.current, case.desired, case.horizon, 1.0, 100.0,
                                       1500.0, None, None, "riccati")
    worlds = []
    for state in hid.states[:3]:
        fill = fill_polygon(state.vertices, 1500)
        z = fill.slots + fill.offset
        z = z - z.mean(axis=0)
        worlds.append(state.centroid + state.scale * z @ rotation_matrix(state.theta).T)
    for l in (1, 2):
        prev, slots = worlds[l - 1], worlds[l]
        cost = cdist(prev, slots, "sqeuclidean")
        t_sparse, sparse = best_of(assign_slots, 3, prev, slots, "squared", method="sparse")
        t_dense, dense = best_of(assign_slots, 1, prev, slots, "squared", method="dense")
        rows = np.arange(1500)
        gap = cost[rows, sparse].sum() / cost[rows, dense].sum() - 1
        print(f"assignment l = {l}, M = 1500 (squared): sparse {t_sparse:.3f} s, dense "
              f"{t_dense:.3f} s ({t_dense / t_sparse:.0f}x); sparse total {gap:.2e} above the "
              f"dense optimum, {np.mean(sparse != dense):.0%} of agents take another slot")
    points = worlds[1] - worlds[1].mean(axis=0)
    for nu in (10.0, 40.0):
        t_new, new = best_of(operating_costs, 3, points, [nu], case.kappa)
        t_old, old = best_of(lambda r=nu: operating_cost(disk_graph(points, r), case.kappa), 3)
        print(f"J_CON + J_COM, M = 1500, nu = {nu:g} at l = 1 ({disk_graph(points, nu).n_edges} "
              f"edges): {t_new:.3f} s (KD-tree count, dense LAPACK or closed form) vs disk_graph + "
              f"SuperLU {t_old:.3f} s; |difference| {abs(new[0] - old):.2e}")
    small = load_scenario(ROOT / "examples" / "scenario_paper.json")
    plan = small.plan()
    costs = plan.mode_costs[1:]
    t_base, base = best_of(lambda: np.argmin(costs, axis=1), 20)
    for method in ("pruned", "exact", "brute"):
        t, (modes, _) = best_of(select_modes, 1, plan.hid, costs, method=method)
        print(f"dslqr {method:6s} (M = 50, N = 8): {t:.3f} s, modes equal to the per-step argmin: "
              f"{np.array_equal(modes, base)}")


def parts_10000(steps=(1, 3, 5, 8)) -> None:
    """M = 10 000, the paper's formations: each dense graph's log tau by the method
    ``dense_log_tau`` chooses against LAPACK's dense Cholesky, and one slot assignment by LAPMOD
    against scipy's LAPJVsp, same run. Costs do not depend on the agents' order, so the fills
    are used unassigned."""
    from scipy.spatial.distance import cdist

    import hsiopt.graphs.operating as operating
    from hsiopt.geometry import formation_positions
    from hsiopt.hid.formation import fill_polygon
    from hsiopt.hid.planner import _hid_with_valid_shapes, assign_slots
    from hsiopt.scenario import load_scenario

    case = load_scenario(ROOT / "examples" / "scenario_paper.json")
    _, hid, _ = _hid_with_valid_shapes(case.current, case.desired, case.horizon, 1.0, 100.0,
                                       1500.0, None, None, "riccati")
    worlds = {}
    for l in sorted(set(steps) | {2, 3}):
        state = hid.states[l]
        fill = fill_polygon(state.vertices, 10_000)
        z = np.asarray(fill.slots, dtype=float) + np.asarray(fill.offset, dtype=float)
        z -= z.mean(axis=0)
        worlds[l] = formation_positions(z, state.scale, state.theta, state.centroid)
        if l not in steps:
            continue
        points = z * state.scale
        ordered = points[operating.principal_order(points)]
        squared = cdist(ordered, ordered, "sqeuclidean")
        for nu in case.radii:
            adjacency = squared <= nu * nu
            np.fill_diagonal(adjacency, False)
            degrees = np.count_nonzero(adjacency, axis=1).astype(float)
            density = degrees.sum() / (10_000 * 9_999)
            if density < operating.ENVELOPE_FRACTION or density == 1.0:
                continue
            start = time.perf_counter()
            chosen, method = operating.dense_log_tau(adjacency, degrees)
            t_chosen = time.perf_counter() - start
            start = time.perf_counter()
            dense, _ = operating.dense_log_tau(adjacency, degrees, "dense")
            t_dense = time.perf_counter() - start
            print(f"log tau, M = 10000, l = {l}, nu = {nu:g} ({density:.1%} of the pairs): "
                  f"{method} {t_chosen:.2f} s, dense LAPACK {t_dense:.2f} s "
                  f"({t_dense / t_chosen:.1f}x), relative difference "
                  f"{abs(chosen - dense) / abs(dense):.1e} (load {os.getloadavg()[0]:.1f})")
    prev, slots = worlds[2], worlds[3]
    start = time.perf_counter()
    fast = assign_slots(prev, slots)
    t_fast = time.perf_counter() - start
    saved = sys.modules.get("lap")
    sys.modules["lap"] = None  # the scipy fallback
    try:
        start = time.perf_counter()
        slow = assign_slots(prev, slots)
        t_slow = time.perf_counter() - start
    finally:
        sys.modules.pop("lap")
        if saved is not None:
            sys.modules["lap"] = saved
    print(f"slot assignment l = 2 -> 3, M = 10000: LAPMOD {t_fast:.2f} s, scipy LAPJVsp "
          f"{t_slow:.2f} s ({t_slow / t_fast:.1f}x), same assignment: "
          f"{np.array_equal(fast, slow)}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_planner")
    parser.add_argument("--agents", default="50,1500,10000")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-parts", action="store_true")
    parser.add_argument("--baseline", type=Path, default=None,
                        help="another checkout (e.g. of main) to time the same plans in")
    args = parser.parse_args(argv)
    whole_process([int(m) for m in args.agents.split(",")], args.repeats, args.baseline)
    if not args.skip_parts:
        parts()
        parts_10000()


if __name__ == "__main__":
    main()
