"""lambda_2 of L^N, L^W and L: networkx, dense definitions, closed forms, dense == sparse."""

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsiopt.errors import InputError
from hsiopt.graphs.disk import disk_graph, graph_from_edges
from hsiopt.graphs.spectral import (
    ORDERINGS,
    GroundedFactorization,
    algebraic_connectivity,
    lambda2_metropolis,
    lambda2_normalized,
)


def from_networkx(g):
    g = nx.convert_node_labels_to_integers(g)
    return graph_from_edges(g.number_of_nodes(), list(g.edges()))


def second_eigenvalue(dense):
    return float(np.sort(np.linalg.eigvalsh(dense))[1])


def nx_normalized_lambda2(graph):
    g = nx.Graph()
    g.add_nodes_from(range(graph.n_agents))
    g.add_edges_from(map(tuple, graph.edges()))
    return second_eigenvalue(nx.normalized_laplacian_matrix(g, nodelist=range(graph.n_agents)).toarray())


def metropolis_laplacian_dense(adj):
    d = adj.sum(axis=1)
    m = adj.shape[0]
    w = np.where(adj > 0, 1.0 / (1.0 + np.maximum(d[:, None], d[None, :])), 0.0)
    w[np.arange(m), np.arange(m)] = 1.0 - w.sum(axis=1)
    return np.eye(m) - w


STRUCTURED = {
    "path": nx.path_graph(9),
    "star": nx.star_graph(7),
    "lollipop": nx.lollipop_graph(5, 4),
    "barbell": nx.barbell_graph(4, 2),
    "wheel": nx.wheel_graph(8),
    "petersen": nx.petersen_graph(),
    "tree": nx.balanced_tree(2, 3),
}


@pytest.mark.parametrize("name", sorted(STRUCTURED))
@pytest.mark.parametrize("method", ["dense", "sparse"])
def test_structured_graphs_against_networkx_and_dense(name, method):
    g = STRUCTURED[name]
    graph = from_networkx(g)
    nodes = list(range(graph.n_agents))
    g = nx.relabel_nodes(g, dict(zip(g.nodes(), nodes, strict=True)))
    want_n = second_eigenvalue(nx.normalized_laplacian_matrix(g, nodelist=nodes).toarray())
    assert lambda2_normalized(graph, method=method) == pytest.approx(want_n, rel=1e-9, abs=1e-12)
    want_l = nx.algebraic_connectivity(g, tol=1e-13, method="tracemin_lu")
    assert algebraic_connectivity(graph, method=method) == pytest.approx(want_l, rel=1e-8)
    want_w = second_eigenvalue(metropolis_laplacian_dense(nx.to_numpy_array(g, nodelist=nodes)))
    assert lambda2_metropolis(graph, method=method) == pytest.approx(want_w, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("n", [2, 3, 5, 12])
def test_closed_forms_complete_and_path(n):
    complete = from_networkx(nx.complete_graph(n))
    # K_n: L^N = (n I - J) / (n - 1); W = J / n so L^W = I - J / n; L = n I - J.
    assert lambda2_normalized(complete) == pytest.approx(n / (n - 1), rel=1e-12)
    assert lambda2_metropolis(complete) == pytest.approx(1.0, rel=1e-12)
    assert algebraic_connectivity(complete) == pytest.approx(n, rel=1e-12)
    path = from_networkx(nx.path_graph(n))
    # P_n: L eigenvalues 2 - 2 cos(pi k / n); L^N eigenvalues 1 - cos(pi k / (n - 1)).
    assert algebraic_connectivity(path) == pytest.approx(2 - 2 * math.cos(math.pi / n), rel=1e-10)
    assert lambda2_normalized(path) == pytest.approx(1 - math.cos(math.pi / (n - 1)), rel=1e-10)


def test_large_sparse_against_closed_forms():
    # 60 x 50 torus (4-regular): L eigenvalues (2 - 2 cos(2 pi a / 60)) + (2 - 2 cos(2 pi b / 50)),
    # L^N = L / 4 and, with Metropolis weights 1/5, L^W = L / 5. M = 3000 > DENSE_LIMIT -> sparse.
    torus = from_networkx(nx.grid_2d_graph(60, 50, periodic=True))
    base = 2 - 2 * math.cos(2 * math.pi / 60)
    assert lambda2_normalized(torus) == pytest.approx(base / 4, rel=1e-9)
    assert lambda2_metropolis(torus) == pytest.approx(base / 5, rel=1e-9)
    # 70 x 30 integer grid as a disk graph with nu = 1 (distance exactly 1): P_70 x P_30.
    grid = np.array([[i, j] for i in range(70) for j in range(30)], dtype=float)
    graph = disk_graph(grid, 1.0)
    want = 2 - 2 * math.cos(math.pi / 70)
    for ordering in ("MMD_AT_PLUS_A", "COLAMD"):
        got = algebraic_connectivity(graph, method="sparse", ordering=ordering)
        assert got == pytest.approx(want, rel=1e-9)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(4, 150), density=st.floats(1.5, 4.0))
