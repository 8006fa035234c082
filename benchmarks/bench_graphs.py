"""Benchmark of hsiopt.graphs at swarm scale (issue 2, section 6).

Targets on the 2-core machine, M = 100 000 agents on a grid-like formation:
graph build < 1 s, J_CON < 15 s ("a few seconds with a good ordering"). Baselines measured in
the same run: building the bare cKDTree (graph build), one sparse Laplacian mat-vec (J_CON), and
the dense ``slogdet`` of the literal G = F^T L^N F at M = 2000 (speed-up of the identity).

Run: ``python -m benchmarks.bench_graphs [--agents 100000] [--repeats 3] [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

GRAPH_TARGET_S = 1.0
JCON_TARGET_S = 15.0


def jittered_grid(n_agents: int, jitter: float = 0.15, seed: int = 0) -> np.ndarray:
    """First ``n_agents`` points of a unit-spacing square grid, each moved by U(-jitter, jitter)."""
    rng = np.random.default_rng(seed)
    side = math.ceil(math.sqrt(n_agents))
    xs, ys = np.meshgrid(np.arange(side, dtype=float), np.arange(side, dtype=float))
    points = np.column_stack([xs.ravel(), ys.ravel()])[:n_agents]
    return points + rng.uniform(-jitter, jitter, size=points.shape)


def best_time(func, repeats: int) -> tuple[float, object]:
    """Smallest wall time over ``repeats`` calls (seconds) and the last result."""
    best, result = math.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = func()
        best = min(best, time.perf_counter() - start)
    return best, result


def main(argv: list[str] | None = None) -> dict:
    from scipy.spatial import cKDTree

    from hsiopt.graphs.costs import connectivity_cost, logdet_G, logdet_G_dense
    from hsiopt.graphs.disk import disk_graph
    from hsiopt.graphs.spectral import ORDERINGS, lambda2_metropolis, lambda2_normalized

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=100_000)
    parser.add_argument("--radius", type=float, default=1.45, help="~6 neighbours on the grid")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="M = 10 000, skip slow parts")
    args = parser.parse_args(argv)
    m = 10_000 if args.quick else args.agents
    results: dict = {"agents": m, "radius": args.radius}

    points = jittered_grid(m)
    print(f"== M = {m} agents, jittered unit grid, nu = {args.radius}")

    # ---- graph build vs bare KD-tree
    t_tree, _ = best_time(lambda: cKDTree(points), args.repeats)
    t_graph, graph = best_time(lambda: disk_graph(points, args.radius), args.repeats)
    print(
        f"graph: {graph.n_edges} edges, mean degree {graph.degrees.mean():.2f}, "
        f"connected={graph.is_connected}"
    )
    print(f"  cKDTree build alone (baseline)      {t_tree:8.4f} s")
    print(
        f"  disk_graph (tree + pairs + CSR)     {t_graph:8.4f} s   ratio {t_graph / t_tree:6.1f}x   "
        f"target < {GRAPH_TARGET_S} s: {'MET' if t_graph < GRAPH_TARGET_S else 'NOT MET'}"
    )
    results.update(tree_s=t_tree, graph_s=t_graph, graph_target_met=t_graph < GRAPH_TARGET_S)

    def graph_with_matrices():
        # disk_graph builds the adjacency only; the derived matrices are cached on first use
        g = disk_graph(points, args.radius)
        _ = (g.degrees, g.laplacian, g.normalized_laplacian, g.random_walk_laplacian,
             g.metropolis_weights, g.is_connected)
        return g

    t_all, _ = best_time(graph_with_matrices, args.repeats)
    print(
        f"  {'+ D, L, L^N, D^-1 L, W, components':36s}{t_all:8.4f} s   ratio "
        f"{t_all / t_tree:6.1f}x   (also < {GRAPH_TARGET_S} s: {'yes' if t_all < GRAPH_TARGET_S else 'NO'})"
    )
    results.update(graph_all_matrices_s=t_all)

    # ---- J_CON vs one sparse mat-vec, default ordering (graph matrices already cached)
    graph.laplacian  # noqa: B018 - build the cached Laplacian outside the timing of J_CON
    x = np.random.default_rng(1).standard_normal(m)
    t_matvec, _ = best_time(lambda: graph.laplacian @ x, max(args.repeats, 10))
    repeats_jcon = 1 if args.quick else max(1, min(args.repeats, 2))
    t_jcon, j_con = best_time(lambda: connectivity_cost(graph), repeats_jcon)
    print(f"  one sparse mat-vec L @ x (baseline) {t_matvec:8.5f} s")
    print(
        f"  J_CON (MMD_AT_PLUS_A, default)      {t_jcon:8.4f} s   ratio {t_jcon / t_matvec:8.0f}x  "
        f"target < {JCON_TARGET_S} s: {'MET' if t_jcon < JCON_TARGET_S else 'NOT MET'}   "
        f"(J_CON = {j_con:.6e})"
    )
    results.update(matvec_s=t_matvec, jcon_s=t_jcon, jcon=j_con, jcon_target_met=t_jcon < JCON_TARGET_S)

    # ---- orderings: all at M = 10 000, the competitive ones also at full size
    small = disk_graph(jittered_grid(10_000, seed=2), args.radius)
    print("orderings, log det G at M = 10 000:")
    order_times = {}
    reference = None
    for ordering in ORDERINGS:
        t, value = best_time(lambda o=ordering: logdet_G(small, ordering=o), 1)
        reference = value if reference is None else reference
        order_times[ordering] = t
        print(f"  {ordering:14s} {t:8.4f} s   log det G = {value:.10f}  (diff {value - reference:+.1e})")
    results["orderings_10k_s"] = order_times
    if not args.quick and m > 10_000:
        print(f"orderings at M = {m} (RCM, NATURAL, MMD_ATA are far slower; see the 10 000 run):")
        for ordering in ("COLAMD",):
            t, value = best_time(lambda o=ordering: logdet_G(graph, ordering=o), 1)
            print(f"  {ordering:14s} {t:8.4f} s   ratio vs default {t / t_jcon:5.2f}x")
            results[f"jcon_{ordering}_s"] = t

    # ---- dense reference vs identity at M = 2000
    mid = disk_graph(jittered_grid(2000, seed=3), args.radius)
    t_dense, v_dense = best_time(lambda: logdet_G_dense(mid), 1)
    t_sparse, v_sparse = best_time(lambda: logdet_G(mid), args.repeats)
    print("M = 2000: log det G")
    print(f"  dense F^T L^N F + slogdet (baseline) {t_dense:8.4f} s   value {v_dense:.12f}")
    print(
        f"  spanning-tree identity, sparse LU    {t_sparse:8.4f} s   value {v_sparse:.12f}   "
        f"speed-up {t_dense / t_sparse:7.0f}x   |diff| {abs(v_dense - v_sparse):.1e}"
    )
    results.update(dense_2000_s=t_dense, sparse_2000_s=t_sparse, speedup_2000=t_dense / t_sparse)

    # ---- lambda_2 (no target; informative)
    if not args.quick:
        t_l2n, l2n = best_time(lambda: lambda2_normalized(graph), 1)
        t_l2w, l2w = best_time(lambda: lambda2_metropolis(graph), 1)
        print(f"lambda2 at M = {m} (sparse, grounded shift-invert Lanczos; no target):")
        print(f"  lambda2^N = {l2n:.6e} in {t_l2n:.2f} s;  lambda2^W = {l2w:.6e} in {t_l2w:.2f} s")
        results.update(lambda2_normalized_s=t_l2n, lambda2_metropolis_s=t_l2w)
    return results


if __name__ == "__main__":
    main()
