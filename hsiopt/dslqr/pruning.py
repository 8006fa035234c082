"""Algebraic-redundancy pruning of switched Riccati sets (Zhang, Hu & Abate, IEEE TAC 2009).

A matrix ``P_hat`` of a set ``H`` is (algebraically) redundant if ``P_hat >= sum_j alpha_j P_j`` for
some ``alpha`` in the simplex over the other members ``P_j``: then
``min_{P in H} z'Pz = min_{P in H \\ {P_hat}} z'Pz`` for every ``z``, and ``P_hat`` can go.
The relaxed (epsilon) rules test ``P_hat + eps I`` (additive, in the units of the matrices) or
``(1 + eps) P_hat`` (relative) instead of ``P_hat``; removing such a matrix raises the value
function by at most ``eps |z|^2`` respectively ``eps z'P_hat z``.

The test is the margin SDP ``max t  s.t.  alpha >= 0, 1'alpha = 1, P_hat - sum_j alpha_j P_j >= t I``
(CVXPY + Clarabel); ``P_hat`` is redundant iff ``t >= 0`` (up to the solver tolerance). Two cheap
screens run first and settle most candidates without an SDP:

* ``P_hat - P_j`` PSD for a single ``j`` (``eigvalsh``) => redundant;
* a direction ``z`` with ``z'P_hat z < min_j z'P_j z`` => not redundant (keep).
"""

from __future__ import annotations

import warnings

import numpy as np

#: Margin below which the SDP's ``t`` counts as negative (in units of the largest matrix entry).
SDP_TOLERANCE = 1e-7
#: Tolerance of the exact eigenvalue and direction screens (same units).
SCREEN_TOLERANCE = 1e-10


def dedupe_matrices(mats: np.ndarray, digits: int = 10) -> np.ndarray:
    """Indices (ascending) of one representative per group of numerically equal matrices.

    Two matrices count as equal when their entries agree after rounding to ``digits`` decimal
    places relative to the largest absolute entry of the whole batch.

    Parameters
    ----------
    mats : ndarray, shape (k, n, n)

    Returns
    -------
    keep : ndarray of int, shape (k',)
    """
    k, n, _ = mats.shape
    if k <= 1:
        return np.arange(k)
    scale = float(np.max(np.abs(mats)))
    if scale == 0.0:
        return np.arange(1)
    iu = np.triu_indices(n)
    keys = np.ascontiguousarray(
        np.round(mats[:, iu[0], iu[1]] / scale * 10.0**digits).astype(np.int64)
    )
    first: dict[bytes, int] = {}
    for index, row in enumerate(keys):
        first.setdefault(row.tobytes(), index)
    return np.fromiter(first.values(), dtype=int, count=len(first))


