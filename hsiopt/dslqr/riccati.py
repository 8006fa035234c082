"""Riccati maps, batched over sets of matrices, and the LQR solution of a fixed mode sequence.

For one mode ``(A, B, Q, R)`` the Riccati map and its gain are

    rho(P) = Q + A'PA - A'PB (R + B'PB)^{-1} B'PA,    K(P) = (R + B'PB)^{-1} B'PA,

so that ``min_u x'Qx + u'Ru + (Ax + Bu)'P(Ax + Bu) = x' rho(P) x`` at ``u = -K(P) x``.
"""

from __future__ import annotations

import numpy as np


def riccati_map(P: np.ndarray, A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray):
    """Apply one mode's Riccati map to a batch of matrices.

    Parameters
    ----------
    P : ndarray, shape (k, n, n)
        Symmetric PSD cost-to-go matrices.
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, p)
    Q : ndarray, shape (n, n)
    R : ndarray, shape (p, p)

    Returns
    -------
    rho : ndarray, shape (k, n, n)
        ``rho(P_j)`` for each ``j`` (exactly symmetrised).
    gain : ndarray, shape (k, p, n)
        ``K(P_j)``; the optimal input is ``u = -gain @ x``.
    """
    PA = P @ A  # (k, n, n)
    PB = P @ B  # (k, n, p)
    S = R + B.T @ PB  # (k, p, p)
    BtPA = B.T @ PA  # (k, p, n)
    gain = np.linalg.solve(S, BtPA)
    rho = Q + A.T @ PA - np.swapaxes(BtPA, -1, -2) @ gain
    rho = 0.5 * (rho + np.swapaxes(rho, -1, -2))
    return rho, gain


def riccati_gain(P: np.ndarray, A: np.ndarray, B: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Gain ``K(P) = (R + B'PB)^{-1} B'PA`` for one matrix ``P`` (n, n); returns (p, n)."""
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


def sequence_riccati(problem, modes):
    """Solve the LQR problem for a fixed mode sequence by the backward Riccati recursion.

    Parameters
    ----------
    problem : SwitchedLQRProblem
    modes : sequence of int, length N
        0-based mode at each step ``l = 0..N-1``.

    Returns
    -------
    value : float
        Optimal cost ``x0' P_0 x0`` for this sequence.
    controls : ndarray, shape (N, p)
    states : ndarray, shape (N + 1, n)
    cost_to_go : ndarray, shape (N + 1, n, n)
        ``P_l``, with ``P_N = Q_f``.
    """
    seq = problem.check_modes(modes)
    N = problem.horizon
    P = np.empty((N + 1, problem.n_states, problem.n_states))
    gains = np.empty((N, problem.n_inputs, problem.n_states))
    P[N] = problem.Qf
    for step in range(N - 1, -1, -1):
        i = seq[step]
        rho, gain = riccati_map(P[step + 1][None], problem.A[step, i], problem.B[step, i],
                                problem.Q[step, i], problem.R[step, i])
        P[step] = rho[0]
        gains[step] = gain[0]
    x = problem.x0.copy()
    states = [x]
    controls = []
    for step in range(N):
        i = seq[step]
        u = -gains[step] @ x
        controls.append(u)
        x = problem.A[step, i] @ x + problem.B[step, i] @ u
        states.append(x)
    value = float(problem.x0 @ P[0] @ problem.x0)
    return value, np.array(controls), np.array(states), P


def batched_sequence_values(problem, sequences: np.ndarray) -> np.ndarray:
    """Optimal LQR cost from ``x0`` of many mode sequences at once.

    Parameters
    ----------
    problem : SwitchedLQRProblem
    sequences : ndarray of int, shape (c, N)

    Returns
    -------
    values : ndarray, shape (c,)
    """
    sequences = np.asarray(sequences, dtype=int)
    c = sequences.shape[0]
    P = np.broadcast_to(problem.Qf, (c, problem.n_states, problem.n_states)).copy()
    for step in range(problem.horizon - 1, -1, -1):
        idx = sequences[:, step]
        A = problem.A[step][idx]  # (c, n, n)
        B = problem.B[step][idx]  # (c, n, p)
        Q = problem.Q[step][idx]
        R = problem.R[step][idx]
        At = np.swapaxes(A, -1, -2)
        Bt = np.swapaxes(B, -1, -2)
        PA = P @ A
        BtPA = Bt @ PA
        S = R + Bt @ P @ B
        P = Q + At @ PA - np.swapaxes(BtPA, -1, -2) @ np.linalg.solve(S, BtPA)
        P = 0.5 * (P + np.swapaxes(P, -1, -2))
    x0 = problem.x0
    return np.einsum("i,kij,j->k", x0, P, x0)
