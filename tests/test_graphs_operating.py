"""log tau of dense graphs (hsiopt.graphs.operating.dense_log_tau): the complement identity and the
envelope Cholesky against networkx's spanning-tree count, closed forms and the sparse LU of
hsiopt.graphs.costs; and the planner's costs at the sizes where each path is taken."""

import math

import networkx as nx
import numpy as np
import pytest
from scipy.spatial.distance import cdist

import hsiopt.graphs.operating as operating
from hsiopt.errors import InputError
from hsiopt.graphs.costs import log_spanning_tree_count, operating_cost
from hsiopt.graphs.disk import disk_graph, graph_from_edges

METHODS = ("dense", "envelope", "complement")
KAPPAS = (1e6, 0.05, 2e4)


def disk_adjacency(points, nu):
    adjacency = cdist(points, points, "sqeuclidean") <= nu * nu
    np.fill_diagonal(adjacency, False)
    return adjacency, adjacency.sum(axis=1).astype(float)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("nu", [0.35, 0.7, 1.3])  # sparse-ish, half the pairs, near-complete
def test_every_method_is_networkx_spanning_tree_count(seed, nu):
    rng = np.random.default_rng(seed)
    points = rng.uniform(0, 1, size=(30, 2))
    for order in (operating.principal_order(points), rng.permutation(30)):  # any order is exact
        adjacency, degrees = disk_adjacency(points[order], nu)
        graph = nx.from_numpy_array(adjacency.astype(np.uint8))
        if not nx.is_connected(graph):
            continue
        want = math.log(nx.number_of_spanning_trees(graph))
        for method in METHODS + ("auto",):
            got, used = operating.dense_log_tau(adjacency, degrees, method)
            assert got == pytest.approx(want, rel=1e-12, abs=1e-10), (method, used)


@pytest.mark.parametrize("m", [3, 7, 40])
def test_closed_forms(m):
    """K_M minus one edge: tau = (M - 2) M^(M - 3); a path: tau = 1; K_M: Cayley's M^(M - 2)."""
    complete = ~np.eye(m, dtype=bool)
    minus_edge = complete.copy()
    minus_edge[0, m - 1] = minus_edge[m - 1, 0] = False
    path = np.zeros((m, m), dtype=bool)
    path[np.arange(m - 1), np.arange(1, m)] = path[np.arange(1, m), np.arange(m - 1)] = True
    cases = [(complete, (m - 2) * math.log(m)),
             (minus_edge, math.log(m - 2) + (m - 3) * math.log(m)),
             (path, 0.0)]
    for adjacency, want in cases:
        for method in METHODS:
            got, _ = operating.dense_log_tau(adjacency, adjacency.sum(axis=1).astype(float),
                                             method)
            assert got == pytest.approx(want, rel=1e-12, abs=1e-11)
    # the near-complete graph is factored on its 2 agents that miss a link, the path by its
    # envelope (its grounded Laplacian is tridiagonal: nothing of the dense count)
    if m > 3:  # (for M = 3 both graphs are the path)
        assert operating.dense_log_tau(minus_edge, minus_edge.sum(axis=1) * 1.0)[1] == "complement"
        assert operating.dense_log_tau(path, path.sum(axis=1) * 1.0)[1] == "envelope"


@pytest.mark.parametrize("block", [1, 5, 64])
def test_envelope_across_block_boundaries_on_a_larger_graph(monkeypatch, block):
    """A 700-agent strip (3 x 1), nu = 0.4: blocks that do and do not divide M - 1, rows without a
    link to their left; against the sparse LU of hsiopt.graphs.costs and the dense Cholesky."""
    monkeypatch.setattr(operating, "ENVELOPE_BLOCK", block)
    rng = np.random.default_rng(9)
    points = rng.uniform(0, 1, size=(700, 2)) * [3.0, 1.0]
    points = points[operating.principal_order(points)]
    adjacency, degrees = disk_adjacency(points, 0.4)
    rows, cols = np.nonzero(np.triu(adjacency))
    want = log_spanning_tree_count(graph_from_edges(700, np.column_stack([rows, cols])))
    got, used = operating.dense_log_tau(adjacency, degrees)
    assert used == "envelope"
    assert got == pytest.approx(want, rel=1e-12)
    assert operating.dense_log_tau(adjacency, degrees, "dense")[0] == pytest.approx(want, rel=1e-12)


def test_unknown_method_is_refused():
    with pytest.raises(InputError, match="unknown log tau method"):
        operating.dense_log_tau(~np.eye(3, dtype=bool), np.full(3, 2.0), "cholmod")


def test_operating_costs_on_a_formation_where_every_path_is_taken(monkeypatch):
    """1200 agents in a strip: nu from sparse (SuperLU) over envelope and complement to complete;
    each cost equals the literal one of hsiopt.graphs.costs on disk_graph (sparse LU)."""
    used = []
    log_tau = operating.dense_log_tau

    def recording(*args, **kwargs):
        used.append(log_tau(*args, **kwargs)[1])
        return log_tau(*args, **kwargs)

    monkeypatch.setattr(operating, "dense_log_tau", recording)
    rng = np.random.default_rng(2)
    points = rng.uniform(0, 1, size=(1200, 2)) * [4.0, 1.0]
    radii = np.array([0.1, 0.5, 3.9, 5.0])
    got = operating.operating_costs(points, radii, KAPPAS)
    want = [operating_cost(disk_graph(points, nu), KAPPAS) for nu in radii]
    assert np.allclose(got, want, rtol=1e-12, atol=0)
    assert used == ["envelope", "complement"]  # 0.1: sparse LU; 5.0: complete (closed form)
