"""Operating costs J_CON + J_COM of one formation under several communication radii.

The planner evaluates every mode (radius nu) at every step l, so for one set of positions it needs
the cost of m nested nu-disk graphs (a larger radius only adds edges). :func:`operating_costs` does
this with the work shared between the radii and the algorithm chosen per graph:

- one KD-tree, whose ``count_neighbors`` gives the number of edges of every radius at once;
- **no edges** or, for ``M >= 2``, too few to connect: ``+inf`` without building anything;
- **complete graph** (every pair within nu): closed forms, nothing built. Degrees ``M - 1``,
  ``tau = M^(M-2)`` (Cayley), hence ``log det G = (M - 1) log(M / (M - 1))``,
  ``lambda_2^N = M / (M - 1)``, ``Kf = M - 1``;
- **dense graph** (at least :data:`DENSE_FRACTION` of all pairs linked and ``M <=``
  :data:`DENSE_AGENTS`): the pairwise squared distances are computed once (shared by the dense
  radii) and the grounded Laplacian is factored by LAPACK's dense Cholesky. SuperLU on a
  near-complete Laplacian is slower than dense LAPACK and its CSR matrices take more memory than
  the dense array (M = 1500: 0.38 s vs 0.06 s per graph);
- **sparse graph**: :func:`hsiopt.graphs.disk.disk_graph` and the sparse factorization of
  :mod:`hsiopt.graphs.costs`, as before.

Every path computes the same quantities as :func:`hsiopt.graphs.costs.operating_cost` on
``disk_graph(positions, nu)`` (tested against it and against a dense networkx definition); only
a pair whose distance equals nu to the last bit may be decided differently, because the KD-tree
and the dense path round ``dx^2 + dy^2`` separately.
"""

from __future__ import annotations

import math

import numpy as np

from hsiopt.config import defaults
from hsiopt.errors import InputError, SolverError
from hsiopt.graphs.costs import (
    CONNECTIVITY_MEASURES,
    _positive,
    busy_machine_blas_limit,
    connectivity_cost_from_measure,
    connectivity_measure,
    grounded_cholesky_terms,
    machine_is_busy,
)

__all__ = ["DENSE_AGENTS", "DENSE_FRACTION", "ENVELOPE_FRACTION", "dense_log_tau", "operating_costs",
           "principal_order"]

#: A graph with at least this fraction of all M (M - 1) / 2 pairs linked is factored densely.
#: Measured with ``benchmarks/bench_planner.py`` on the paper's formations: at M = 1500 SuperLU
#: and LAPACK take the same time at 4 % density; at M = 10 000 and 3.7 % SuperLU is 1.3x faster.
DENSE_FRACTION = 0.05
#: The same for the "logdet" measure, whose dense path factors only the envelope of the
#: adjacency (:func:`dense_log_tau`): at M = 10 000 and 3.7-4.9 % of the pairs linked, 0.4-0.6 s
#: against 3.7 s for SuperLU (measured on the paper's formations).
ENVELOPE_FRACTION = 0.01
#: Largest M for the dense path (the Laplacian is an M x M float64 array: 10 000 -> 0.8 GB).
DENSE_AGENTS = 12_000
# ``hs.defaults["limits.max_spectral_agents"]`` (3000): largest M for the "lambda2" and "kirchhoff"
# measures on graphs that are not complete: both are computed densely (eigenvalues, inverse), O(M^3).


