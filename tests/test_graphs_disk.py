"""nu-disk graph construction and its matrices, against brute force, dense formulas and networkx."""

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsiopt.errors import InputError
from hsiopt.graphs.disk import disk_graph, graph_from_edges


def brute_adjacency(points, radius):
    """O(M^2) definition: a_ij = 1 iff ||p_i - p_j|| <= nu and i != j."""
    diff = points[:, None, :] - points[None, :, :]
    dist = np.sqrt((diff**2).sum(axis=-1))
    adj = (dist <= radius).astype(float)
    np.fill_diagonal(adj, 0.0)
    return adj


def to_networkx(graph):
    g = nx.Graph()
    g.add_nodes_from(range(graph.n_agents))
    g.add_edges_from(map(tuple, graph.edges()))
    return g


def random_points(seed, m, side=10.0):
    return np.random.default_rng(seed).uniform(0.0, side, size=(m, 2))


@pytest.mark.parametrize("seed,m,radius", [(0, 80, 1.5), (1, 120, 2.0), (2, 50, 4.0), (3, 30, 0.5)])
def test_adjacency_matches_brute_force_distance_check(seed, m, radius):
    points = random_points(seed, m)
    graph = disk_graph(points, radius)
    want = brute_adjacency(points, radius)
    assert np.array_equal(graph.adjacency.toarray(), want)
    assert graph.n_edges == int(want.sum()) // 2
    assert np.array_equal(graph.degrees, want.sum(axis=1))
    edges = graph.edges()
    assert edges.shape == (graph.n_edges, 2)
    assert np.all(edges[:, 0] < edges[:, 1])
    assert [tuple(e) for e in edges] == sorted(zip(*np.nonzero(np.triu(want, 1)), strict=True))
    for i in (0, m // 2, m - 1):
        assert np.array_equal(graph.neighbors(i), np.flatnonzero(want[i]))


def test_points_exactly_at_distance_nu_are_neighbours():
    # Integer coordinates: the distances are exact in floating point.
    grid = np.array([[i, j] for i in range(6) for j in range(5)], dtype=float)
    graph = disk_graph(grid, 1.0)
    # 4-neighbour grid: 6*4 horizontal-ish + 5*5 vertical-ish links, diagonals (sqrt 2) excluded
    assert graph.n_edges == 5 * 5 + 6 * 4
    assert np.array_equal(graph.adjacency.toarray(), brute_adjacency(grid, 1.0))
    pythagoras = np.array([[0.0, 0.0], [3.0, 4.0], [-3.0, -4.0]])
    assert disk_graph(pythagoras, 5.0).n_edges == 2  # 0-1 and 0-2 at exactly 5; 1-2 is 10 apart
    assert disk_graph(pythagoras, 10.0).n_edges == 3
    assert disk_graph(pythagoras, 4.999999).n_edges == 0


def test_rtol_restores_lattice_links_lost_to_rounding():
    spacing = 0.1
    lattice = np.array([[i * spacing, j * spacing] for i in range(10) for j in range(10)])
    exact = disk_graph(lattice, spacing)
    # floating point: some unit links compute as 0.10000000000000003 > 0.1 (same as brute force)
    assert exact.n_edges == int(brute_adjacency(lattice, spacing).sum()) // 2 < 180
    slack = disk_graph(lattice, spacing, rtol=1e-9)
    assert slack.n_edges == 180 and slack.radius == spacing
    assert np.array_equal(slack.adjacency.toarray(), brute_adjacency(lattice, spacing * (1 + 1e-9)))
    with pytest.raises(InputError, match="rtol"):
        disk_graph(lattice, spacing, rtol=-1e-3)


def test_matrices_match_networkx_and_dense_definitions_with_unequal_degrees():
    points = random_points(7, 60)
    graph = disk_graph(points, 2.2)
    assert len(set(graph.degrees)) > 3  # unequal degrees, including isolated or leaf agents
    g = to_networkx(graph)
    nodes = list(range(graph.n_agents))
    adj = nx.to_numpy_array(g, nodelist=nodes)
    assert np.array_equal(graph.adjacency.toarray(), adj)
    lap = nx.laplacian_matrix(g, nodelist=nodes).toarray()
    assert np.allclose(graph.laplacian.toarray(), lap, atol=0, rtol=0)
    norm = nx.normalized_laplacian_matrix(g, nodelist=nodes).toarray()
    assert np.allclose(graph.normalized_laplacian.toarray(), norm, atol=1e-14)
    d = adj.sum(axis=1)
    inv = np.divide(1.0, d, out=np.zeros_like(d), where=d > 0)
    assert np.allclose(graph.random_walk_laplacian.toarray(), np.diag(inv) @ lap, atol=1e-14)


@pytest.mark.parametrize("seed,radius", [(0, 0.9), (4, 1.3), (5, 2.5), (6, 6.0)])
def test_components_match_networkx(seed, radius):
    graph = disk_graph(random_points(seed, 70), radius)
    g = to_networkx(graph)
    assert graph.n_components == nx.number_connected_components(g)
    assert graph.is_connected == nx.is_connected(g)
    labels = graph.component_labels
    got = sorted(sorted(np.flatnonzero(labels == k).tolist()) for k in np.unique(labels))
    want = sorted(sorted(c) for c in nx.connected_components(g))
    assert got == want


def metropolis_dense(adj):
    """Eq. (weight matrix) written out entry by entry."""
    m = adj.shape[0]
    d = adj.sum(axis=1)
    w = np.zeros((m, m))
    for i in range(m):
        for j in range(m):
            if i != j and adj[i, j]:
                w[i, j] = 1.0 / (1.0 + max(d[i], d[j]))
        w[i, i] = 1.0 - sum(1.0 / (1.0 + max(d[i], d[k])) for k in np.flatnonzero(adj[i]))
    return w


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    m=st.integers(1, 40),
    radius=st.floats(0.3, 6.0),
)
def test_metropolis_weights_are_symmetric_nonnegative_doubly_stochastic(seed, m, radius):
    graph = disk_graph(random_points(seed, m), radius)
    w = graph.metropolis_weights.toarray()
    assert np.array_equal(w, w.T)
    assert w.min() >= 0.0
    assert np.allclose(w.sum(axis=1), 1.0, atol=1e-14)
    assert np.allclose(w.sum(axis=0), 1.0, atol=1e-14)
    assert np.allclose(w, metropolis_dense(graph.adjacency.toarray()), atol=1e-15)
    assert np.allclose(graph.metropolis_laplacian.toarray(), np.eye(m) - w, atol=0)