def test_dense_and_sparse_agree_on_random_disk_graphs(seed, m, density):
    rng = np.random.default_rng(seed)
    side = math.sqrt(m)
    points = rng.uniform(0.0, side, size=(m, 2))
    graph = disk_graph(points, density)
    for func in (lambda2_normalized, lambda2_metropolis, algebraic_connectivity):
        dense = func(graph, method="dense")
        sparse = func(graph, method="sparse")
        if graph.is_connected:
            assert dense > 0
            assert sparse == pytest.approx(dense, rel=1e-8)
        else:
            assert dense == 0.0 and sparse == 0.0
    if graph.is_connected:
        l2n = lambda2_normalized(graph)
        assert l2n == pytest.approx(nx_normalized_lambda2(graph), rel=1e-9)
        # trace(L^N) = M and lambda_2 is the smallest of the M - 1 non-zero eigenvalues
        assert l2n <= m / (m - 1) + 1e-12


def test_disconnected_is_exactly_zero_and_single_agent_is_inf():
    two_clusters = np.array([[0, 0], [0.5, 0], [10, 0], [10.5, 0], [10, 0.5]], dtype=float)
    graph = disk_graph(two_clusters, 1.0)
    assert not graph.is_connected
    for func in (lambda2_normalized, lambda2_metropolis, algebraic_connectivity):
        for method in ("auto", "dense", "sparse"):
            assert func(graph, method=method) == 0.0
        assert func(disk_graph(np.zeros((1, 2)), 1.0)) == math.inf
    isolated = disk_graph(np.array([[0.0, 0.0], [5.0, 0.0]]), 1.0)
    assert lambda2_normalized(isolated) == 0.0


def test_bad_method_and_ordering_raise():
    graph = from_networkx(nx.path_graph(5))
    with pytest.raises(InputError, match="unknown method"):
        lambda2_normalized(graph, method="arpack")
    with pytest.raises(InputError, match="unknown ordering"):
        GroundedFactorization.factor(graph.laplacian, ordering="METIS")


@pytest.mark.parametrize("ordering", ORDERINGS)
def test_grounded_factorization_solves_and_logdet(ordering):
    graph = disk_graph(np.random.default_rng(3).uniform(0, 6, size=(60, 2)), 2.0)
    assert graph.is_connected
    lap = graph.laplacian.toarray()
    factor = GroundedFactorization.factor(graph.laplacian, ground=7, ordering=ordering)
    reduced = np.delete(np.delete(lap, 7, axis=0), 7, axis=1)
    assert factor.logdet() == pytest.approx(np.linalg.slogdet(reduced)[1], rel=1e-11)
    rhs = np.random.default_rng(4).standard_normal(60)
    rhs -= rhs.mean()  # orthogonal to the kernel vector 1
    x = factor.solve(rhs)
    assert x[7] == 0.0
    assert np.allclose(lap @ x, rhs, atol=1e-10)
