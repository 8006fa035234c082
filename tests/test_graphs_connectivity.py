"""Connectivity measures (issue 10, item 4) and the multi-radius operating costs, against networkx.

Every reference here is computed independently of hsiopt: networkx graphs from brute-force pair
distances, dense numpy eigenvalues, F = null_space(1^T) for det G, networkx's effective graph
resistance for the Kirchhoff index.
"""

import math

import networkx as nx
import numpy as np
import pytest
from scipy.linalg import null_space

import hsiopt.graphs.operating as operating
from hsiopt.config import defaults
from hsiopt.errors import InputError
from hsiopt.graphs.costs import connectivity_measure, kirchhoff_index
from hsiopt.graphs.disk import graph_from_edges

KAPPAS = (1e6, 0.05, 2e4)

# The counterexample to the paper's "lambda_2^N increases iff det G increases" (7 nodes, found by
# a search over networkx's atlas of all connected 7-node graphs).
LARGER_LAMBDA2 = [(0, 5), (1, 2), (2, 3), (2, 5), (3, 6), (4, 5), (5, 6)]
LARGER_DET = [(0, 1), (0, 4), (0, 5), (0, 6), (1, 2), (1, 3), (1, 4), (2, 3), (3, 4)]


def dense_lambda2_logdet(edges, m):
    g = nx.Graph(edges)
    g.add_nodes_from(range(m))
    normalized = nx.normalized_laplacian_matrix(g, nodelist=range(m)).toarray()
    basis = null_space(np.ones((1, m)))
    sign, logdet = np.linalg.slogdet(basis.T @ normalized @ basis)
    assert sign > 0
    return float(np.sort(np.linalg.eigvalsh(normalized))[1]), float(logdet)


def test_counterexample_lambda2_up_while_det_G_down():
    l2_a, det_a = dense_lambda2_logdet(LARGER_LAMBDA2, 7)
    l2_b, det_b = dense_lambda2_logdet(LARGER_DET, 7)
    assert l2_a == pytest.approx(0.4226, abs=1e-4) and l2_b == pytest.approx(0.3676, abs=1e-4)
    assert det_a == pytest.approx(0.0845, abs=1e-4) and det_b == pytest.approx(0.2092, abs=1e-4)
    assert l2_a > l2_b and det_a < det_b  # the claimed "iff" fails
    # hsiopt's measures rank the two graphs the same way as the dense definitions
    a, b = graph_from_edges(7, LARGER_LAMBDA2), graph_from_edges(7, LARGER_DET)
    assert connectivity_measure(a, "logdet") == pytest.approx(det_a, abs=1e-12)
    assert connectivity_measure(b, "logdet") == pytest.approx(det_b, abs=1e-12)
    assert connectivity_measure(a, "lambda2") == pytest.approx(6 * math.log(l2_a), abs=1e-10)
    assert connectivity_measure(a, "lambda2") > connectivity_measure(b, "lambda2")
    assert connectivity_measure(a, "logdet") < connectivity_measure(b, "logdet")


@pytest.mark.parametrize("edges,m", [
    (LARGER_LAMBDA2, 7), (LARGER_DET, 7), ([(i, i + 1) for i in range(9)], 10),
    (list(nx.petersen_graph().edges()), 10), (list(nx.complete_graph(6).edges()), 6),
])
def test_kirchhoff_index_equals_networkx_effective_graph_resistance(edges, m):
    g = nx.Graph(edges)
    expected = nx.effective_graph_resistance(g)
    lap = nx.laplacian_matrix(g, nodelist=range(m)).toarray().astype(float)
    spectral = m * np.sum(1.0 / np.sort(np.linalg.eigvalsh(lap))[1:])
    value = kirchhoff_index(graph_from_edges(m, edges))
    assert value == pytest.approx(expected, rel=1e-10)
    assert value == pytest.approx(spectral, rel=1e-10)


def test_kirchhoff_closed_forms_and_conventions():
    path = graph_from_edges(6, [(i, i + 1) for i in range(5)])
    assert kirchhoff_index(path) == pytest.approx((6 ** 3 - 6) / 6, rel=1e-12)
    assert kirchhoff_index(graph_from_edges(5, [(0, 1), (2, 3)])) == math.inf
    assert connectivity_measure(graph_from_edges(5, [(0, 1), (2, 3)]), "kirchhoff") == -math.inf
    with pytest.raises(InputError, match="connectivity measure"):
        connectivity_measure(path, "trace")