def test_graph_from_edges_merges_duplicates_and_rejects_bad_edges():
    graph = graph_from_edges(4, [(0, 1), (1, 0), (0, 1), (2, 3)])
    assert graph.n_edges == 2 and graph.radius is None
    assert not graph.is_connected and graph.n_components == 2
    with pytest.raises(InputError, match="self-loop"):
        graph_from_edges(3, [(1, 1)])
    with pytest.raises(InputError, match="out of range"):
        graph_from_edges(3, [(0, 3)])


def test_single_agent_and_three_dimensional_positions():
    single = disk_graph(np.array([[1.0, 2.0]]), 1.0)
    assert single.n_agents == 1 and single.n_edges == 0 and single.is_connected
    cube = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
    assert np.array_equal(disk_graph(cube, 1.0).adjacency.toarray(), brute_adjacency(cube, 1.0))


@pytest.mark.parametrize(
    "positions,radius,match",
    [
        (np.array([[0.0, np.nan], [1.0, 1.0]]), 1.0, "NaN"),
        (np.array([[0.0, np.inf]]), 1.0, "NaN or infinite"),
        (np.zeros((0, 2)), 1.0, "at least one agent"),
        (np.zeros(4), 1.0, "shape"),
        (np.zeros((3, 2)), 0.0, "radius"),
        (np.zeros((3, 2)), -1.0, "radius"),
        (np.zeros((3, 2)), float("nan"), "radius"),
    ],
)
def test_bad_input_raises_input_error(positions, radius, match):
    with pytest.raises(InputError, match=match):
        disk_graph(positions, radius)
