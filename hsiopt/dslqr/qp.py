"""The horizon problem of a fixed mode sequence, written symbolically in CasADi.

For a fixed sequence ``mu`` the switched LQR problem is a convex QP in the stacked states and inputs:

    min  sum_l x_l'Q_{mu_l}(l)x_l + u_l'R_{mu_l}(l)u_l + x_N'Q_f x_N
    s.t. x_0 = x0,  x_{l+1} = A_{mu_l}(l) x_l + B_{mu_l}(l) u_l.

It is built with ``casadi.Opti('conic')`` and solved by a conic QP plugin (qpOASES by default),
so constraints can be added to it (the joint planner reuses :func:`build_fixed_sequence_opti`).
Without constraints its solution equals the backward Riccati recursion
(:func:`hsiopt.dslqr.riccati.sequence_riccati`).
"""

from __future__ import annotations

import numpy as np

from hsiopt.errors import SolverError

_SOLVER_OPTIONS = {
    "qpoases": ({"printLevel": "none"}, {}),
    "osqp": ({"osqp": {"verbose": False, "eps_abs": 1e-10, "eps_rel": 1e-10,
                       "max_iter": 100000, "polish": True}}, {}),
    "qrqp": ({"print_iter": False, "print_header": False, "print_info": False}, {}),
    "proxqp": ({}, {}),
}


def build_fixed_sequence_opti(problem, modes, solver: str = "qpoases"):
    """The fixed-sequence QP as a ``casadi.Opti`` object (not solved).

    Parameters
    ----------
    problem : SwitchedLQRProblem
    modes : sequence of int, length N (0-based)
    solver : str
        CasADi conic plugin: ``'qpoases'`` (default), ``'osqp'``, ``'qrqp'`` or ``'proxqp'``.

    Returns
    -------
    opti : casadi.Opti
    states : casadi.MX, shape (n, N + 1)
        Decision variable of the states (column ``l`` is ``x_l``).
    controls : casadi.MX, shape (p, N)
    objective : casadi.MX
        The cost expression (already set as the objective).
    """
    import casadi as ca

    seq = problem.check_modes(modes)
    if solver not in _SOLVER_OPTIONS:
        raise SolverError(
            f"unknown QP solver {solver!r}; choose one of {', '.join(sorted(_SOLVER_OPTIONS))}"
        )
    N, n, p = problem.horizon, problem.n_states, problem.n_inputs
    opti = ca.Opti("conic")
    X = opti.variable(n, N + 1)
    U = opti.variable(p, N)
    opti.subject_to(X[:, 0] == ca.DM(problem.x0))
    cost = 0
    for step in range(N):
        i = int(seq[step])
        A = ca.DM(problem.A[step, i])
        B = ca.DM(problem.B[step, i])
        Q = ca.DM(problem.Q[step, i])
        R = ca.DM(problem.R[step, i])
        x = X[:, step]
        u = U[:, step]
        cost = cost + ca.bilin(Q, x, x) + ca.bilin(R, u, u)
        opti.subject_to(X[:, step + 1] == ca.mtimes(A, x) + ca.mtimes(B, u))
    cost = cost + ca.bilin(ca.DM(problem.Qf), X[:, N], X[:, N])
    opti.minimize(cost)
    plugin_opts, solver_opts = _SOLVER_OPTIONS[solver]
    opti.solver(solver, {"print_time": False, "error_on_fail": False, **plugin_opts}, solver_opts)
    return opti, X, U, cost


def fixed_sequence_qp(problem, modes, solver: str = "qpoases"):
    """Solve the horizon problem of a fixed mode sequence as a CasADi QP.

    Parameters
    ----------
    problem : SwitchedLQRProblem
    modes : sequence of int, length N
        0-based mode at each step.
    solver : str
        CasADi conic plugin (see :func:`build_fixed_sequence_opti`).

    Returns
    -------
    value : float
        Optimal cost (recomputed exactly from the returned inputs, so it is a true cost).
    controls : ndarray, shape (N, p)
    states : ndarray, shape (N + 1, n)
        The states simulated from ``x0`` with ``controls`` (dynamics satisfied exactly).

    Raises
    ------
    SolverError
        The QP solver did not report success.
    """
    opti, X, U, _ = build_fixed_sequence_opti(problem, modes, solver)
    try:
        sol = opti.solve()
    except RuntimeError as exc:
        raise SolverError(f"fixed-sequence QP ({solver}) failed: {exc}") from None
    stats = opti.stats()
    if not stats.get("success", False):
        raise SolverError(
            f"fixed-sequence QP ({solver}) failed: {stats.get('return_status', 'unknown status')}"
        )
    controls = np.asarray(sol.value(U), dtype=float).reshape(problem.n_inputs, problem.horizon).T
    value, states = problem.sequence_cost(modes, controls)
    return value, controls, states
