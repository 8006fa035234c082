"""The planner's operating costs on a communication graph: J_CON and J_COM (paper Section "Planner").

Connectivity cost, eq. (Connectivity cost)::

    J_CON = -kappa1 * log det(kappa2 * G),     G = F^T L^N F,

with ``F`` (M x (M-1)) an orthonormal basis of the complement of the all-ones vector
(``F^T 1 = 0``, ``F^T F = I``) and ``L^N = D^{-1/2} L D^{-1/2}``. Since G is (M-1) x (M-1),
``log det(kappa2 G) = log det G + (M - 1) log kappa2``.

``det G`` does not depend on the choice of F, and it is **not** the product of the non-zero
eigenvalues of ``L^N`` unless all degrees are equal: the kernel of ``L^N`` is spanned by
``D^{1/2} 1``, not by ``1``, so ``F`` does not span the non-zero eigenspace of ``L^N``. The
exact identity (derived in ``docs/graphs.md``, section "The spanning-tree identity"; checked in the
tests to 1e-9) is::

    log det G = log tau + 2 log(sum_i sqrt(d_i)) - log M - sum_i log d_i,

where ``tau`` is the number of spanning trees (Kirchhoff: the determinant of L with one row and
column removed). :func:`logdet_G` evaluates it with one sparse LU factorization of the grounded
Laplacian (sum of log pivots), never forming a dense M x M matrix: M = 100 000 in about a second
and a half. :func:`logdet_G_dense` builds G literally and is the reference for tests.

Communication cost::

    J_COM = kappa3 * log(nu^2 * 1^T A 1) = kappa3 * log(2 nu^2 |E|).

Conventions (never NaN)
-----------------------
- Disconnected graph (M >= 2): ``det G = 0``, ``logdet_G = -inf``, ``J_CON = +inf``, and
  :func:`operating_cost` is ``+inf`` (a plan must treat the mode as infeasible), even though
  J_COM of a graph without edges is ``-inf``.
- Single agent (M = 1): G is the empty 0 x 0 matrix, ``det G = 1``, ``logdet_G = 0``,
  ``J_CON = 0``. There are no links, so ``J_COM = kappa3 * log 0 = -inf``; :func:`operating_cost`
  returns ``0.0`` by convention (a lone agent neither needs connectivity nor pays for links, and
  the value is the same for every radius, so no planner decision depends on it).
- Graph without edges: :func:`communication_cost` returns ``-inf`` (the exact limit).
"""

from __future__ import annotations

import math

import numpy as np

from hsiopt.config import defaults
from hsiopt.errors import InputError, SolverError
from hsiopt.graphs.spectral import DEFAULT_ORDERING, GroundedFactorization

__all__ = [
    "CONNECTIVITY_MEASURES",
    "communication_cost",
    "connectivity_cost",
    "connectivity_measure",
    "kirchhoff_index",
    "log_spanning_tree_count",
    "logdet_G",
    "logdet_G_dense",
    "operating_cost",
]

# kappa defaults to ``hs.defaults["costs.kappa"]``: the paper's constants (Section "Simulation
# results") kappa1 = 1e6, kappa2 = 0.05, kappa3 = 2e4.

#: Connectivity measures J_CON can be built on. ``"logdet"`` is the paper's ``log det G``; the
#: other two are hsiopt's options (the paper motivates det G as a stand-in for lambda_2^N, and the
#: stand-in is not monotone in it, see :func:`connectivity_measure`).
CONNECTIVITY_MEASURES = ("logdet", "lambda2", "kirchhoff")


def _positive(value, name: str) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be finite and > 0, got {value!r}")
    return value


def log_spanning_tree_count(graph, ordering: str = DEFAULT_ORDERING) -> float:
    """Natural log of the number of spanning trees tau (Kirchhoff's matrix-tree theorem).

    ``tau = det(L_reduced)``, L with one row and column removed, evaluated as the sum of the log
    pivots of a sparse LU factorization (SuperLU, symmetric mode, fill-reducing ``ordering``).

    Parameters
    ----------
    graph : DiskGraph
    ordering : str
        One of :data:`hsiopt.graphs.spectral.ORDERINGS`.

    Returns
    -------
    float
        ``log tau``; ``-inf`` for a disconnected graph; ``0.0`` for a single agent (tau = 1).
    """
    m = graph.n_agents
    if m == 1:
        return 0.0
    if not graph.is_connected:
        return -math.inf
    return GroundedFactorization.factor(graph.laplacian, ordering=ordering).logdet()


