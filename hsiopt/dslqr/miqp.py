"""The switched LQR problem as a convex mixed-integer QP, solved by bonmin through CasADi.

Lifted formulation: at each step ``l`` every mode ``i`` gets its own copy ``x_l^i`` of the state
and ``u_l^i`` of the input and a binary indicator ``d_l^i``:

    x_l = sum_i x_l^i,   x_{l+1} = sum_i (A_i x_l^i + B_i u_l^i),   sum_i d_l^i = 1,
    |x_l^i| <= M_x(l) d_l^i,   |u_l^i| <= M_u d_l^i   (elementwise big-M),
    cost  = sum_{l,i} (x_l^i'Q_i x_l^i + u_l^i'R_i u_l^i) + x_N'Q_f x_N.

With ``d`` binary only the active mode's copies are non-zero, so the cost is the switched cost;
the objective is convex in the continuous variables, so bonmin's NLP branch-and-bound (B-BB with
Ipopt) is exact up to its tolerances. The big-M values are derived from an upper bound ``V_ub``
on the optimum (the best constant-mode sequence): ``u'R u <= V_ub`` bounds the inputs, and
``|x_{l+1}| <= max_i |A_i||x_l| + |B_i| u_max`` (or ``x'Q x <= V_ub`` when ``Q`` is definite) the
states, so they never cut off an optimal solution.
"""

from __future__ import annotations

import contextlib
import os
import sys

import numpy as np

from hsiopt.errors import SolverError