def operating_costs(positions, radii, kappa=None, measure: str = "logdet") -> np.ndarray:
    """J_CON + J_COM of the nu-disk graph on ``positions`` for every radius.

    Parameters
    ----------
    positions : array_like, shape (M, 2)
        Agent positions (world units; only pairwise distances matter).
    radii : array_like, shape (m,)
        Communication radii nu > 0, same units.
    kappa : (kappa1, kappa2, kappa3), optional
        Positive constants of J_CON and J_COM; default ``hs.defaults["costs.kappa"]`` (the
        paper's 1e6, 0.05, 2e4).
    measure : {"logdet", "lambda2", "kirchhoff"}
        Connectivity measure of J_CON (:func:`hsiopt.graphs.costs.connectivity_measure`);
        ``"logdet"`` is the paper's ``-kappa1 log det(kappa2 G)``.

    Returns
    -------
    ndarray, shape (m,)
        Costs; ``inf`` where the graph is disconnected (the mode is infeasible). For M = 1 every
        cost is 0 (see :mod:`hsiopt.graphs.costs`).

    Raises
    ------
    InputError
        Bad positions, radii or constants; an unknown measure; ``"lambda2"``/``"kirchhoff"`` on a
        non-complete graph of more than ``limits.max_spectral_agents`` agents.
    """
    from scipy.spatial import cKDTree

    from hsiopt.graphs.disk import disk_graph
    from hsiopt.io import require_finite

    points = require_finite(positions, "positions", shape=(None, 2))
    if points.shape[0] < 1:
        raise InputError("positions must contain at least one agent")
    if np.max(np.abs(points)) > defaults["limits.max_coordinate"]:
        raise InputError(f"positions exceed the supported coordinate range |x| <= "
                         f"{defaults['limits.max_coordinate']:g}")
    radii = require_finite(radii, "radii", shape=(None,))
    if radii.size < 1 or np.any(radii <= 0):
        raise InputError("radii must be a non-empty list of numbers > 0")
    try:
        kappa1, kappa2, kappa3 = (_positive(k, f"kappa{i + 1}") for i, k in enumerate(
            defaults["costs.kappa"] if kappa is None else kappa))
    except (TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"kappa must be three numbers, got {kappa!r}") from None
    if measure not in CONNECTIVITY_MEASURES:
        raise InputError(f"unknown connectivity measure {measure!r}; use one of "
                         f"{', '.join(CONNECTIVITY_MEASURES)}")
    m = points.shape[0]
    out = np.full(radii.size, np.inf)
    if m == 1:
        out[:] = 0.0
        return out
    pairs = m * (m - 1) // 2
    dense_fraction = ENVELOPE_FRACTION if measure == "logdet" else DENSE_FRACTION
    order = np.argsort(radii)
    tree = cKDTree(points)
    counts = np.empty(radii.size, dtype=np.int64)
    counts[order] = (np.asarray(tree.count_neighbors(tree, radii[order]), dtype=np.int64) - m) // 2
    squared = None  # pairwise squared distances, computed once if a dense radius needs them
    for i, nu in enumerate(radii):
        edges = int(counts[i])
        if edges < m - 1:  # a connected graph has at least M - 1 edges
            continue
        if edges == pairs:
            phi = _complete_measure(m, measure)
        elif edges >= dense_fraction * pairs and m <= DENSE_AGENTS:
            if squared is None:
                from scipy.spatial.distance import cdist

                # sorted along the principal axis: links near the diagonal (dense_log_tau)
                ordered = points[principal_order(points)]
                squared = cdist(ordered, ordered, "sqeuclidean")
            phi, edges = _dense_measure(squared, float(nu), measure)
        else:
            graph = disk_graph(points, float(nu))
            edges = graph.n_edges
            if not graph.is_connected:
                continue
            if measure != "logdet" and m > defaults["limits.max_spectral_agents"]:
                raise InputError(_spectral_limit_message(measure, m))
            phi = connectivity_measure(graph, measure)
        if phi == -math.inf:
            continue
        j_con = connectivity_cost_from_measure(phi, m, kappa1, kappa2)
        j_com = kappa3 * (2.0 * math.log(float(nu)) + math.log(2.0 * edges))
        value = j_con + j_com
        out[i] = value if math.isfinite(value) else np.inf
    return out


def _spectral_limit_message(measure: str, m: int) -> str:
    return (f"the {measure!r} connectivity measure is computed densely and supports at most "
            f"{defaults['limits.max_spectral_agents']} agents on graphs that are not complete, "
            f"got {m}; use 'logdet'")


def _complete_measure(m: int, measure: str) -> float:
    """phi of the complete graph K_M (closed forms in the module docstring)."""
    if measure == "logdet":
        return float((m - 1) * math.log(m / (m - 1)))
    if measure == "lambda2":
        return float((m - 1) * math.log(m / (m - 1)))  # lambda_2^N = M / (M - 1)
    return float((m - 1) * math.log(m))  # Kf = M - 1