def logdet_G(graph, ordering: str = DEFAULT_ORDERING) -> float:
    """log det G for G = F^T L^N F, through the spanning-tree identity (sparse, no dense matrix).

    ``log det G = log tau + 2 log sum_i sqrt(d_i) - log M - sum_i log d_i``. Note that det G is
    *not* the product of the non-zero eigenvalues of L^N unless all degrees are equal (module
    docstring).

    Parameters
    ----------
    graph : DiskGraph
    ordering : str
        Fill-reducing ordering of the factorization, one of
        :data:`hsiopt.graphs.spectral.ORDERINGS`.

    Returns
    -------
    float
        ``log det G``; ``-inf`` if the graph is disconnected; ``0.0`` for M = 1 (empty G).
    """
    m = graph.n_agents
    if m == 1:
        return 0.0
    log_tau = log_spanning_tree_count(graph, ordering=ordering)
    if log_tau == -math.inf:
        return -math.inf
    d = graph.degrees
    return float(log_tau + 2.0 * np.log(np.sum(np.sqrt(d))) - np.log(m) - np.sum(np.log(d)))


def logdet_G_dense(graph) -> float:
    """Dense reference for :func:`logdet_G`: builds F and G = F^T L^N F literally.

    ``F = scipy.linalg.null_space(1^T)`` (orthonormal, M x (M-1)); ``log det G`` by
    :func:`numpy.linalg.slogdet`. O(M^3): for tests and small graphs only.

    Returns
    -------
    float
        ``-inf`` if the graph is disconnected (decided combinatorially, since the computed
        determinant is then round-off) or if the determinant is not positive; ``0.0`` for M = 1.
    """
    from scipy.linalg import null_space

    m = graph.n_agents
    if not graph.is_connected:
        return -math.inf
    if m == 1:
        return 0.0
    basis = null_space(np.ones((1, m)))
    gram = basis.T @ graph.normalized_laplacian.toarray() @ basis
    sign, logdet = np.linalg.slogdet(gram)
    return float(logdet) if sign > 0 else -math.inf


def machine_is_busy() -> bool:
    """Whether the 1-minute load average is at least the number of CPUs (False if unknown)."""
    import os

    try:
        return os.getloadavg()[0] >= (os.cpu_count() or 1)
    except OSError:
        return False


def busy_machine_blas_limit():
    """Single-threaded BLAS while the machine is already busy (load average >= number of CPUs).

    Multi-threaded OpenBLAS threads spin for a free core when other processes hold them: one dense
    1500 x 1500 Cholesky took 1.0-7.2 s with the default threads at a load average of 12 on 2
    cores, and 0.16-0.36 s single-threaded. On an idle machine the library default is kept (2
    threads: about 1.7x faster for M = 10 000). Uses threadpoolctl when it is installed (it comes
    with hmmlearn's scikit-learn); otherwise does nothing.
    """
    import contextlib

    if not machine_is_busy():
        return contextlib.nullcontext()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def grounded_cholesky_terms(reduced: np.ndarray, kirchhoff: bool = False) -> tuple[float, float]:
    """log det and (optionally) Kirchhoff terms of a dense grounded Laplacian, by LAPACK Cholesky.

    Parameters
    ----------
    reduced : ndarray, shape (M - 1, M - 1), float64
        The Laplacian L of a connected graph with one row and column removed (symmetric positive
        definite). It is overwritten (pass a copy you do not need; Fortran order avoids a copy).
    kirchhoff : bool
        Also invert it (LAPACK ``dpotri``) and return ``M tr(L_r^{-1}) - 1^T L_r^{-1} 1``, the
        Kirchhoff index (see :func:`kirchhoff_index`).

    Returns
    -------
    log_tau : float
        ``log det L_r = log tau`` (number of spanning trees): twice the sum of the log of the
        Cholesky factor's diagonal.
    kf : float
        Kirchhoff index, or NaN when ``kirchhoff`` is False.

    Raises
    ------
    SolverError
        The matrix is not positive definite (the graph is disconnected).
    """
    from scipy.linalg import lapack

    with busy_machine_blas_limit():
        factor, info = lapack.dpotrf(reduced, lower=1, overwrite_a=1, clean=0)
        if info != 0:
            raise SolverError("grounded Laplacian is not positive definite (graph disconnected?)")
        diag = np.diagonal(factor)
        log_tau = float(2.0 * np.sum(np.log(diag)))
        if not kirchhoff:
            return log_tau, math.nan
        inverse, info = lapack.dpotri(factor, lower=1, overwrite_c=1)
    if info != 0:
        raise SolverError("grounded Laplacian could not be inverted")
    m = inverse.shape[0] + 1
    lower = np.tril(inverse)
    total = 2.0 * float(lower.sum()) - float(np.trace(inverse))  # 1^T X 1 of the symmetric X
    return log_tau, float(m * np.trace(inverse) - total)


