"""Run time against the number of agents M (beyond the paper: it reports no run times).

Five operations of the pipeline, each timed at a geometric grid of M on the paper's triangle
(vertices (0,0), (10,0), (5,8)):

* ``fill``      -- :func:`hsiopt.hid.formation.fill_polygon` (Problem 2: polygon -> exactly M slots),
  the mean over M, ..., M + 4 (how quickly the search for a lattice of exactly M points succeeds
  varies from one M to the next by up to 10x);
* ``graph``     -- :func:`hsiopt.graphs.disk.disk_graph` at nu = 2.5 x the agent spacing (mean
  degree ~20 at every M, so the graph stays sparse as M grows);
* ``J_CON``     -- :func:`hsiopt.graphs.costs.connectivity_cost` of that graph (one sparse LU of
  the grounded Laplacian; the Laplacian itself is built once, in the warm-up);
* ``step``      -- one step of the stacked controller (``StackedController.step_arrays``);
* ``planning``  -- ``Scenario.plan()`` of ``examples/scenario_paper.json`` with M agents (N = 8
  steps, 3 radii: 27 fills, 27 graphs, 27 J_CON); the paper's radii are fixed world lengths, so
  the graphs get denser as M grows and planning grows faster than the others.

Each time is the best of at least ``repeats`` runs after one warm-up (more for fast operations, up
to 0.3 s of runs, 0.05 s in quick mode; seconds, ``time.perf_counter``). The
slope of log t against log M is fitted by least squares without the smallest third of each grid
(small M is dominated by fixed costs), with its standard error; slope 1 is linear time.

All of this is our own measurement; the timings run in this process one after another (a
cluster's workers would time each other's load), so ``main`` takes no ``scheduler``. On a shared
machine the absolute times move with the load; the slopes much less.

Files in ``out_dir``: ``scaling.png`` (log-log, fitted lines), ``scaling.csv`` (operation, M,
seconds), ``summary.json`` (format version 1: the grid, the times, the slopes).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from studies._runner import write_csv

TRIANGLE = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 8.0]])
OPERATIONS = ("fill", "graph", "J_CON", "step", "planning")
QUICK = {"agents": [100, 300, 1000, 3000, 10_000], "planning": [20, 40, 80, 160], "repeats": 2,
         "budget": 0.05}
FULL = {"agents": [100, 300, 1000, 3000, 10_000, 30_000, 100_000],
        "planning": [25, 50, 100, 200, 400, 800], "repeats": 5, "budget": 0.3}
SCENARIO = Path(__file__).resolve().parent.parent / "examples" / "scenario_paper.json"


def best_time(function, repeats: int, budget: float = 0.3, most: int = 200) -> float:
    """Best wall time of ``function()`` (s) after one warm-up call: at least ``repeats`` runs,
    more until ``budget`` seconds are spent (at most ``most``), so fast operations get enough runs
    for the minimum to be meaningful on a loaded machine."""
    function()
    best, spent, runs = float("inf"), 0.0, 0
    while runs < repeats or (spent < budget and runs < most):
        start = time.perf_counter()
        function()
        elapsed = time.perf_counter() - start
        best, spent, runs = min(best, elapsed), spent + elapsed, runs + 1
    return best


def time_pipeline(m: int, repeats: int, budget: float) -> dict:
    """Seconds of fill, graph, J_CON and one controller step at ``m`` agents."""
    from hsiopt.graphs.costs import connectivity_cost
    from hsiopt.graphs.disk import disk_graph
    from hsiopt.hid.formation import fill_polygon
    from hsiopt.swarm.controller import ControllerGains, FormationGoal, StackedController, initial_state

    fill = fill_polygon(TRIANGLE, m)
    radius = 2.5 * fill.spacing
    graph = disk_graph(fill.points, radius)
    goal = FormationGoal(fill.points, scale=1.0, theta=0.3, centroid=(1.0, 2.0), radius=radius)
    state = initial_state(goal.target_positions + np.random.default_rng(0).normal(size=(m, 2)))
    controller = StackedController(graph, goal, ControllerGains(alpha=0.15, kp=0.03))
    p, v, c, q = state.p, state.v, state.c, state.q
    return {
        # the fill searches a lattice that holds exactly M points: how fast it hits M varies from
        # one M to the next (1000 agents 12 ms, 1001 agents 83 ms), so take the mean over M..M+4
        "fill": float(np.mean([best_time(lambda k=k: fill_polygon(TRIANGLE, k), repeats, budget / 5)
                               for k in range(m, m + 5)])),
        # a fresh graph each time: disk_graph's derived matrices are cached on the object
        "graph": best_time(lambda: disk_graph(fill.points, radius), repeats, budget),
        # the graph's Laplacian is cached after the warm-up: this is the factorization alone
        "J_CON": best_time(lambda: connectivity_cost(graph), repeats, budget),
        "step": best_time(lambda: controller.step_arrays(p, v, c, q), repeats, budget),
        "edges": graph.n_edges,
    }


def time_planning(m: int, repeats: int) -> float:
    """Seconds of ``Scenario.plan()`` for the paper's scenario with ``m`` agents."""
    import json

    from hsiopt.scenario import scenario_from_dict

    scenario = scenario_from_dict({**json.loads(SCENARIO.read_text()), "n_agents": m})
    return best_time(scenario.plan, repeats, budget=0.0)