def _dense_measure(squared: np.ndarray, nu: float, measure: str) -> tuple[float, int]:
    """phi and the edge count of the nu-disk graph from the full matrix of squared distances."""
    m = squared.shape[0]
    adjacency = squared <= nu * nu
    np.fill_diagonal(adjacency, False)
    degrees = np.count_nonzero(adjacency, axis=1).astype(float)
    edges = int(degrees.sum()) // 2
    if not _connected_dense(adjacency, degrees):
        return -math.inf, edges
    if measure == "lambda2":
        if m > defaults["limits.max_spectral_agents"]:
            raise InputError(_spectral_limit_message(measure, m))
        inv_sqrt = 1.0 / np.sqrt(degrees)
        normalized = adjacency * inv_sqrt[:, None]
        normalized *= -inv_sqrt[None, :]
        np.fill_diagonal(normalized, 1.0)
        from scipy.linalg import eigh

        lam2 = float(eigh(normalized, eigvals_only=True, subset_by_index=[1, 1],
                          overwrite_a=True, check_finite=False)[0])
        return float((m - 1) * math.log(lam2)), edges
    if measure == "kirchhoff" and m > defaults["limits.max_spectral_agents"]:
        raise InputError(_spectral_limit_message(measure, m))
    if measure == "kirchhoff":
        # C-ordered, then transposed: the matrix is symmetric, and its transpose is the
        # Fortran-ordered array LAPACK wants (np.asfortranarray would transpose 10^8 entries)
        reduced = np.zeros((m - 1, m - 1))
        np.subtract(reduced, adjacency[:-1, :-1], out=reduced)  # (see dense_log_tau)
        reduced = reduced.T
        reduced[np.diag_indices(m - 1)] = degrees[:-1]
        del adjacency
        _, kf = grounded_cholesky_terms(reduced, kirchhoff=True)
        return float((m - 1) * math.log(m * (m - 1) / kf)), edges
    log_tau, _ = dense_log_tau(adjacency, degrees)
    del adjacency
    logdet = log_tau + 2.0 * math.log(float(np.sum(np.sqrt(degrees)))) - math.log(m) \
        - float(np.sum(np.log(degrees)))
    return float(logdet), edges


def _connected_dense(adjacency: np.ndarray, degrees: np.ndarray) -> bool:
    """Connectivity of a dense graph from its boolean adjacency matrix.

    A minimum degree of at least (M - 1) / 2 suffices (any two non-adjacent vertices then share a
    neighbour). Otherwise a breadth-first search on the dense rows: every row is read once, so it
    costs one pass over the M x M booleans, where scipy's connected_components would first build
    a CSR copy of up to 10^8 entries (6 s at M = 10 000).
    """
    m = adjacency.shape[0]
    if degrees.min() <= 0:
        return False
    if 2 * degrees.min() >= m - 1:
        return True
    reached = np.zeros(m, dtype=bool)
    reached[0] = True
    frontier = np.array([0])
    while frontier.size:
        fresh = np.any(adjacency[frontier], axis=0) & ~reached
        reached |= fresh
        frontier = np.flatnonzero(fresh)
    return bool(reached.all())


# --------------------------------------------------------------------------- log tau of dense graphs
#: Columns per block of :func:`_envelope_cholesky_logdet` (one LAPACK ``dpotrf`` and one
#: triangular solve per block, the trailing update in tiles of this width).
ENVELOPE_BLOCK = 256
#: Time per operation of the envelope factorization (one BLAS thread) relative to LAPACK's dense
#: Cholesky on one thread: 1.8-2.1 at M = 10 000 on the paper's formations (4-50 % of the pairs
#: linked). ``dense_log_tau`` takes the envelope when its operations times this, times the BLAS
#: threads the dense Cholesky would use, are fewer (2 threads made the dense one 1.9x faster, the
#: envelope 1.2-2x slower, at a load average of 1 on 2 cores).
ENVELOPE_COST = 2.0
#: log tau methods of :func:`dense_log_tau`.
LOG_TAU_METHODS = ("auto", "dense", "envelope", "complement")


def principal_order(points: np.ndarray) -> np.ndarray:
    """Indices sorting ``points`` along their principal axis (largest spread).

    In this order a nu-disk graph's adjacency matrix has its links near the diagonal: agent i
    links only to agents whose projections are within nu of its own, which is what
    :func:`dense_log_tau`'s envelope factorization exploits.
    """
    centred = points - points.mean(axis=0)
    _, vectors = np.linalg.eigh(centred.T @ centred)
    return np.argsort(centred @ vectors[:, -1], kind="stable")


