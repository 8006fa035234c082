"""A lower bound on the optimal switched-LQR cost that needs no enumeration (Bellman-inequality SDP).

If symmetric matrices ``P_0..P_N`` satisfy ``P_N <= Q_f`` and, for every step ``l`` and mode ``i``,

    [[Q_i + A_i'P_{l+1}A_i - P_l,  A_i'P_{l+1}B_i      ],
     [B_i'P_{l+1}A_i,              R_i + B_i'P_{l+1}B_i]]  >= 0,

then ``x'P_l x <= x'Q_i x + u'R_i u + (A_i x + B_i u)'P_{l+1}(A_i x + B_i u)`` for all ``x, u, i``;
summing along any trajectory gives ``x0'P_0 x0 <= J(u, mu)``. Maximising ``x0'P_0 x0`` over such
``P`` (CVXPY + Clarabel) is a lower bound on ``V*`` (:func:`bellman_lower_bound`).

A single quadratic cannot follow the minimum of many quadratics, so this bound can be loose.
:func:`prefix_lower_bound` tightens it: it enumerates the first ``k`` modes exactly and uses the
SDP only for the tail. :func:`certified_lower_bound` returns the better of the two.
"""

from __future__ import annotations

import numpy as np

from hsiopt.errors import SolverError


def _bellman_sdp(problem, start: int, direction: np.ndarray, psd_start: bool):
    """Maximise ``d' P_start d`` subject to the Bellman inequalities on steps ``start..N-1``.

    Returns ``(value, P_start)`` in cost units (``value`` for the unit vector ``d / |d|``).
    """
    import cvxpy as cp

    N, m, n = problem.horizon, problem.n_modes, problem.n_states
    scale = max(
        float(np.max(np.abs(problem.Q[start:]))), float(np.max(np.abs(problem.R[start:]))),
        float(np.max(np.abs(problem.Qf))), 1e-300,
    )
    norm = float(np.linalg.norm(direction))
    h0 = direction / norm if norm > 0 else np.ones(n) / np.sqrt(n)
    Ps = {step: cp.Variable((n, n), symmetric=True) for step in range(start, N + 1)}
    constraints = [problem.Qf / scale - Ps[N] >> 0]
    if psd_start:
        constraints.append(Ps[start] >> 0)
    for step in range(start, N):
        nxt = Ps[step + 1]
        for i in range(m):
            A = problem.A[step, i]
            B = problem.B[step, i]
            Q = problem.Q[step, i] / scale
            R = problem.R[step, i] / scale
            top_left = Q + A.T @ nxt @ A - Ps[step]
            top_right = A.T @ nxt @ B
            bottom = R + B.T @ nxt @ B
            block = cp.bmat([[top_left, top_right], [top_right.T, bottom]])
            constraints.append(0.5 * (block + block.T) >> 0)
    prob = cp.Problem(cp.Maximize(h0 @ Ps[start] @ h0), constraints)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise SolverError(f"lower-bound SDP: Clarabel failed ({exc})") from None
    if prob.status not in ("optimal", "optimal_inaccurate") or prob.value is None:
        raise SolverError(f"lower-bound SDP: Clarabel returned status {prob.status!r}")
    P = np.asarray(Ps[start].value, dtype=float) * scale
    return float(prob.value) * scale, 0.5 * (P + P.T)


def bellman_lower_bound(problem) -> float:
    """Lower bound ``LB <= V*`` from the Bellman-inequality SDP.

    Parameters
    ----------
    problem : SwitchedLQRProblem

    Returns
    -------
    lower_bound : float
        In the units of the cost. Matrices are scaled to unit size before the solve and the bound
        scaled back; it carries the SDP solver's accuracy (about 1e-8 relative).

    Raises
    ------
    SolverError
        Clarabel did not return an optimal (or optimal-inaccurate) solution.
    """
    x0 = problem.x0
    value, _ = _bellman_sdp(problem, 0, x0, psd_start=False)
    return value * float(x0 @ x0)


