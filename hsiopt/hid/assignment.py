"""Slot assignment between consecutive formations: which agent takes which slot (hsiopt's choice).

The paper does not say how agents are matched to the slots of the next intermediate formation.
:func:`assign_slots` minimises the squared (default) or Euclidean travel, exactly over all
assignments (dense, up to :data:`DENSE_ASSIGNMENT_AGENTS` agents) or exactly over a sparse
candidate graph (:func:`assignment_candidates`) above; docs/planner.md, "Slot assignment".
"""

from __future__ import annotations

import numpy as np

from hsiopt.errors import InputError

__all__ = ["ASSIGNMENT_CANDIDATES", "DENSE_ASSIGNMENT_AGENTS", "assign_slots",
           "assignment_candidates"]

#: Largest M for which :func:`assign_slots` (``method="auto"``) solves the dense assignment.
DENSE_ASSIGNMENT_AGENTS = 500
#: Candidate slots per agent (and agents per slot) of the sparse assignment.
ASSIGNMENT_CANDIDATES = 12


def _normalised(points) -> np.ndarray:
    """Points centred at their mean and divided by their RMS distance from it."""
    points = np.asarray(points, dtype=float)
    centred = points - points.mean(axis=0)
    rms = float(np.sqrt(np.mean(np.sum(centred ** 2, axis=1))))
    return centred / rms if rms > 0 else centred


def assignment_candidates(previous, slots, candidates: int = ASSIGNMENT_CANDIDATES):
    """Candidate (agent, slot) pairs of the sparse assignment.

    Both point sets are centred and divided by their RMS radius, which removes the step's
    translation and scaling (``c + s R(theta) z`` becomes ``R(theta) z / rms(z)``). The candidates
    are the ``candidates`` nearest slots of every agent and the ``candidates`` nearest agents of
    every slot in that frame, plus the pairs of one perfect matching (both sets sorted by x, then
    y), so a full assignment always exists on the candidate graph.

    Returns
    -------
    rows, cols : ndarray of int, shape (E,)
        Agent and slot index of every candidate pair (unique, sorted by row then column).
    sorted_match : ndarray of int, shape (M,)
        The perfect matching included: agent i with slot ``sorted_match[i]``.
    """
    from scipy.spatial import cKDTree

    a, b = _normalised(previous), _normalised(slots)
    m = a.shape[0]
    k = int(min(max(candidates, 1), m))
    _, near_slots = cKDTree(b).query(a, k=k)
    _, near_agents = cKDTree(a).query(b, k=k)
    near_slots = np.asarray(near_slots).reshape(m, k)
    near_agents = np.asarray(near_agents).reshape(m, k)
    by_agent, by_slot = np.lexsort((a[:, 1], a[:, 0])), np.lexsort((b[:, 1], b[:, 0]))
    sorted_match = np.empty(m, dtype=np.int64)
    sorted_match[by_agent] = by_slot
    rows = np.concatenate([np.repeat(np.arange(m), k), near_agents.ravel(), np.arange(m)])
    cols = np.concatenate([near_slots.ravel(), np.repeat(np.arange(m), k), sorted_match])
    keys = np.unique(rows.astype(np.int64) * m + cols)
    return keys // m, keys % m, sorted_match


def assign_slots(previous, slots, metric: str = "squared", method: str = "auto",
                 candidates: int = ASSIGNMENT_CANDIDATES) -> np.ndarray:
    """Assign agents to new slots by minimum total travel.

    Parameters
    ----------
    previous : array_like, shape (M, 2)
        Agent positions now (row i = agent i).
    slots : array_like, shape (M, 2)
        Target slot positions (same frame).
    metric : {"squared", "distance"}
        Minimise the sum of squared distances (default) or of Euclidean distances (total travel).
        Both are hsiopt's choices (the paper does not say how agents take slots). ``"squared"``
        does not depend on the step's translation or scale (the optimum is that of the centred,
        normalised point sets) and keeps a formation that only moves, turns and grows in place
        (every agent keeps its slot); its straight-line paths do not collide when followed in
        sync (Turpin, Michael & Kumar, "CAPT", IJRR 2014). ``"distance"`` is dominated by the
        common translation: its optimum is nearly degenerate and sends agents across the
        formation (docs/planner.md), and the sparse method does not find it.
    method : {"auto", "dense", "sparse"}
        ``"dense"``: the exact optimum over all M! assignments
        (``scipy.optimize.linear_sum_assignment`` on the M x M cost matrix, O(M^3)).
        ``"sparse"``: the exact optimum over the assignments that use only the candidate pairs of
        :func:`assignment_candidates` (LAPMOD from ``lapx``, or
        ``scipy.sparse.csgraph.min_weight_full_bipartite_matching`` without it, on about
        ``2 candidates M`` pairs). It equals the dense optimum whenever that optimum uses
        only candidate pairs and is unique (the candidate assignments are a subset of all
        assignments that contains it); otherwise it is the best local assignment, at most as far
        from the dense optimum as ``docs/planner.md`` reports. If the solver finds no full
        matching (it always exists on the candidate graph), the dense problem is solved.
        ``"auto"`` (default): dense for ``M <=`` :data:`DENSE_ASSIGNMENT_AGENTS`, sparse above.
    candidates : int
        Candidates per agent and per slot of the sparse method.

    Returns
    -------
    ndarray of int, shape (M,)
        ``order`` such that agent i goes to ``slots[order[i]]``.
    """
    previous = np.asarray(previous, dtype=float)
    slots = np.asarray(slots, dtype=float)
    if previous.shape != slots.shape:
        raise InputError(f"cannot assign {previous.shape[0]} agents to {slots.shape[0]} slots")
    if metric not in ("distance", "squared"):
        raise InputError(f"unknown assignment metric {metric!r} (use 'distance' or 'squared')")
    if method not in ("auto", "dense", "sparse"):
        raise InputError(f"unknown assignment method {method!r} (use 'auto', 'dense' or 'sparse')")
    m = previous.shape[0]
    if method == "sparse" or (method == "auto" and m > DENSE_ASSIGNMENT_AGENTS):
        try:
            return _assign_sparse(previous, slots, metric, candidates)
        except ValueError:  # "no full matching exists": cannot happen on the candidate graph
            pass
    return _assign_dense(previous, slots, metric)


