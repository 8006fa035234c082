"""Planning that scales with M (issue 9, item 9) and the planner's options (issue 10, items 2, 4).

- The sparse slot assignment is the exact optimum on its candidate graph (checked against
  scipy's dense linear_sum_assignment with the other pairs forbidden), and equals the dense
  optimum where that optimum is unique and uses candidate pairs.
- A plan is unchanged by the sparse path where the assignment is unique.
- cost_index="paper" charges mode mu(l+1) on formation l (the paper's sum over l = 0..N-1).
- connectivity="lambda2"/"kirchhoff" costs are the networkx definitions.
"""

import math
import sys
from dataclasses import replace
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from hsiopt.errors import InputError
from hsiopt.hid.planner import assign_slots, assignment_candidates, rotation_matrix
from hsiopt.scenario import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
METRIC = {"distance": "euclidean", "squared": "sqeuclidean"}


def travel(prev, slots, order, metric):
    return float(cdist(prev, slots, METRIC[metric])[np.arange(len(prev)), order].sum())


@pytest.mark.parametrize("metric", ["distance", "squared"])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("solver", ["lapmod", "scipy"])
def test_sparse_assignment_is_the_optimum_on_its_candidate_graph(monkeypatch, metric, seed,
                                                                 solver):
    """LAPMOD (lapx) and its fallback, scipy's LAPJVsp, against linear_sum_assignment on the
    dense cost restricted to the candidate pairs."""
    if solver == "scipy":
        monkeypatch.setitem(sys.modules, "lap", None)  # "import lap" raises ImportError
    rng = np.random.default_rng(seed)
    m = 120
    prev = rng.uniform(0, 10, size=(m, 2))
    # a rotated, scaled, translated and perturbed copy, shuffled: a realistic planner step
    slots = 3.0 + 1.7 * prev @ rotation_matrix(0.3).T + rng.normal(0, 0.4, size=(m, 2))
    slots = slots[rng.permutation(m)]
    order = assign_slots(prev, slots, metric, method="sparse", candidates=6)
    assert np.array_equal(np.sort(order), np.arange(m))
    rows, cols, _ = assignment_candidates(prev, slots, candidates=6)
    cost = cdist(prev, slots, METRIC[metric])
    restricted = np.full_like(cost, np.inf)
    restricted[rows, cols] = cost[rows, cols]
    _, best = linear_sum_assignment(restricted)
    assert travel(prev, slots, order, metric) == pytest.approx(
        travel(prev, slots, best, metric), rel=1e-12)
    assert np.all(np.isfinite(restricted[np.arange(m), order]))  # uses candidate pairs only
    # never better than the dense optimum
    dense = assign_slots(prev, slots, metric, method="dense")
    assert travel(prev, slots, dense, metric) <= travel(prev, slots, order, metric) * (1 + 1e-12)


@pytest.mark.parametrize("metric,shift,scale,turn", [
    # squared travel: with q = c + a p (no rotation) the identity is the unique optimum, since
    # sum ||p_i - q_s(i)||^2 = const - 2a sum <p~_i, p~_s(i)> and Cauchy-Schwarz
    ("squared", (40.0, -5.0), 1.3, 0.0),
    # total travel: only a local perturbation; any common motion makes it nearly degenerate
    ("distance", (0.0, 0.0), 1.0, 0.0),
])
def test_sparse_equals_dense_where_the_optimum_is_unique_and_local(metric, shift, scale, turn):
    """A jittered grid moved by a similarity: the dense optimum maps every agent to its own
    moved point, with a margin against swaps; the sparse method must return exactly it."""
    rng = np.random.default_rng(7)
    grid = np.stack(np.meshgrid(np.arange(25.0), np.arange(24.0)), -1).reshape(-1, 2)
    prev = grid + rng.uniform(-0.1, 0.1, size=grid.shape)  # 600 agents
    slots = np.array(shift) + scale * prev @ rotation_matrix(turn).T
    if metric == "distance":
        slots = slots + rng.uniform(-0.2, 0.2, size=slots.shape)
    perm = rng.permutation(len(prev))
    slots = slots[perm]
    sparse = assign_slots(prev, slots, metric, method="sparse")
    dense = assign_slots(prev, slots, metric, method="dense")
    auto = assign_slots(prev, slots, metric)  # 600 > DENSE_ASSIGNMENT_AGENTS: sparse
    assert np.array_equal(sparse, dense) and np.array_equal(auto, dense)
    assert np.array_equal(dense, np.argsort(perm))  # each agent to its own moved point
    # uniqueness margin: swapping any two agents' slots costs more (checked for near pairs)
    cost = cdist(prev, slots, METRIC[metric])
    i = np.arange(len(prev))
    j = np.roll(i, 1)
    swapped = cost[i, dense[j]] + cost[j, dense[i]] - cost[i, dense[i]] - cost[j, dense[j]]
    assert swapped.min() > 1e-6