class MarginSDP:
    """The margin SDP of the redundancy test, compiled once per set-size bucket (CVXPY + Clarabel).

    Problems are parametrised (DPP): ``P_hat`` and the stacked, vectorised ``P_j`` (one column
    each, so ``sum_j alpha_j P_j`` is one matrix-vector product) are CVXPY parameters. Set sizes
    are rounded up to a power of two and padded with a matrix ``P_hat + c I`` (``c`` large), which
    can never help the convex combination, so each bucket compiles only once.

    Parameters
    ----------
    n : int
        Matrix dimension.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self._problems: dict[int, tuple] = {}
        self.n_solves = 0
        self.n_failures = 0
        #: Witness directions from the duals of SDPs that found a matrix irredundant; reused by
        #: the direction screen (sets at consecutive steps are similar, so they keep working).
        self.witnesses = np.empty((0, n))
        self.max_witnesses = 512

    @property
    def compiled_sizes(self) -> list[int]:
        """Set-size buckets compiled so far."""
        return sorted(self._problems)

    def _problem(self, size: int):
        if size not in self._problems:
            import cvxpy as cp

            n = self.n
            alpha = cp.Variable(size, nonneg=True)
            t = cp.Variable()
            p_hat = cp.Parameter((n, n), symmetric=True)
            stack = cp.Parameter((n * n, size))
            combo = cp.reshape(stack @ alpha, (n, n), order="F")
            gap = p_hat - combo - t * np.eye(n)
            constraints = [cp.sum(alpha) == 1, 0.5 * (gap + gap.T) >> 0]
            prob = cp.Problem(cp.Maximize(t), constraints)
            self._problems[size] = (prob, p_hat, stack, t, constraints[1])
        return self._problems[size]

    def margin(self, p_hat: np.ndarray, others: np.ndarray) -> float | None:
        """Largest ``t`` with ``p_hat - sum_j alpha_j others_j >= t I``; None if the solver failed.

        Parameters
        ----------
        p_hat : ndarray, shape (n, n)
        others : ndarray, shape (k, n, n), k >= 1
        """
        import cvxpy as cp

        k = others.shape[0]
        size = 1 << max(1, int(np.ceil(np.log2(k))))
        prob, p_par, s_par, t, psd = self._problem(size)
        big = 10.0 * (1.0 + float(np.max(np.abs(others))) + float(np.max(np.abs(p_hat))))
        stack = np.empty((self.n * self.n, size))
        stack[:, :k] = others.reshape(k, -1).T
        if size > k:
            pad = (p_hat + big * np.eye(self.n)).reshape(-1)
            stack[:, k:] = pad[:, None]
        p_par.value = 0.5 * (p_hat + p_hat.T)
        s_par.value = stack
        self.n_solves += 1
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # status is checked below
                prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            self.n_failures += 1
            return None
        if prob.status not in ("optimal", "optimal_inaccurate") or t.value is None:
            self.n_failures += 1
            return None
        if t.value < 0 and psd.dual_value is not None:
            dual = np.asarray(psd.dual_value, dtype=float)
            w, v = np.linalg.eigh(0.5 * (dual + dual.T))
            if w[-1] > 0:
                self.add_witness(v[:, -1])
        return float(t.value)

    def add_witness(self, z: np.ndarray) -> None:
        """Remember a unit direction for the direction screen (bounded FIFO)."""
        z = np.asarray(z, dtype=float).reshape(1, self.n)
        norm = float(np.linalg.norm(z))
        if norm == 0.0:
            return
        self.witnesses = np.vstack([self.witnesses, z / norm])[-self.max_witnesses:]


def _unit_directions(n: int, count: int, rng: np.random.Generator, extra=None) -> np.ndarray:
    z = rng.standard_normal((count, n))
    parts = [np.eye(n), z]
    if extra is not None:
        extra = np.atleast_2d(np.asarray(extra, dtype=float))
        extra = extra[np.linalg.norm(extra, axis=1) > 0]
        parts.append(extra)
    z = np.vstack(parts)
    return z / np.linalg.norm(z, axis=1, keepdims=True)


def _quad(z: np.ndarray, mats: np.ndarray) -> np.ndarray:
    """``z_d' M_j z_d`` for directions (d, n) and matrices (k, n, n) -> (d, k)."""
    return np.einsum("di,kij,dj->dk", z, mats, z, optimize=True)


def _is_redundant(p_eff: np.ndarray, others: np.ndarray, directions: np.ndarray,
                  sdp: MarginSDP, stats: dict) -> bool:
    """Decide ``p_eff >= conv(others)`` (PSD order); screens first, then the margin SDP."""
    eig, vec = np.linalg.eigh(p_eff[None] - others)
    if np.any(eig[:, 0] >= -SCREEN_TOLERANCE):
        stats["screen_dominated"] += 1
        return True
    z = np.vstack([directions, sdp.witnesses, vec[:, :, 0]])
    hat = np.einsum("di,ij,dj->d", z, p_eff, z)
    low = _quad(z, others).min(axis=1)
    if np.any(hat < low - SCREEN_TOLERANCE):
        stats["screen_kept"] += 1
        return False
    stats["sdp"] += 1
    if others.shape[0] == 1:  # the eigenvalue screen was already decisive
        return False
    t = sdp.margin(p_eff, others)
    if t is None:
        stats["sdp_failed"] += 1
        return False  # keeping a matrix never makes the value function wrong
    return t >= -SDP_TOLERANCE