def reference_costs(points, radii, measure):
    """J_CON + J_COM from a brute-force networkx graph and dense linear algebra."""
    m = len(points)
    dist = np.sqrt(((points[:, None, :] - points[None, :, :]) ** 2).sum(-1))
    out = []
    for nu in radii:
        g = nx.Graph()
        g.add_nodes_from(range(m))
        g.add_edges_from((i, j) for i in range(m) for j in range(i + 1, m) if dist[i, j] <= nu)
        if not nx.is_connected(g):
            out.append(math.inf)
            continue
        normalized = nx.normalized_laplacian_matrix(g, nodelist=range(m)).toarray()
        if measure == "logdet":
            basis = null_space(np.ones((1, m)))
            phi = np.linalg.slogdet(basis.T @ normalized @ basis)[1]
        elif measure == "lambda2":
            phi = (m - 1) * math.log(np.sort(np.linalg.eigvalsh(normalized))[1])
        else:
            phi = (m - 1) * math.log(m * (m - 1) / nx.effective_graph_resistance(g))
        j_con = -KAPPAS[0] * (phi + (m - 1) * math.log(KAPPAS[1]))
        j_com = KAPPAS[2] * math.log(nu ** 2 * 2 * g.number_of_edges())
        out.append(j_con + j_com)
    return np.array(out)


@pytest.mark.parametrize("measure", ["logdet", "lambda2", "kirchhoff"])
@pytest.mark.parametrize("path", ["auto", "dense", "sparse"])
def test_operating_costs_every_path_equals_networkx(monkeypatch, measure, path):
    """Sparse LU, dense LAPACK Cholesky and the complete-graph closed forms give the same costs."""
    if path == "dense":
        monkeypatch.setattr(operating, "DENSE_FRACTION", 0.0)
        monkeypatch.setattr(operating, "ENVELOPE_FRACTION", 0.0)
    elif path == "sparse":
        monkeypatch.setattr(operating, "DENSE_FRACTION", 2.0)
        monkeypatch.setattr(operating, "ENVELOPE_FRACTION", 2.0)
    rng = np.random.default_rng(3)
    points = rng.uniform(0, 10, size=(45, 2))
    radii = np.array([1.0, 2.2, 3.5, 6.0, 20.0])  # disconnected, sparse, denser, dense, complete
    got = operating.operating_costs(points, radii, KAPPAS, measure=measure)
    want = reference_costs(points, radii, measure)
    assert np.array_equal(np.isinf(got), np.isinf(want))
    assert np.isinf(got[0]) and np.all(np.isfinite(got[2:]))
    finite = np.isfinite(want)
    assert np.allclose(got[finite], want[finite], rtol=1e-11, atol=1e-4)


def test_operating_costs_unsorted_radii_and_small_inputs():
    rng = np.random.default_rng(5)
    points = rng.uniform(0, 5, size=(12, 2))
    radii = np.array([30.0, 2.0, 4.0])
    got = operating.operating_costs(points, radii, KAPPAS)
    assert np.allclose(got[np.argsort(radii)], operating.operating_costs(points, np.sort(radii)))
    assert np.array_equal(operating.operating_costs(points[:1], [1.0, 2.0]), [0.0, 0.0])
    with pytest.raises(InputError):
        operating.operating_costs(points, [0.0])
    with pytest.raises(InputError):
        operating.operating_costs(np.full((3, 2), np.nan), [1.0])


def test_spectral_measures_refuse_large_non_complete_graphs(monkeypatch):
    monkeypatch.setitem(defaults, "limits.max_spectral_agents", 10)
    points = np.column_stack([np.arange(20.0), np.zeros(20)])
    with pytest.raises(InputError, match="at most 10 agents"):
        operating.operating_costs(points, [1.5], KAPPAS, measure="kirchhoff")
    # complete graphs need no dense algebra: closed forms
    complete = operating.operating_costs(points, [100.0], KAPPAS, measure="kirchhoff")
    assert complete[0] == pytest.approx(
        -KAPPAS[0] * 19 * (math.log(20) + math.log(KAPPAS[1]))
        + KAPPAS[2] * math.log(100.0 ** 2 * 20 * 19), rel=1e-12)


def test_dense_path_connectivity_by_search():
    """Dense graphs whose minimum degree is below (M - 1) / 2: two far clusters (disconnected) and
    the same clusters joined by a bridge of points (connected), against networkx."""
    rng = np.random.default_rng(11)
    a = rng.uniform(0, 1, size=(20, 2))
    b = rng.uniform(0, 1, size=(20, 2)) + [6.0, 0.0]
    bridge = np.column_stack([np.linspace(1.2, 5.8, 12), np.full(12, 0.5)])
    for points, connected in ((np.vstack([a, b]), False), (np.vstack([a, bridge, b]), True)):
        got = operating.operating_costs(points, [1.5], KAPPAS)
        want = reference_costs(points, [1.5], "logdet")
        assert np.isfinite(got[0]) == connected == np.isfinite(want[0])
        if connected:
            assert got[0] == pytest.approx(want[0], rel=1e-11)
