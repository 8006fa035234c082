"""A lower bound on the optimal switched-LQR cost that needs no enumeration (Bellman-inequality SDP).

If symmetric matrices ``P_0..P_N`` satisfy ``P_N <= Q_f`` and, for every step ``l`` and mode ``i``,

    [[Q_i + A_i'P_{l+1}A_i - P_l,  A_i'P_{l+1}B_i      ],
     [B_i'P_{l+1}A_i,              R_i + B_i'P_{l+1}B_i]]  >= 0,

then ``x'P_l x <= x'Q_i x + u'R_i u + (A_i x + B_i u)'P_{l+1}(A_i x + B_i u)`` for all ``x, u, i``;
summing along any trajectory gives ``x0'P_0 x0 <= J(u, mu)``. Maximising ``x0'P_0 x0`` over such
``P`` (CVXPY + Clarabel) is a lower bound on ``V*``.
"""

from __future__ import annotations

import numpy as np

from hsiopt.errors import SolverError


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
    import cvxpy as cp

    N, m, n = problem.horizon, problem.n_modes, problem.n_states
    scale = max(
        float(np.max(np.abs(problem.Q))), float(np.max(np.abs(problem.R))),
        float(np.max(np.abs(problem.Qf))), 1e-300,
    )
    x0 = problem.x0
    xscale = max(float(np.linalg.norm(x0)), 1e-300)
    h0 = x0 / xscale
    Ps = [cp.Variable((n, n), symmetric=True) for _ in range(N + 1)]
    constraints = [problem.Qf / scale - Ps[N] >> 0]
    for step in range(N):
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
    objective = cp.Maximize(h0 @ Ps[0] @ h0)
    prob = cp.Problem(objective, constraints)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise SolverError(f"lower-bound SDP: Clarabel failed ({exc})") from None
    if prob.status not in ("optimal", "optimal_inaccurate") or prob.value is None:
        raise SolverError(f"lower-bound SDP: Clarabel returned status {prob.status!r}")
    return float(prob.value) * scale * xscale**2