def dense_log_tau(adjacency: np.ndarray, degrees: np.ndarray,
                  method: str = "auto") -> tuple[float, str]:
    """log of the number of spanning trees tau of a connected graph given densely.

    Two exact factorizations, chosen by their operation counts (``"auto"``):

    - ``"envelope"``: Cholesky of the grounded Laplacian ``L_r`` (L without its last row and
      column; ``det L_r = tau``, Kirchhoff) that skips the zero blocks left of each row's first
      link (:func:`_envelope_cholesky_logdet`). A Cholesky factor has no fill left of a row's
      first non-zero, so this is the same factorization as LAPACK's dense one, with
      ``sum_j r_j^2`` instead of ``M^3 / 3`` operations (``r_j``: rows below j that reach
      column j). With the agents in :func:`principal_order` a disk graph of radius nu links
      agents at most nu apart along the axis, so ``r_j`` is the number of agents in a strip of
      width nu: at M = 10 000 and 4-20 % of the pairs linked, 3-17 % of the dense count;
    - ``"complement"``: for a near-complete graph. With ``J = 1 1^T`` and ``A_c = J - I - A``
      the complement's adjacency, ``L + J = diag(d + 1) + A_c``; its eigenvalues are ``M`` (on
      the vector 1) and L's non-zero eigenvalues, whose product is ``M tau`` (matrix-tree
      theorem), so ``det(L + J) = M^2 tau``. An agent linked to all others (``d_i = M - 1``)
      has row ``M e_i``: with ``U`` the agents that miss a link,
      ``log tau = (M - |U| - 2) log M + log det (diag(d + 1) + A_c)[U, U]``, one dense
      Cholesky of size ``|U|`` (``|U|^3 / 3`` operations);
    - ``"dense"``: LAPACK's Cholesky of ``L_r`` (``M^3 / 3``), the reference.

    Parameters
    ----------
    adjacency : ndarray of bool, shape (M, M)
        Symmetric, ``False`` on the diagonal; the graph must be connected. Not modified.
    degrees : ndarray, shape (M,)
        Row sums of ``adjacency``.
    method : {"auto", "dense", "envelope", "complement"}

    Returns
    -------
    log_tau : float
    method : str
        The factorization used.

    Raises
    ------
    SolverError
        A matrix that should be positive definite is not (the graph is disconnected).
    """
    if method not in LOG_TAU_METHODS:
        raise InputError(f"unknown log tau method {method!r}; use one of "
                         f"{', '.join(LOG_TAU_METHODS)}")
    m = adjacency.shape[0]
    n = m - 1
    missing = np.flatnonzero(degrees < m - 1)
    # first[i]: column of row i's first link left of the diagonal (i itself if none)
    first = np.minimum(np.argmax(adjacency[:n, :n], axis=1), np.arange(n))
    last_row = _last_rows(first)
    if method == "auto":
        work = {"dense": n ** 3 / 3.0, "complement": missing.size ** 3 / 3.0,
                "envelope": ENVELOPE_COST * _dense_blas_threads()
                * float(np.sum((last_row - np.arange(n)) ** 2.0))}
        method = min(work, key=work.get)
    if method == "complement":
        return _complement_log_tau(adjacency, degrees, missing), method
    # L_r = D - A without the last row and column. np.subtract(0, A) into float64 is 10x faster
    # than np.negative(A, dtype=float) or A.astype(float) on this strided boolean view, and
    # np.empty 10x faster than np.zeros at this size (hugepages; calloc's zero pages fault one by
    # one): measured at M = 10 000. The envelope path writes only the rows' parts it reads.
    reduced = np.empty((n, n))
    if method == "dense":
        np.subtract(0.0, adjacency[:n, :n], out=reduced)
    else:
        starts = np.arange(0, n, ENVELOPE_BLOCK)
        block_end = np.maximum.accumulate(np.maximum(
            np.maximum.reduceat(last_row + 1, starts), np.minimum(starts + ENVELOPE_BLOCK, n)))
        for r0 in starts:
            r1 = min(r0 + ENVELOPE_BLOCK, n)
            # the factorization reads row r0.. from the first block whose rows reach past r0
            left = int(starts[np.searchsorted(block_end, r0, side="right")])
            np.subtract(0.0, adjacency[r0:r1, left:r1], out=reduced[r0:r1, left:r1])
    reduced[np.diag_indices(n)] = degrees[:n]
    if method == "dense":  # symmetric: its transpose is the Fortran-ordered array LAPACK takes
        return grounded_cholesky_terms(reduced.T)[0], method
    return _envelope_cholesky_logdet(reduced, first), method