def prune_matrices(
    candidates: np.ndarray,
    eps: float = 0.0,
    relative: bool = False,
    sdp: MarginSDP | None = None,
    directions_extra=None,
    seed: int = 0,
    n_directions: int = 64,
) -> tuple[np.ndarray, dict]:
    """Remove (eps-)redundant matrices from a set.

    Pass 1 visits the candidates in order of increasing trace and keeps one only if it is not
    eps-redundant with respect to the matrices kept so far (the kept set only grows, so every
    dropped matrix stays eps-dominated by the final set: no compounding of eps). Pass 2 removes
    kept matrices that became exactly redundant (eps = 0) with respect to the others, which does
    not change ``min_P z'Pz`` at all. With ``eps = 0`` the result has the same value function as
    the input (up to :data:`SDP_TOLERANCE`).

    Parameters
    ----------
    candidates : ndarray, shape (k, n, n)
        Symmetric PSD matrices.
    eps : float, >= 0
        Relaxation: additive (``P_hat + eps I``, units of the matrices) or, with ``relative``,
        multiplicative (``(1 + eps) P_hat``).
    relative : bool
    sdp : MarginSDP, optional
        Reuse compiled SDPs across calls.
    directions_extra : array_like, shape (d, n), optional
        Directions to screen with in addition to random ones (e.g. the start state).
    seed : int
        Seed of the random screening directions (results do not depend on it when ``eps = 0``
        except through solver tolerances).

    Returns
    -------
    keep : ndarray of int
        Indices (ascending) into ``candidates`` of the matrices kept.
    stats : dict
        Counts: ``screen_dominated``, ``screen_kept``, ``sdp``, ``sdp_failed``.
    """
    k, n, _ = candidates.shape
    stats = {"screen_dominated": 0, "screen_kept": 0, "sdp": 0, "sdp_failed": 0}
    if k <= 1:
        return np.arange(k), stats
    if sdp is None:
        sdp = MarginSDP(n)
    scale = float(np.max(np.abs(candidates)))
    if scale == 0.0:
        return np.arange(1), stats
    mats = candidates / scale
    rng = np.random.default_rng(seed)
    directions = _unit_directions(n, n_directions, rng, directions_extra)
    eye = np.eye(n)

    def relaxed(mat):
        if eps == 0.0:
            return mat
        return (1.0 + eps) * mat if relative else mat + (eps / scale) * eye

    order = np.argsort(np.trace(mats, axis1=1, axis2=2), kind="stable")
    kept: list[int] = [int(order[0])]
    for idx in order[1:]:
        if not _is_redundant(relaxed(mats[idx]), mats[kept], directions, sdp, stats):
            kept.append(int(idx))

    # pass 2: exact redundancy among the kept matrices
    if len(kept) > 1:
        kept_arr = np.array(kept)
        values = _quad(directions, mats[kept_arr])
        part = np.partition(values, 1, axis=1)
        best, second = part[:, 0], part[:, 1]
        needed = np.zeros(len(kept), dtype=bool)
        winners = np.argmin(values, axis=1)
        strict = best < second - SCREEN_TOLERANCE
        needed[winners[strict]] = True
        alive = np.ones(len(kept), dtype=bool)
        for pos in range(len(kept) - 1, -1, -1):  # largest trace first
            if needed[pos] or alive.sum() <= 1:
                continue
            others_mask = alive.copy()
            others_mask[pos] = False
            if _is_redundant(mats[kept_arr[pos]], mats[kept_arr[others_mask]], directions,
                             sdp, stats):
                alive[pos] = False
        kept = list(kept_arr[alive])
    return np.sort(np.array(kept, dtype=int)), stats