def prefix_lower_bound(problem, steps: int, anchor=None) -> float:
    """Lower bound from enumerating the first ``steps`` modes over a Bellman-SDP tail.

    Any ``P`` that satisfies the Bellman inequalities on steps ``k..N-1`` (with ``P_N <= Q_f``)
    gives ``x'P x <= V_{N-k}(x)`` for every ``x``. So the exact switched Riccati sets of the first
    ``k`` steps, started from ``{P}`` instead of ``{Q_f}``, give
    ``min_{prefix} x0' rho_prefix(P) x0 <= V*``. ``P`` is chosen by the tail SDP maximising
    ``anchor' P anchor``, with ``P >= 0`` (still valid, since ``V >= 0``); a good anchor is the
    state at step ``k`` of a good trajectory. The bound grows with ``k`` in practice (on
    ``examples/dslqr_3x3.json``: 70 % of ``V*`` at k = 1, 99 % at k = 6) and is ``V*`` itself at
    ``k = N``.

    Parameters
    ----------
    problem : SwitchedLQRProblem
    steps : int
        ``k``, 0 <= k <= N. The enumeration holds up to ``m^k`` matrices.
    anchor : array_like, shape (n,), optional
        Direction emphasised by the tail SDP (default: all ones).

    Returns
    -------
    lower_bound : float
    """
    from hsiopt.dslqr.pruning import dedupe_matrices
    from hsiopt.dslqr.riccati import riccati_map

    N, m, n = problem.horizon, problem.n_modes, problem.n_states
    k = int(steps)
    if not 0 <= k <= N:
        raise SolverError(f"prefix length must be in 0..{N}, got {k}")
    if k == N:
        tail = problem.Qf
    else:
        anchor = np.ones(n) if anchor is None else np.asarray(anchor, dtype=float)
        _, tail = _bellman_sdp(problem, k, anchor, psd_start=True)
        eig, vec = np.linalg.eigh(tail)
        # remove the solver's round-off below zero (at most ~1e-9 of the scale) conservatively:
        # shifting down keeps tail an under-estimator; the eigenvalue floor keeps R + B'PB > 0
        tail = (vec * np.maximum(eig, 0.0)) @ vec.T - max(0.0, -float(eig[0])) * np.eye(n)
    level = tail[None]
    for step in range(k - 1, -1, -1):
        level = np.concatenate([
            riccati_map(level, problem.A[step, i], problem.B[step, i], problem.Q[step, i],
                        problem.R[step, i])[0]
            for i in range(m)
        ])
        level = level[dedupe_matrices(level)]
    x0 = problem.x0
    return float(np.min(np.einsum("i,kij,j->k", x0, level, x0)))


def certified_lower_bound(problem, states=None, max_prefix_matrices: int = 2000) -> dict:
    """The best of the plain Bellman-SDP bound and the prefix bound (:func:`prefix_lower_bound`).

    Parameters
    ----------
    problem : SwitchedLQRProblem
    states : array_like, shape (N + 1, n), optional
        A good trajectory (e.g. the solver's). Its state at step ``k`` anchors the tail SDP.
    max_prefix_matrices : int
        The prefix length ``k`` is the largest with ``m^k <= max_prefix_matrices``.

    Returns
    -------
    dict
        ``lower_bound`` (the max), ``sdp_bound``, ``prefix_bound``, ``prefix_steps``.
    """
    sdp = bellman_lower_bound(problem)
    m, N = problem.n_modes, problem.horizon
    k = 0
    while k < N and m ** (k + 1) <= max_prefix_matrices:
        k += 1
    prefix = None
    if k > 0:
        anchor = None if states is None else np.asarray(states, dtype=float)[k]
        if anchor is not None and not np.any(anchor):
            anchor = None
        prefix = prefix_lower_bound(problem, k, anchor)
    best = sdp if prefix is None else max(sdp, prefix)
    return {"lower_bound": best, "sdp_bound": sdp, "prefix_bound": prefix, "prefix_steps": k}