def fit_slope(agents, seconds) -> dict:
    """Least-squares slope of log10 t on log10 M without the smallest third of the grid (fixed
    costs dominate there), with its standard error (NaN if fewer than 3 points remain)."""
    m = np.asarray(agents, dtype=float)
    t = np.asarray(seconds, dtype=float)
    keep = (m >= np.sort(m)[len(m) // 3]) & (t > 0)
    x, y = np.log10(m[keep]), np.log10(t[keep])
    (slope, intercept), cov = np.polyfit(x, y, 1, cov=True) if x.size > 2 else (
        np.polyfit(x, y, 1), np.full((2, 2), np.nan))
    return {"slope": float(slope), "slope_se": float(np.sqrt(cov[0, 0])),
            "intercept": float(intercept), "fitted_from_agents": m[keep].astype(int).tolist()}


def main(out_dir, seed: int = 0, quick: bool = False) -> dict:
    """Time the five operations; write the figure, the CSV and the summary; return the summary.

    ``seed`` only sets the controller's random start (the timings do not depend on it).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hsiopt.io import save_figure_atomic, write_json_atomic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    config = QUICK if quick else FULL
    times = {op: [] for op in OPERATIONS}
    edges = []
    for m in config["agents"]:
        result = time_pipeline(m, config["repeats"], config["budget"])
        edges.append(result.pop("edges"))
        for op, seconds in result.items():
            times[op].append(seconds)
    times["planning"] = [time_planning(m, config["repeats"]) for m in config["planning"]]
    grid = {op: config["planning"] if op == "planning" else config["agents"] for op in OPERATIONS}
    slopes = {op: fit_slope(grid[op], times[op]) for op in OPERATIONS}
    write_csv(out / "scaling.csv", ["operation", "agents", "seconds"],
              [[op, m, t] for op in OPERATIONS for m, t in zip(grid[op], times[op])])

    fig, ax = plt.subplots(figsize=(10.5, 5.2))
    colours = dict(zip(OPERATIONS, ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")))
    labels = {"fill": "fill polygon (mean over M..M+4)", "graph": r"$\nu$-disk graph",
              "J_CON": r"$J_{CON}$ (sparse LU)", "step": "one controller step",
              "planning": "planning (N = 8, 3 radii)"}
    for op in OPERATIONS:
        m = np.asarray(grid[op], dtype=float)
        ax.loglog(m, times[op], "o", color=colours[op], ms=5)
        fit = slopes[op]
        x = np.asarray(fit["fitted_from_agents"], dtype=float)
        ax.loglog(x, 10 ** (fit["intercept"] + fit["slope"] * np.log10(x)), "-", color=colours[op],
                  label=f"{labels[op]}: slope {fit['slope']:.2f} ± {fit['slope_se']:.2f}")
        ax.loglog(m, times[op], ":", color=colours[op], lw=0.8)
    ax.set_xlabel("number of agents M")
    ax.set_ylabel("run time (s, best of repeats)")
    ax.set_title("hsiopt run time against M (paper's triangle; our measurement)"
                 + (" [quick]" if quick else ""), fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="fitted slope ± s.e.",
              title_fontsize=8)
    fig.text(0.01, 0.01, "Solid: least-squares fit of log t on log M (smallest third of each grid "
             "left out); dotted: the measurements.\n"
             r"Graph radius $\nu$ = 2.5 × spacing; planning uses the paper's scenario and radii "
             "{10, 40, 150}. Our measurement (the paper reports no run times):\nserial, one "
             "process, best of repeated runs, on a shared 2-core machine.", fontsize=7)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    save_figure_atomic(fig, out / "scaling.png", dpi=120)
    plt.close(fig)

    summary = {"format_version": 1, "quick": quick, "seed": seed, "repeats": config["repeats"],
               "agents": grid, "edges": edges, "seconds": times, "slopes": slopes}
    write_json_atomic(out / "summary.json", summary)
    return summary


if __name__ == "__main__":
    from studies._runner import run_module_main

    run_module_main(main, "scaling")