def test_assignment_rejects_bad_arguments():
    with pytest.raises(InputError, match="method"):
        assign_slots(np.zeros((3, 2)), np.ones((3, 2)), method="greedy")
    with pytest.raises(InputError, match="metric"):
        assign_slots(np.zeros((3, 2)), np.ones((3, 2)), metric="l1")


def scenario(**changes):
    data = load_scenario(ROOT / "examples" / "scenario_paper.json").to_dict()
    data.update(changes)
    return scenario_from_dict(data)


def test_plan_unchanged_by_the_sparse_path_where_the_assignment_is_unique(monkeypatch):
    """Same shape drawn at both ends: every S(l) is the same polygon, so z(l) is the same fill
    and, as the formation only moves and grows, the unique squared-travel assignment keeps every
    agent in its slot (see the Cauchy-Schwarz argument above); the sparse path must find it.
    (The "distance" optimum of this case sends agents across the formation.)"""
    import hsiopt.hid.assignment as assignment

    tri = [[0, 0], [10, 0], [5, 8]]
    case = scenario(n_agents=600, horizon=4, desired={"vertices": tri, "scale": 4.0,
                                                     "theta_deg": 0.0, "centroid": [60, 40]})
    monkeypatch.setattr(assignment, "DENSE_ASSIGNMENT_AGENTS", 10_000)
    dense = case.plan()
    monkeypatch.setattr(assignment, "DENSE_ASSIGNMENT_AGENTS", 10)
    sparse = case.plan()
    assert np.array_equal(sparse.modes, dense.modes)
    assert np.array_equal(sparse.mode_costs, dense.mode_costs)
    assert sparse.cost == dense.cost
    for a, b in zip(sparse.steps, dense.steps):
        assert np.array_equal(a.formation, b.formation)
    assert np.array_equal(dense.steps[-1].formation, dense.steps[0].formation)


def test_cost_index_paper_charges_each_mode_on_the_formation_it_starts_from():
    ours = scenario().plan()
    paper = scenario(cost_index="paper").plan()
    costs = ours.mode_costs  # the same table: the index only changes which rows are charged
    assert np.array_equal(paper.mode_costs, costs)
    n = ours.horizon
    # brute force: the cheapest feasible mode per charged row (modes only weight a constant)
    assert np.array_equal(ours.modes, np.argmin(costs[1:], axis=1))
    assert np.array_equal(paper.modes, np.argmin(costs[:-1], axis=1))
    assert paper.operating_cost == pytest.approx(costs[np.arange(n), paper.modes].sum(), rel=1e-14)
    assert ours.operating_cost == pytest.approx(costs[np.arange(1, n + 1), ours.modes].sum(),
                                                rel=1e-14)
    assert paper.cost == pytest.approx(1.169082e9, rel=1e-6)  # issue 10's independent check
    assert ours.cost == pytest.approx(1.169190e9, rel=1e-6)
    assert paper.to_dict()["cost_index"] == "paper" and ours.to_dict()["cost_index"] == "target"


def test_joint_planner_with_the_paper_index_is_never_above_sequential():
    case = scenario(n_agents=20, horizon=4, scale_grid=30, cost_index="paper")
    seq = case.plan()
    joint = replace(case, planner="joint").plan()
    assert joint.cost <= seq.cost * (1 + 1e-12)
    stage = joint.mode_costs[:-1]
    assert joint.operating_cost == pytest.approx(
        stage[np.arange(joint.horizon), joint.modes].sum(), rel=1e-12)