def _assign_dense(previous, slots, metric) -> np.ndarray:
    from scipy.optimize import linear_sum_assignment
    from scipy.spatial.distance import cdist

    cost = cdist(previous, slots, "euclidean" if metric == "distance" else "sqeuclidean")
    rows, cols = linear_sum_assignment(cost)
    order = np.empty(previous.shape[0], dtype=int)
    order[rows] = cols
    return order


def _assign_sparse(previous, slots, metric, candidates) -> np.ndarray:
    m = previous.shape[0]
    rows, cols, sorted_match = assignment_candidates(previous, slots, candidates)
    if metric == "squared":
        # sum ||p_i - q_s(i)||^2 = const - 2 sum <p~_i, q~_s(i)> for the centred sets p~, q~, so
        # the squared distances of the centred, RMS-normalised sets have the same optimum; in
        # world units every weight carries the step's translation and scaling, and the solver
        # crawls on weights that differ only in their last digits
        a, b = _normalised(previous), _normalised(slots)
        difference = a[rows] - b[cols]
        weight = np.einsum("ij,ij->i", difference, difference)
    else:
        # ||q_j - p_i|| - t.(q_j - p_i), t the unit vector between the two centroids: the
        # subtracted part sums to t.(sum q - sum p) for every assignment, so the optimum is the
        # same, and the weights no longer all carry the step's common translation
        difference = previous[rows] - slots[cols]
        weight = np.sqrt(np.einsum("ij,ij->i", difference, difference))
        shift = slots.mean(axis=0) - previous.mean(axis=0)
        length = float(np.hypot(*shift))
        if length > 0:
            weight = np.maximum(weight + difference @ (shift / length), 0.0)
    return _solve_on_candidates(m, rows, cols, weight, sorted_match)


def _solve_on_candidates(m, rows, cols, weight, sorted_match) -> np.ndarray:
    """Minimum-weight perfect matching on the candidate pairs: ``order[agent] = slot``.

    LAPMOD (Jonker & Volgenant's shortest augmenting path for sparse costs, package ``lapx``),
    exact on its float64 weights: 1.6-2.0 s per step at M = 10 000 against 5.3-6.5 s for
    ``scipy.sparse.csgraph.min_weight_full_bipartite_matching`` (LAPJVsp) on the same candidate
    graph, with the same assignment (``benchmarks/bench_planner.py``). scipy's solver is the
    fallback when ``lapx`` is not installed; both return the optimum, so they differ only where
    the optimum is not unique.
    """
    import scipy.sparse as sp

    try:
        from lap import lapmod
    except ImportError:
        lapmod = None
    if lapmod is not None:
        graph = sp.csr_matrix((weight, (rows, cols)), shape=(m, m))
        graph.sort_indices()
        slot_of, _ = lapmod(m, graph.data, graph.indptr.astype(np.int64),
                            graph.indices.astype(np.int64), return_cost=False)
        order = np.asarray(slot_of, dtype=int)
        if np.array_equal(np.sort(order), np.arange(m)):
            return order
    from scipy.sparse.csgraph import min_weight_full_bipartite_matching

    # explicit zeros are dropped by the solver; the smallest positive double keeps the pair
    weight = np.maximum(weight, np.finfo(float).tiny)
    # Columns renumbered so that the included perfect matching is the diagonal: scipy 1.17's
    # feasibility check (maximum_bipartite_matching) then finishes at once; on the original
    # numbering it took 65 s for M = 1500 (scipy issue 26147).
    position = np.empty(m, dtype=np.int64)
    position[sorted_match] = np.arange(m)
    graph = sp.csr_matrix((weight, (rows, position[cols])), shape=(m, m))
    agent, column = min_weight_full_bipartite_matching(graph)
    order = np.empty(m, dtype=int)
    order[agent] = sorted_match[column]
    return order