def kirchhoff_index(graph) -> float:
    """Kirchhoff index (effective graph resistance) ``Kf = sum_{i<j} R_ij = M sum_k 1/lambda_k(L)``.

    ``R_ij`` is the effective resistance between i and j with unit resistors on the edges, and the
    sum runs over the non-zero eigenvalues of the Laplacian L. Smaller is better connected
    (complete graph: ``Kf = M - 1``; path: ``(M^3 - M) / 6``). Computed exactly from one dense
    Cholesky factorization of the grounded Laplacian ``L_r`` (L without its last row and column)
    and its inverse X: since ``L^+ = P X P`` with ``P = I - 11^T / M`` (X padded with zeros),
    ``Kf = M tr(L^+) = M tr(X) - 1^T X 1``. O(M^3) time and O(M^2) memory.

    Returns
    -------
    float
        ``+inf`` for a disconnected graph; ``0.0`` for a single agent.
    """
    m = graph.n_agents
    if m == 1:
        return 0.0
    if not graph.is_connected:
        return math.inf
    reduced = np.asfortranarray(graph.laplacian[:-1, :-1].toarray())
    return grounded_cholesky_terms(reduced, kirchhoff=True)[1]


def connectivity_measure(graph, measure: str = "logdet", ordering: str = DEFAULT_ORDERING) -> float:
    """The log-connectivity ``phi`` of a graph, for ``J_CON = -kappa1 (phi + (M - 1) log kappa2)``.

    ``measure``:

    ``"logdet"`` (the paper)
        ``phi = log det G`` (:func:`logdet_G`), so J_CON is the paper's ``-kappa1 log det(kappa2 G)``.
    ``"lambda2"`` (hsiopt's option)
        ``phi = (M - 1) log lambda_2^N``: ``log det`` of ``lambda_2^N I_{M-1}``, i.e. the paper's cost
        with every eigenvalue of G replaced by the algebraic connectivity of L^N that the paper
        wants to maximise. The factor ``M - 1`` keeps the paper's kappas weighing it alike.
    ``"kirchhoff"`` (hsiopt's option)
        ``phi = (M - 1) log(M (M - 1) / Kf)``: ``M (M - 1) / Kf`` is the harmonic mean of the
        non-zero eigenvalues of L (:func:`kirchhoff_index`), so a smaller total effective
        resistance is a larger phi.

    The paper's claim that lambda_2^N increases iff det G increases is false (docs/graphs.md gives a
    7-node counterexample), which is why the two others are offered.

    Returns
    -------
    float
        ``-inf`` for a disconnected graph; ``0.0`` for a single agent.
    """
    if measure not in CONNECTIVITY_MEASURES:
        raise InputError(f"unknown connectivity measure {measure!r}; use one of "
                         f"{', '.join(CONNECTIVITY_MEASURES)}")
    m = graph.n_agents
    if m == 1:
        return 0.0
    if not graph.is_connected:
        return -math.inf
    if measure == "logdet":
        return logdet_G(graph, ordering=ordering)
    if measure == "lambda2":
        from hsiopt.graphs.spectral import lambda2_normalized

        return float((m - 1) * math.log(lambda2_normalized(graph, ordering=ordering)))
    return float((m - 1) * math.log(m * (m - 1) / kirchhoff_index(graph)))