@contextlib.contextmanager
def _quiet_fd():
    """Silence C-level stdout (bonmin/Ipopt banners) for the duration of the block."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def big_m_bounds(problem, upper_bound: float):
    """Valid big-M bounds (2-norm, hence also elementwise) for the optimal states and inputs.

    Returns
    -------
    x_bound : ndarray, shape (N + 1,)
    u_bound : float
    """
    N = problem.horizon
    lam_r = min(float(np.linalg.eigvalsh(problem.R[step, i])[0])
                for step in range(N) for i in range(problem.n_modes))
    u_bound = np.sqrt(upper_bound / lam_r)
    a_norm = np.linalg.norm(problem.A, ord=2, axis=(-2, -1)).max(axis=1)  # (N,)
    b_norm = np.linalg.norm(problem.B, ord=2, axis=(-2, -1)).max(axis=1)
    x_bound = np.empty(N + 1)
    x_bound[0] = np.linalg.norm(problem.x0)
    for step in range(N):
        propagated = a_norm[step] * x_bound[step] + b_norm[step] * u_bound
        if step + 1 < N:
            lam_q = min(float(np.linalg.eigvalsh(problem.Q[step + 1, i])[0])
                        for i in range(problem.n_modes))
        else:
            lam_q = float(np.linalg.eigvalsh(problem.Qf)[0])
        if lam_q > 1e-12:
            propagated = min(propagated, np.sqrt(upper_bound / lam_q))
        x_bound[step + 1] = propagated
    return x_bound, float(u_bound)


def solve_miqp(problem, upper_bound: float | None = None):
    """Solve the switched LQR problem as a lifted convex MIQP with bonmin.

    Parameters
    ----------
    problem : SwitchedLQRProblem
    upper_bound : float, optional
        Any cost known to be >= V* (for the big-M bounds); default: the best constant-mode
        sequence.

    Returns
    -------
    modes : ndarray of int, shape (N,)
        0-based mode sequence chosen by the MIQP.
    objective : float
        The MIQP objective at bonmin's solution (cost units).
    info : dict
        ``return_status`` and the big-M values used.

    Raises
    ------
    SolverError
        bonmin did not report success.
    """
    import casadi as ca

    from hsiopt.dslqr.riccati import batched_sequence_values

    N, m, n, p = problem.horizon, problem.n_modes, problem.n_states, problem.n_inputs
    if upper_bound is None:
        constant = np.repeat(np.arange(m)[:, None], N, axis=1)
        upper_bound = float(np.min(batched_sequence_values(problem, constant)))
    scale = max(upper_bound, 1e-12)
    x_bound, u_bound = big_m_bounds(problem, upper_bound)
    margin = 1.01
    x_bound = x_bound * margin + 1e-9
    u_bound = u_bound * margin + 1e-9

    xs = [ca.DM(problem.x0)] + [ca.SX.sym(f"x{l}", n) for l in range(1, N + 1)]
    variables, lbw, ubw, discrete = [], [], [], []
    for l in range(1, N + 1):
        variables.append(xs[l])
        lbw += [-x_bound[l]] * n
        ubw += [x_bound[l]] * n
        discrete += [False] * n
    g, lbg, ubg = [], [], []
    cost = 0
    for l in range(N):
        copies_x, copies_u, flags = [], [], []
        for i in range(m):
            xi = ca.SX.sym(f"x{l}_{i}", n)
            ui = ca.SX.sym(f"u{l}_{i}", p)
            di = ca.SX.sym(f"d{l}_{i}")
            variables += [xi, ui, di]
            lbw += [-x_bound[l]] * n + [-u_bound] * p + [0.0]
            ubw += [x_bound[l]] * n + [u_bound] * p + [1.0]
            discrete += [False] * (n + p) + [True]
            copies_x.append(xi)
            copies_u.append(ui)
            flags.append(di)
            cost = cost + (ca.bilin(ca.DM(problem.Q[l, i]), xi, xi)
                           + ca.bilin(ca.DM(problem.R[l, i]), ui, ui)) / scale
            g += [xi - x_bound[l] * di, -xi - x_bound[l] * di,
                  ui - u_bound * di, -ui - u_bound * di]
            lbg += [-np.inf] * (2 * n + 2 * p)
            ubg += [0.0] * (2 * n + 2 * p)
        g.append(xs[l] - sum(copies_x[1:], copies_x[0]))
        lbg += [0.0] * n
        ubg += [0.0] * n
        nxt = sum((ca.mtimes(ca.DM(problem.A[l, i]), copies_x[i])
                   + ca.mtimes(ca.DM(problem.B[l, i]), copies_u[i]) for i in range(1, m)),
                  ca.mtimes(ca.DM(problem.A[l, 0]), copies_x[0])
                  + ca.mtimes(ca.DM(problem.B[l, 0]), copies_u[0]))
        g.append(xs[l + 1] - nxt)
        lbg += [0.0] * n
        ubg += [0.0] * n
        g.append(sum(flags[1:], flags[0]))
        lbg.append(1.0)
        ubg.append(1.0)
    cost = cost + ca.bilin(ca.DM(problem.Qf), xs[N], xs[N]) / scale
    w = ca.vertcat(*variables)
    nlp = {"x": w, "f": cost, "g": ca.vertcat(*g)}
    opts = {
        "discrete": discrete,
        "print_time": False,
        "bonmin.algorithm": "B-BB",
        "bonmin.bb_log_level": 0,
        "bonmin.nlp_log_level": 0,
    }
    solver = ca.nlpsol("dslqr_miqp", "bonmin", nlp, opts)
    w0 = np.zeros(w.shape[0])
    with _quiet_fd():
        result = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    status = stats.get("return_status", "unknown")
    if not stats.get("success", False):
        raise SolverError(f"MIQP (bonmin) failed: {status}")
    w_opt = np.asarray(result["x"], dtype=float).reshape(-1)
    flags = np.empty((N, m))
    pos = N * n
    for l in range(N):
        for i in range(m):
            pos += n + p
            flags[l, i] = w_opt[pos]
            pos += 1
    modes = np.argmax(flags, axis=1).astype(int)
    objective = float(result["f"]) * scale
    info = {"return_status": status, "big_m_states": x_bound.tolist(), "big_m_inputs": u_bound,
            "upper_bound_for_big_m": upper_bound}
    return modes, objective, info