@pytest.mark.parametrize("measure", ["lambda2", "kirchhoff"])
def test_connectivity_options_are_the_networkx_measures(measure):
    case = scenario(n_agents=30, horizon=3, connectivity=measure)
    plan = case.plan()
    k1, k2, k3 = case.kappa
    for step in plan.steps:
        points = step.formation * step.state.scale
        dist = cdist(points, points)
        for nu, got in zip(case.radii, step.mode_costs):
            g = nx.Graph()
            g.add_nodes_from(range(30))
            g.add_edges_from(zip(*np.nonzero(np.triu(dist <= nu, 1))))
            if not nx.is_connected(g):
                assert got == math.inf
                continue
            if measure == "lambda2":
                lam = np.sort(np.linalg.eigvalsh(nx.normalized_laplacian_matrix(g).toarray()))[1]
                phi = 29 * math.log(lam)
            else:
                phi = 29 * math.log(30 * 29 / nx.effective_graph_resistance(g))
            want = -k1 * (phi + 29 * math.log(k2)) + k3 * math.log(nu ** 2 * 2 * g.number_of_edges())
            assert got == pytest.approx(want, rel=1e-10)
    assert plan.to_dict()["connectivity"] == measure


def test_scenario_options_are_validated():
    with pytest.raises(InputError, match="cost_index"):
        scenario(cost_index="start")
    with pytest.raises(InputError, match="connectivity"):
        scenario(connectivity="det")
    with pytest.raises(InputError, match="at most"):
        scenario(n_agents=5000, connectivity="kirchhoff")
    with pytest.raises(InputError, match="does not have"):
        scenario(provenance={"paper": ["n_agents", "current.colour"]})
    with pytest.raises(InputError, match="twice"):
        scenario(provenance={"paper": ["n_agents"], "hsiopt": ["n_agents"]})
    ok = scenario(provenance={"paper": ["n_agents"], "hsiopt": ["current.vertices"]})
    assert ok.to_dict()["provenance"] == {"paper": ["n_agents"], "hsiopt": ["current.vertices"]}
    assert scenario_from_dict(ok.to_dict()).provenance == ok.provenance


def test_joint_planner_refuses_what_it_cannot_finish():
    from hsiopt.config import defaults

    with pytest.raises(InputError, match="joint planner"):
        scenario(n_agents=defaults["limits.max_joint_agents"] + 1, planner="joint")


def test_plan_equals_the_dense_reference_computation(monkeypatch):
    """The paper's example at M = 800: the plan with the complement / envelope factorizations and
    LAPMOD equals the one with LAPACK's dense Cholesky for every dense graph and scipy's
    assignment: same modes, same slots, costs to rounding."""
    import hsiopt.graphs.operating as operating

    used = []
    log_tau = operating.dense_log_tau

    def recording(adjacency, degrees, method="auto"):
        value, chosen = log_tau(adjacency, degrees, method)
        used.append(chosen)
        return value, chosen

    case = scenario(n_agents=800)
    monkeypatch.setattr(operating, "dense_log_tau", recording)
    fast = case.plan()
    assert {"envelope", "complement"} <= set(used)
    monkeypatch.setattr(operating, "dense_log_tau",
                        lambda adjacency, degrees, method="auto": log_tau(adjacency, degrees,
                                                                          "dense"))
    monkeypatch.setitem(sys.modules, "lap", None)  # scipy's sparse assignment
    reference = case.plan()
    assert np.array_equal(fast.modes, reference.modes)
    assert np.allclose(fast.mode_costs, reference.mode_costs, rtol=1e-13, atol=0)
    assert fast.cost == pytest.approx(reference.cost, rel=1e-13)
    for a, b in zip(fast.steps, reference.steps):
        assert np.array_equal(a.formation, b.formation)


def test_costs_beside_the_assignments_equal_the_sequential_ones(monkeypatch):
    """Large plans compute the operating costs on the fills in a second thread; forced on at
    M = 700, the plan equals the sequential one (costs on the assigned formations)."""
    import hsiopt.hid.planner as planner

    case = scenario(n_agents=700)
    sequential = case.plan()
    monkeypatch.setattr(planner, "OVERLAP_AGENTS", 0)
    overlapped = case.plan()
    assert np.array_equal(overlapped.modes, sequential.modes)
    assert np.allclose(overlapped.mode_costs, sequential.mode_costs, rtol=1e-13, atol=0)
    for a, b in zip(overlapped.steps, sequential.steps):
        assert np.array_equal(a.formation, b.formation)