def connectivity_cost(
    graph,
    kappa1: float | None = None,
    kappa2: float | None = None,
    ordering: str = DEFAULT_ORDERING,
    logdet: float | None = None,
    measure: str = "logdet",
) -> float:
    """Connectivity cost J_CON = -kappa1 log det(kappa2 G) = -kappa1 (log det G + (M-1) log kappa2).

    Parameters
    ----------
    graph : DiskGraph
        The mode's communication graph.
    kappa1, kappa2 : float, optional
        Positive scaling constants; default ``hs.defaults["costs.kappa"]`` (the paper's 1e6 and
        0.05).
    ordering : str
        Ordering of the sparse factorization (see :func:`logdet_G`).
    logdet : float, optional
        The log-connectivity ``phi`` if already computed (``logdet_G(graph)`` for the paper's
        measure; skips the factorization).
    measure : {"logdet", "lambda2", "kirchhoff"}
        ``log det G`` is replaced by ``phi`` of :func:`connectivity_measure`; ``"logdet"`` (default)
        is the paper's cost.

    Returns
    -------
    float
        ``+inf`` for a disconnected graph; ``0.0`` for a single agent.

    Raises
    ------
    InputError
        A constant is not finite and positive, or an unknown measure.
    """
    kappa1 = _positive(defaults["costs.kappa"][0] if kappa1 is None else kappa1, "kappa1")
    kappa2 = _positive(defaults["costs.kappa"][1] if kappa2 is None else kappa2, "kappa2")
    if logdet is None:
        value = connectivity_measure(graph, measure, ordering=ordering)
    else:
        value = float(logdet)
    if math.isnan(value):
        raise InputError("logdet must not be NaN")
    return connectivity_cost_from_measure(value, graph.n_agents, kappa1, kappa2)


def connectivity_cost_from_measure(phi: float, n_agents: int, kappa1: float, kappa2: float) -> float:
    """``-kappa1 (phi + (M - 1) log kappa2)``; ``+inf`` when ``phi = -inf`` (disconnected)."""
    if phi == -math.inf:
        return math.inf
    if n_agents == 1:
        return 0.0
    return float(-kappa1 * (phi + (n_agents - 1) * math.log(kappa2))) + 0.0  # no -0.0


def _radius(graph, radius) -> float:
    if radius is None:
        radius = graph.radius
    if radius is None:
        raise InputError(
            "communication cost needs the radius nu: build the graph with disk_graph or pass radius="
        )
    return _positive(radius, "communication radius")


def communication_cost(graph, kappa3: float | None = None, radius: float | None = None) -> float:
    """Communication cost J_COM = kappa3 log(nu^2 1^T A 1) = kappa3 log(2 nu^2 |E|).

    Parameters
    ----------
    graph : DiskGraph
        The mode's communication graph.
    kappa3 : float, optional
        Positive scaling constant; default ``hs.defaults["costs.kappa"][2]`` (the paper's 2e4).
    radius : float, optional
        Communication radius nu (units of the positions); default ``graph.radius``.

    Returns
    -------
    float
        ``-inf`` when the graph has no edges (the exact value of ``kappa3 log 0``).

    Raises
    ------
    InputError
        No radius known, or a non-positive constant or radius.
    """
    kappa3 = _positive(defaults["costs.kappa"][2] if kappa3 is None else kappa3, "kappa3")
    nu = _radius(graph, radius)
    links = 2 * graph.n_edges  # 1^T A 1
    if links == 0:
        return -math.inf
    return float(kappa3 * (2.0 * math.log(nu) + math.log(links)))


def operating_cost(
    graph,
    kappa: tuple[float, float, float] | None = None,
    radius: float | None = None,
    ordering: str = DEFAULT_ORDERING,
    measure: str = "logdet",
) -> float:
    """Operating cost of a mode, J_CON + J_COM (the graph part of the planner's stage cost).

    Parameters
    ----------
    graph : DiskGraph
        The mode's communication graph.
    kappa : (kappa1, kappa2, kappa3), optional
        Positive constants; default ``hs.defaults["costs.kappa"]`` (the paper's 1e6, 0.05, 2e4).
    radius : float, optional
        Communication radius nu; default ``graph.radius``.
    ordering : str
        Ordering of the sparse factorization.
    measure : {"logdet", "lambda2", "kirchhoff"}
        Connectivity measure of J_CON (:func:`connectivity_measure`; default the paper's).

    Returns
    -------
    float
        ``+inf`` for a disconnected graph (M >= 2); ``0.0`` for a single agent (module
        docstring); otherwise finite. Never NaN.
    """
    kappa = defaults["costs.kappa"] if kappa is None else kappa
    try:
        kappa1, kappa2, kappa3 = kappa
    except (TypeError, ValueError):
        raise InputError(f"kappa must be three numbers (kappa1, kappa2, kappa3), got {kappa!r}") from None
    j_con = connectivity_cost(graph, kappa1, kappa2, ordering=ordering, measure=measure)
    j_com = communication_cost(graph, kappa3, radius=radius)
    if graph.n_agents == 1:
        return 0.0
    if j_con == math.inf:
        return math.inf
    return float(j_con + j_com)