def _last_rows(first: np.ndarray) -> np.ndarray:
    """last_row[j]: the largest row i with ``first[i] <= j`` (rows below it are zero in column j)."""
    n = first.size
    latest = np.full(n, -1, dtype=np.int64)
    np.maximum.at(latest, first, np.arange(n))
    return np.maximum(np.maximum.accumulate(latest), np.arange(n))


def _complement_log_tau(adjacency, degrees, missing) -> float:
    from scipy.linalg import lapack

    m = adjacency.shape[0]
    if missing.size == 0:
        return float((m - 2) * math.log(m))  # complete graph: Cayley
    block = np.ones((missing.size, missing.size))
    np.subtract(block, adjacency[np.ix_(missing, missing)], out=block)  # A_c = 1 - A off diagonal
    block[np.diag_indices(missing.size)] = degrees[missing] + 1.0
    with busy_machine_blas_limit():  # symmetric: the transpose is the Fortran array LAPACK takes
        factor, info = lapack.dpotrf(block.T, lower=1, overwrite_a=1, clean=0)
    if info != 0:
        raise SolverError("L + 11^T is not positive definite (graph disconnected?)")
    return float((m - missing.size - 2) * math.log(m) + 2.0 * np.sum(np.log(np.diagonal(factor))))


def _envelope_cholesky_logdet(a: np.ndarray, first: np.ndarray,
                              block: int | None = None) -> float:
    """log det of a symmetric positive definite matrix whose row i is zero left of ``first[i]``.

    Right-looking blocked Cholesky (LAPACK ``dpotrf`` on the diagonal blocks, a triangular solve
    for the panel below, the trailing update as matrix products in tiles) restricted to the rows
    that reach each block's columns: a row zero left of ``first[i]`` stays zero there through the
    factorization (every update of row i is a multiple of its own panel entries), so the skipped
    blocks are exactly those LAPACK would fill with zeros.

    Parameters
    ----------
    a : ndarray, shape (n, n), float64, C-ordered
        The matrix (both triangles); overwritten.
    first : ndarray of int, shape (n,)
        ``first[i] <= i`` and ``a[i, :first[i]] == 0``.
    block : int, optional
        Block size; default :data:`ENVELOPE_BLOCK`.
    """
    from scipy.linalg import lapack, solve_triangular

    n = a.shape[0]
    block = ENVELOPE_BLOCK if block is None else int(block)
    reach = _last_rows(first) + 1  # rows [j, reach[j]) can be non-zero in column j
    logdet = 0.0
    with _single_blas_thread():
        for j0 in range(0, n, block):
            j1 = min(j0 + block, n)
            factor, info = lapack.dpotrf(a[j0:j1, j0:j1], lower=1, clean=1)
            if info != 0:
                raise SolverError("grounded Laplacian is not positive definite "
                                  "(graph disconnected?)")
            logdet += 2.0 * float(np.sum(np.log(np.diagonal(factor))))
            end = int(reach[j0:j1].max())
            if end <= j1:
                continue
            # panel P = A[j1:end, j0:j1] L^-T, then A[j1:end, j1:end] -= P P^T (lower tiles)
            panel = solve_triangular(factor, a[j1:end, j0:j1].T, lower=True,
                                     check_finite=False).T
            for k0 in range(j1, end, block):
                k1 = min(k0 + block, end)
                a[k0:end, k0:k1] -= panel[k0 - j1:] @ panel[k0 - j1:k1 - j1].T
    return logdet


def _dense_blas_threads() -> int:
    """BLAS threads of a dense LAPACK call here: 1 on a busy machine (busy_machine_blas_limit),
    else OpenBLAS's default, ``OPENBLAS_NUM_THREADS`` or ``OMP_NUM_THREADS`` or the usable CPUs
    (read from the environment: asking threadpoolctl costs 0.3 s per process)."""
    import os

    if machine_is_busy():
        return 1
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
        value = os.environ.get(name, "")
        if value.isdigit() and int(value) > 0:
            return int(value)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _single_blas_thread():
    """One BLAS thread: the envelope's many small products gain nothing from two threads on two
    cores, and spinning threads made them 2-4x slower at a load average of 2 (measured)."""
    import contextlib

    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")
