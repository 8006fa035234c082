"""The decentralized second-order formation controller (Problem 4, eqs. sc_ind and sc_ss).

Each agent i has position p_i, velocity v_i (so p_i(t+1) = p_i(t) + v_i(t)), an estimate c_i of the
swarm centroid and the previous position q_i = p_i(t-1). With ``P = D^{-1} L`` (the random-walk
Laplacian of the mode's communication graph) and ``W`` its Metropolis weights, one step is

    p(t+1) = p + v
    c(t+1) = W c + p - q                                  (FODAC dynamic consensus)
    v(t+1) = -alpha P (p + v) + s alpha P z R(theta) - k_p (c(t+1) - c_d)
    q(t+1) = p

i.e. ``p(t+2) = (I - alpha P) p(t+1) + s alpha P z R(theta) - k_p (c(t+1) - c_d)``: Jacobi
over-relaxation (JOR) of ``p - s z R`` towards consensus, plus centroid feedback through the
distributed estimate. This is eq. (sc_ind) read with v_j (not v_i) inside the neighbour sum, as
DESIGN.md corrects it; stacking X = [p; v; c; q] gives exactly eq. (sc_ss),
``X(t+1) = A X(t) + F`` (row 2 of A expands ``-k_p c(t+1) = -k_p (W c + p - q)``).

Conventions: positions are rows of an (M, 2) array (the two coordinates are two columns, i.e. the
paper's n = 2 identical copies of the dynamics); ``z R(theta)`` rotates every row of ``z``
counter-clockwise by ``theta`` radians; ``z`` is centred (sum_i z_i = 0) -- :class:`FormationGoal`
centres it.

The FODAC invariant
-------------------
Because W is doubly stochastic, ``sum_i (c_i(t) - q_i(t))`` never changes. At the equilibrium the
estimates agree (c_i = gamma) and gamma = c_d, so the swarm settles with centroid
``c_d - (1/M) sum_i (c_i(0) - q_i(0))``: it reaches the commanded centroid only if the estimator
starts right, ``c_i(0) = p_i(0)`` and ``q(0) = p(0)`` (the default of :func:`initial_state`). The
matrix A therefore always has the eigenvalue 1 (left eigenvector [0, 0, 1, -1] (x) 1); Theorem 1's
"from any initial condition" is false for the estimator part. See :mod:`hsiopt.swarm.stability`.

The per-agent rule is written once, in :func:`local_rule`, in terms of three neighbourhood
aggregates (the JOR residual, the shape residual and the consensus increment). Three callers
compute those aggregates in their own way and agree to rounding error on every step:

- :func:`step_local` -- every agent updates from its own state and the :class:`AgentMessage` each
  neighbour broadcasts (a readable reference; Python loops);
- :func:`step_stacked` / :class:`StackedController` -- the stacked sparse form, two sparse
  matrix products per step (``P @ (p + v)`` and ``(W - I) @ c``) plus a few vector operations;
- :class:`hsiopt.swarm.agent.AgentController` -- one robot in its own process, from the messages
  its neighbours sent over a transport (Zenoh or in-process).

(About 800 lines: the controller in its stacked and per-agent forms, which must agree step for
step, share :func:`local_rule`, the goal and the state types and :func:`execute_goal`; the
separate processes over Zenoh are :mod:`hsiopt.swarm.agent`.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from numbers import Integral
from typing import Literal

import numpy as np
import scipy.sparse as sp

from hsiopt._validation import (
    ALPHA,
    COUNT,
    FINITE,
    KP,
    POSITIVE,
    Interval,
    Options,
    check_params,
    validate_params,
)
from hsiopt.config import defaults
from hsiopt.errors import DisconnectedGraphError, InputError, SolverError
from hsiopt.geometry import formation_positions, rotate
from hsiopt.graphs.disk import DiskGraph, disk_graph
from hsiopt.io import require_finite

# Limits (hsiopt.defaults): ``limits.max_controller_steps`` per execute_goal call (fail fast, not
# for hours), ``limits.max_frame_bytes`` of kept position frames, ``limits.max_centroid_ratio``
# (beyond it p = c + offsets keeps fewer than ~4 digits of the shape in double precision) and
# ``limits.max_coordinate``.

__all__ = [
    "AgentMessage",
    "ControllerDivergedError",
    "ControllerGains",
    "ExecutionTrace",
    "FormationGoal",
    "StackedController",
    "SwarmState",
    "agent_update",
    "broadcast_messages",
    "centroid_offset_from_invariant",
    "converged",
    "desired_state",
    "estimator_invariant",
    "execute_goal",
    "forcing_term",
    "initial_state",
    "local_rule",
    "step_local",
    "step_stacked",
    "system_matrix",
]


class ControllerDivergedError(SolverError):
    """The closed loop diverged (non-finite or exploding states); the gains are outside the
    stable set for this graph (see :func:`hsiopt.swarm.stability.analyze_stability`)."""


# ---------------------------------------------------------------------------------------- goal
_GOAL_CONSTRAINTS = {"scale": POSITIVE, "theta": FINITE, "radius": POSITIVE}


@dataclass(frozen=True, eq=False)
class FormationGoal:
    """One interpreter command v^s(l) = (z, s, theta, c, nu) for the controller.

    The commanded formation is ``target_positions = 1 c + s z R(theta)``.

    Parameters
    ----------
    slots : array_like, shape (M, 2)
        Agent slots z (world units at scale 1). Centred on construction (the mean is removed).
    scale : float
        Scale s > 0 (dimensionless).
    theta : float
        Rotation in radians, counter-clockwise.
    centroid : tuple of 2 floats
        Commanded centroid c_d (world units).
    radius : float
        Communication radius nu of the mode (world units); the graph of the mode is the nu-disk
        graph of ``target_positions`` (or of the current positions, see :func:`execute_goal`).
    """

    slots: np.ndarray
    scale: float = 1.0
    theta: float = 0.0
    centroid: tuple[float, float] | np.ndarray = (0.0, 0.0)
    radius: float = 1.0

    def __post_init__(self):
        z = require_finite(self.slots, "formation slots z", shape=(None, 2))
        if z.shape[0] < 1:
            raise InputError("formation slots z must have at least one agent")
        z = z - z.mean(axis=0)
        z.setflags(write=False)
        object.__setattr__(self, "slots", z)
        checked = check_params({"scale": self.scale, "theta": self.theta, "radius": self.radius},
                               _GOAL_CONSTRAINTS, prefix="formation goal ")
        for name, value in checked.items():
            object.__setattr__(self, name, value)
        centroid = require_finite(self.centroid, "commanded centroid", shape=(2,))
        centroid.setflags(write=False)
        object.__setattr__(self, "centroid", centroid)
        reach = float(np.max(np.abs(centroid))) + self.scale * float(np.max(np.abs(z)))
        if not reach <= defaults["limits.max_coordinate"]:
            raise InputError(f"formation goal reaches {reach:g}, beyond the supported coordinate "
                             f"range |x|, |y| <= {defaults['limits.max_coordinate']:g}; rescale "
                             "the units")
        extent = self.scale * float(np.max(np.abs(z)))
        offset = float(np.max(np.abs(centroid)))
        if extent > 0 and offset > defaults["limits.max_centroid_ratio"] * extent:
            raise InputError(f"formation of size {extent:g} around centroid magnitude {offset:g}: "
                             "the shape is lost to floating-point rounding; move the origin closer")

    @property
    def n_agents(self) -> int:
        """Number of agents M."""
        return self.slots.shape[0]

    def __repr__(self) -> str:
        from hsiopt._repr import short_repr

        return short_repr(self, n_agents=self.n_agents, scale=self.scale, theta=self.theta,
                          centroid=self.centroid, radius=self.radius)

    @property
    def target_offsets(self) -> np.ndarray:
        """s R(theta) z, shape (M, 2): the commanded formation relative to its centroid."""
        return formation_positions(self.slots, self.scale, self.theta)

    @property
    def target_positions(self) -> np.ndarray:
        """1 c_d + s z R(theta), shape (M, 2): where the agents should end up."""
        return self.centroid[None, :] + self.target_offsets

    @property
    def formation_size(self) -> float:
        """RMS distance of the target slots from the centroid, sqrt(mean_i ||s z_i R||^2)."""
        return float(np.sqrt(np.mean(np.sum(self.target_offsets**2, axis=1))))


@dataclass(frozen=True)
class ControllerGains:
    """Gains of eq. (sc_ind).

    Parameters
    ----------
    alpha : float, optional
        JOR gain alpha > 0 (the paper takes alpha in (0, 1)); default
        ``defaults["controller.alpha"]`` (0.15, the paper's).
    kp : float, optional
        Centroid feedback gain k_p >= 0; default ``defaults["controller.kp"]`` (0.03, the
        paper's). Theorem 1 asks k_p < delta1 delta2 / 2; the exact stable range is much larger,
        see :mod:`hsiopt.swarm.stability`.

    Examples
    --------
    >>> hs.ControllerGains()
    ControllerGains(alpha=0.15, kp=0.03)
    >>> hs.ControllerGains(alpha=np.float32(0.25), kp=0)
    ControllerGains(alpha=0.25, kp=0.0)
    """

    alpha: float | None = None
    kp: float | None = None

    def __post_init__(self):
        values = {"alpha": defaults["controller.alpha"] if self.alpha is None else self.alpha,
                  "kp": defaults["controller.kp"] if self.kp is None else self.kp}
        for name, value in check_params(values, {"alpha": ALPHA, "kp": KP},
                                        prefix="controller gain ").items():
            object.__setattr__(self, name, value)


# --------------------------------------------------------------------------------------- state
@dataclass(frozen=True, eq=False)
class SwarmState:
    """Full controller state X(t) = (p, v, c, q) at step ``step``; each array has shape (M, 2).

    Attributes
    ----------
    positions : ndarray (M, 2)
        p(t), world units.
    velocities : ndarray (M, 2)
        v(t) = p(t+1) - p(t), world units per step.
    centroid_estimates : ndarray (M, 2)
        c(t): agent i's FODAC estimate of the swarm centroid.
    previous_positions : ndarray (M, 2)
        q(t) = p(t-1).
    step : int
        Step counter t (0 at the start of a goal).
    """

    positions: np.ndarray
    velocities: np.ndarray
    centroid_estimates: np.ndarray
    previous_positions: np.ndarray
    step: int = 0

    @property
    def p(self) -> np.ndarray:
        return self.positions

    @property
    def v(self) -> np.ndarray:
        return self.velocities

    @property
    def c(self) -> np.ndarray:
        return self.centroid_estimates

    @property
    def q(self) -> np.ndarray:
        return self.previous_positions

    @property
    def n_agents(self) -> int:
        return self.positions.shape[0]

    def __repr__(self) -> str:
        from hsiopt._repr import short_repr

        return short_repr(self, n_agents=self.n_agents, step=self.step,
                          centroid=self.positions.mean(axis=0))

    def stacked(self) -> np.ndarray:
        """X = [p; v; c; q], shape (4M, 2), the state of eq. (sc_ss)."""
        return np.vstack([self.positions, self.velocities, self.centroid_estimates,
                          self.previous_positions])

    @classmethod
    def from_stacked(cls, stacked: np.ndarray, step: int = 0) -> SwarmState:
        """Inverse of :meth:`stacked`."""
        x = require_finite(stacked, "stacked state", shape=(None, 2))
        if x.shape[0] % 4:
            raise InputError("stacked state must have 4M rows")
        p, v, c, q = np.split(x, 4)
        return cls(p.copy(), v.copy(), c.copy(), q.copy(), int(step))

    def is_finite(self) -> bool:
        return bool(
            np.isfinite(self.positions).all() and np.isfinite(self.velocities).all()
            and np.isfinite(self.centroid_estimates).all()
            and np.isfinite(self.previous_positions).all()
        )


def initial_state(positions, velocities=None, centroid_estimates=None,
                  previous_positions=None) -> SwarmState:
    """The state a goal starts from; by default at rest with the correct estimator start.

    Parameters
    ----------
    positions : array_like, shape (M, 2)
        p(0).
    velocities : array_like, shape (M, 2), optional
        v(0); default zero.
    centroid_estimates : array_like, shape (M, 2), optional
        c(0); default ``c_i(0) = p_i(0)``.
    previous_positions : array_like, shape (M, 2), optional
        q(0); default ``q(0) = p(0)``.

    Notes
    -----
    Only starts with ``sum_i (c_i(0) - q_i(0)) = 0`` reach the commanded centroid (FODAC
    invariant); see :func:`centroid_offset_from_invariant` for the offset any other start gives.
    """
    p = require_finite(positions, "initial positions", shape=(None, 2)).copy()
    if p.shape[0] < 1:
        raise InputError("initial positions must contain at least one agent")
    shape = (p.shape[0], 2)

    def _opt(value, name, default):
        if value is None:
            return default.copy()
        return require_finite(value, name, shape=shape).copy()

    v = _opt(velocities, "initial velocities", np.zeros(shape))
    c = _opt(centroid_estimates, "initial centroid estimates", p)
    q = _opt(previous_positions, "initial previous positions", p)
    return SwarmState(p, v, c, q, 0)


def estimator_invariant(state: SwarmState) -> np.ndarray:
    """kappa = sum_i (c_i - q_i), shape (2,): conserved by every controller step."""
    return np.sum(state.centroid_estimates - state.previous_positions, axis=0)


def centroid_offset_from_invariant(state: SwarmState) -> np.ndarray:
    """Permanent centroid offset predicted by the FODAC invariant, shape (2,).

    At the equilibrium c_i = c_d and p = q, so ``M c_d - sum_i p_i = kappa`` and
    ``mean(p) - c_d = -kappa / M``; the shape itself is still reached (p - s z R is a constant
    translation). Zero for the default start of :func:`initial_state`.
    """
    return -estimator_invariant(state) / state.n_agents


# ------------------------------------------------------------------------- stacked (sc_ss) form
def _check_sizes(graph: DiskGraph, goal: FormationGoal | None, state: SwarmState | None) -> None:
    m = graph.n_agents
    if goal is not None and goal.n_agents != m:
        raise InputError(f"formation has {goal.n_agents} agents but the graph has {m}")
    if state is not None and state.n_agents != m:
        raise InputError(f"swarm state has {state.n_agents} agents but the graph has {m}")


def system_matrix(graph: DiskGraph, gains: ControllerGains) -> sp.csr_matrix:
    """The 4M x 4M matrix A of eq. (sc_ss), built block by block as printed (one coordinate).

    ::

        A = [[ I,                 I,          0,     0    ],
             [ -alpha P - kp I,   -alpha P,   -kp W, kp I ],
             [ I,                 0,          W,     -I   ],
             [ I,                 0,          0,     0    ]]      with P = D^{-1} L.
    """
    m = graph.n_agents
    eye = sp.identity(m, format="csr")
    rw = graph.random_walk_laplacian
    w = graph.metropolis_weights
    a, k = gains.alpha, gains.kp
    blocks = [
        [eye, eye, None, None],
        [-a * rw - k * eye, -a * rw, -k * w, k * eye],
        [eye, None, w, -eye],
        [eye, None, None, None],
    ]
    return sp.bmat(blocks, format="csr")


def forcing_term(graph: DiskGraph, goal: FormationGoal, gains: ControllerGains) -> np.ndarray:
    """F of eq. (sc_ss), shape (4M, 2): ``[0; s alpha P z R + kp 1 c_d; 0; 0]``."""
    _check_sizes(graph, goal, None)
    m = graph.n_agents
    out = np.zeros((4 * m, 2))
    out[m:2 * m] = (gains.alpha * (graph.random_walk_laplacian @ goal.target_offsets)
                    + gains.kp * goal.centroid[None, :])
    return out


def desired_state(goal: FormationGoal) -> np.ndarray:
    """X^d = [Z^d; 0; 1 c_d; Z^d], shape (4M, 2), the fixed point of eq. (sc_ss)."""
    m = goal.n_agents
    zd = goal.target_positions
    return np.vstack([zd, np.zeros((m, 2)), np.repeat(goal.centroid[None, :], m, axis=0), zd])


class StackedController:
    """The stacked sparse controller for one graph, goal and gains (precomputes P, W and F).

    ``step`` costs two sparse products with an (M, 2) block, ``P @ (p + v)`` and ``W @ c``, and
    six vector operations of size 2M.
    """

    def __init__(self, graph: DiskGraph, goal: FormationGoal, gains: ControllerGains):
        _check_sizes(graph, goal, None)
        self.graph = graph
        self.goal = goal
        self.gains = gains
        self._rw = graph.random_walk_laplacian.tocsr()
        self._w_minus_identity = (graph.metropolis_weights
                                  - sp.identity(graph.n_agents, format="csr")).tocsr()
        # constant per goal: s (D^-1 L z R(theta))_i = s (z_i - mean_j z_j) R(theta)
        self._shape_residual = np.ascontiguousarray(self._rw @ goal.target_offsets)

    def step_arrays(self, p, v, c, q):
        """One step on raw arrays; returns new (p, v, c, q) (inputs are not modified).

        The aggregates of :func:`local_rule` for every agent at once: ``D^-1 L (p + v)`` and
        ``(W - I) c``, two sparse products with an (M, 2) block.
        """
        p_next = p + v
        v_next, c_next = local_rule(p, c, q, self._rw @ p_next, self._shape_residual,
                                    self._w_minus_identity @ c, self.goal.centroid, self.gains)
        return p_next, v_next, c_next, p

    def step(self, state: SwarmState) -> SwarmState:
        """X(t+1) = A X(t) + F."""
        p, v, c, q = self.step_arrays(state.positions, state.velocities,
                                      state.centroid_estimates, state.previous_positions)
        return SwarmState(p, v, c, q, state.step + 1)


def step_stacked(state: SwarmState, goal: FormationGoal, gains: ControllerGains,
                 graph: DiskGraph) -> SwarmState:
    """One step of the stacked sparse form (builds a :class:`StackedController`; for loops,
    build it once yourself)."""
    _check_sizes(graph, goal, state)
    return StackedController(graph, goal, gains).step(state)


# ------------------------------------------------------------------------------ local form
def local_rule(position, estimate, previous, jor_residual, shape_residual, consensus,
               centroid, gains: ControllerGains):
    """Eq. (sc_ind), corrected, from the neighbourhood aggregates: the one definition of the rule.

    Every implementation of the controller (stacked, per-agent reference, one process per robot)
    computes the three aggregates below for agent i from what it knows and calls this function.
    The arrays have shape (2,) for one agent or (M, 2) for all agents at once.

    Parameters
    ----------
    position, estimate, previous : ndarray (2,) or (M, 2)
        p_i(t), c_i(t) and q_i(t) = p_i(t-1) (world units).
    jor_residual : ndarray (2,) or (M, 2)
        ``p_i(t+1) - mean_{j in N_i} p_j(t+1)``, i.e. ``(D^-1 L (p + v))_i`` (zero without neighbours).
    shape_residual : ndarray (2,) or (M, 2)
        ``s (z_i - mean_{j in N_i} z_j) R(theta)``, i.e. ``s (D^-1 L z R(theta))_i``.
    consensus : ndarray (2,) or (M, 2)
        ``sum_{j in N_i} w_ij (c_j - c_i)`` with the Metropolis weights
        ``w_ij = 1 / (1 + max(d_i, d_j))``, i.e. ``((W - I) c)_i``.
    centroid : ndarray (2,)
        Commanded centroid c_d.
    gains : ControllerGains

    Returns
    -------
    velocity, estimate : ndarray, the shape of ``position``
        ``v_i(t+1) = -alpha (jor_residual - shape_residual) - k_p (c_i(t+1) - c_d)`` and the
        FODAC estimate ``c_i(t+1) = c_i + consensus + p_i(t) - p_i(t-1)``. (The position update
        is ``p_i(t+1) = p_i + v_i`` and ``q_i(t+1) = p_i``.)
    """
    new_estimate = estimate + consensus
    new_estimate += position
    new_estimate -= previous
    velocity = jor_residual - shape_residual
    velocity *= -gains.alpha
    velocity -= gains.kp * (new_estimate - centroid)
    return velocity, new_estimate


@dataclass(frozen=True)
class AgentMessage:
    """What robot j broadcasts to its neighbours at step t (one message per step).

    Attributes
    ----------
    sender : int
        Index j of the broadcasting robot.
    next_position : ndarray (2,)
        p_j(t+1) = p_j(t) + v_j(t), the position it is moving to.
    slot : ndarray (2,)
        Its formation slot z_j (unscaled, unrotated; every robot knows s, theta and c_d from the
        goal broadcast at the start of the interval).
    centroid_estimate : ndarray (2,)
        c_j(t), its current estimate of the swarm centroid.
    degree : int
        d_j, its number of neighbours (for the Metropolis weight 1 / (1 + max(d_i, d_j))).
    """

    sender: int
    next_position: np.ndarray
    slot: np.ndarray
    centroid_estimate: np.ndarray
    degree: int


def broadcast_messages(state: SwarmState, goal: FormationGoal,
                       graph: DiskGraph) -> list[AgentMessage]:
    """The message every robot sends at this step (robot j only uses its own state)."""
    messages = []
    for j in range(state.n_agents):
        messages.append(AgentMessage(
            sender=j,
            next_position=state.positions[j] + state.velocities[j],
            slot=goal.slots[j].copy(),
            centroid_estimate=state.centroid_estimates[j].copy(),
            degree=int(graph.neighbors(j).size),
        ))
    return messages


def agent_update(own_position, own_velocity, own_estimate, own_previous, own_slot,
                 inbox: list[AgentMessage], goal: FormationGoal, gains: ControllerGains):
    """Robot i's update from its own state and the messages it received (eq. sc_ind, corrected).

    Returns the new (p_i, v_i, c_i, q_i), each shape (2,). The robot's degree is the number of
    messages in its inbox.
    """
    own_position = np.asarray(own_position, dtype=float)
    own_estimate = np.asarray(own_estimate, dtype=float)
    d_i = len(inbox)
    next_position = own_position + own_velocity
    consensus = np.zeros(2)
    for msg in inbox:
        consensus += (msg.centroid_estimate - own_estimate) / (1.0 + max(d_i, msg.degree))
    if d_i:
        jor_residual = next_position - sum(msg.next_position for msg in inbox) / d_i
        mean_slot = sum(msg.slot for msg in inbox) / d_i
        shape_residual = rotate(goal.scale * (own_slot - mean_slot), goal.theta)
    else:
        jor_residual = shape_residual = np.zeros(2)
    new_velocity, new_estimate = local_rule(own_position, own_estimate, own_previous, jor_residual,
                                            shape_residual, consensus, goal.centroid, gains)
    return next_position, new_velocity, new_estimate, own_position.copy()


def step_local(state: SwarmState, goal: FormationGoal, gains: ControllerGains,
               graph: DiskGraph) -> SwarmState:
    """One step of the per-agent reference form: broadcast, then every robot updates locally."""
    _check_sizes(graph, goal, state)
    messages = broadcast_messages(state, goal, graph)
    m = state.n_agents
    p, v, c, q = (np.empty((m, 2)) for _ in range(4))
    for i in range(m):
        inbox = [messages[j] for j in graph.neighbors(i)]
        p[i], v[i], c[i], q[i] = agent_update(
            state.positions[i], state.velocities[i], state.centroid_estimates[i],
            state.previous_positions[i], goal.slots[i], inbox, goal, gains)
    return SwarmState(p, v, c, q, state.step + 1)


# ------------------------------------------------------------------------------- execution
@dataclass(frozen=True, eq=False)
class ExecutionTrace:
    """What :func:`execute_goal` records.

    Attributes
    ----------
    formation_error : ndarray (T+1,)
        e^f(t) = ||p(t) - (1 c_d + s z R(theta))||_F, world units (t = 0..T).
    centroid_error : ndarray (T+1,)
        e^c(t) = ||mean_i p_i(t) - c_d||, world units.
    positions : ndarray (K, M, 2)
        Positions every ``record_every`` steps (and the last step).
    position_steps : ndarray (K,)
        Step index of each recorded position frame.
    edges : ndarray (T,)
        Number of edges of the graph used at each step.
    target : ndarray (M, 2)
        1 c_d + s z R(theta).
    diverged : bool
        True if the run was stopped because the state blew up (``on_divergence="stop"``); the
        arrays then end at the last finite step.
    extra : dict
        Free-form annotations of the caller (hsiopt leaves it empty).
    """

    formation_error: np.ndarray
    centroid_error: np.ndarray
    positions: np.ndarray
    position_steps: np.ndarray
    edges: np.ndarray
    target: np.ndarray
    diverged: bool = False
    extra: dict = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """Number of steps actually run."""
        return int(self.formation_error.size - 1)

    def __repr__(self) -> str:
        from hsiopt._repr import short_repr

        return short_repr(self, steps=self.steps, n_agents=self.target.shape[0],
                          final_formation_error=float(self.formation_error[-1]),
                          final_centroid_error=float(self.centroid_error[-1]),
                          diverged=self.diverged)


def _assumption1_error(graph: DiskGraph, where: str) -> DisconnectedGraphError:
    return DisconnectedGraphError(
        f"communication graph of {where} is disconnected ({graph.n_components} components at "
        f"radius {graph.radius}); Assumption 1 (connectivity) of Theorem 1 fails"
    )


@validate_params({
    "steps": Interval(Integral, 0, "limits.max_controller_steps"),
    "record_every": COUNT,
    "method": Options("stacked", "local"),
    "on_divergence": Options("raise", "stop"),
    "divergence_factor": POSITIVE,
})
def execute_goal(state: SwarmState, goal: FormationGoal, gains: ControllerGains | None = None,
                 steps: int = 100, graph_from: Literal["target", "current"] | DiskGraph = "target",
                 record_every: int = 1, method: Literal["stacked", "local"] = "stacked",
                 allow_disconnected: bool = False,
                 on_divergence: Literal["raise", "stop"] = "raise",
                 divergence_factor: float = 1e6,
                 command_filter=None) -> tuple[SwarmState, ExecutionTrace]:
    """Run the controller for ``steps`` steps towards one goal v^s(l).

    Parameters
    ----------
    state : SwarmState
        Start (usually :func:`initial_state` or the final state of the previous goal).
    goal : FormationGoal
        Target shape, scale, rotation, centroid and radius.
    gains : ControllerGains, optional
        Default ``ControllerGains()`` (``hs.defaults``: alpha = 0.15, k_p = 0.03).
    steps : int
        Number of controller steps T >= 0 (at most ``limits.max_controller_steps``).
    graph_from : "target", "current" or DiskGraph
        ``"target"`` (default): the mode's graph is the nu-disk graph of the target formation,
        fixed for the whole interval (Assumption 2). ``"current"``: rebuilt from p(t) every step
        (the graph may change). A :class:`DiskGraph` is used as given.
    record_every : int
        Keep the positions every this many steps (the last step is always kept).
    method : "stacked" or "local"
        Stacked sparse form (fast) or the per-agent message-passing reference.
    allow_disconnected : bool
        If False (default) a disconnected graph raises :class:`DisconnectedGraphError`
        (Assumption 1); if True the controller runs anyway (agents without neighbours only
        follow the centroid feedback, components drift apart in shape).
    on_divergence : "raise" or "stop"
        What to do when the positions stop being finite or the formation error exceeds
        ``divergence_factor`` times the problem's size (max of 1, the initial error and the
        target's extent): raise :class:`ControllerDivergedError` or stop and return the trace
        so far with ``diverged=True``.
    divergence_factor : float
        See ``on_divergence``.
    command_filter : callable, optional
        ``command_filter(p(t+1), v(t+1), v(t)) -> v(t+1)``, arrays of shape (M, 2): replaces the
        commanded velocity every step before it is used (the hook of a safety filter, e.g.
        :class:`hsiopt.swarm.safety.SafetyFilter`; not part of the paper). The estimator sees
        the motion actually made, so the FODAC invariant is kept.

    Returns
    -------
    final_state : SwarmState
    trace : ExecutionTrace

    Examples
    --------
    >>> fill = hs.fill_polygon([(0, 0), (10, 0), (5, 8)], 50)
    >>> goal = hs.FormationGoal(fill.slots, scale=2.0, theta=0.5, centroid=(20.0, 10.0),
    ...                         radius=3.0)
    >>> final, trace = hs.execute_goal(hs.initial_state(fill.slots), goal, steps=400)
    >>> trace.steps, round(float(trace.formation_error[-1]), 3), trace.diverged
    (400, 1.973, False)
    """
    gains = ControllerGains() if gains is None else gains
    if not isinstance(state, SwarmState):
        raise InputError("state must be a SwarmState (see initial_state)")
    if not isinstance(goal, FormationGoal):
        raise InputError("goal must be a FormationGoal")
    if state.n_agents != goal.n_agents:
        raise InputError(f"swarm has {state.n_agents} agents but the formation has "
                         f"{goal.n_agents}")
    if not state.is_finite():
        raise InputError("swarm state contains NaN or infinite values")
    largest = max(float(np.max(np.abs(a))) for a in (state.positions, state.velocities,
                                                       state.centroid_estimates,
                                                       state.previous_positions))
    if largest > defaults["limits.max_coordinate"]:
        raise InputError(f"swarm state reaches {largest:g}, beyond the supported coordinate range "
                         f"|x|, |y| <= {defaults['limits.max_coordinate']:g}; rescale the units")
    frame_bytes = (steps // record_every + 2) * state.n_agents * 2 * 8
    if frame_bytes > defaults["limits.max_frame_bytes"]:
        raise InputError(f"keeping the positions every {record_every} steps for {steps} steps and "
                         f"{state.n_agents} agents needs {frame_bytes / 1024**3:.1f} GiB "
                         f"(limit {defaults['limits.max_frame_bytes'] / 1024**3:g}); raise record_every")

    target = goal.target_positions
    rebuild = isinstance(graph_from, str) and graph_from == "current"
    if isinstance(graph_from, DiskGraph):
        fixed_graph = graph_from
        _check_sizes(fixed_graph, goal, state)
        if not allow_disconnected and not fixed_graph.is_connected:
            raise _assumption1_error(fixed_graph, "the given graph")
    elif graph_from == "target":
        fixed_graph = disk_graph(target, goal.radius)
        if not allow_disconnected and not fixed_graph.is_connected:
            raise _assumption1_error(fixed_graph, "the target formation")
    elif rebuild:
        fixed_graph = None
    else:
        raise InputError(f"graph_from must be 'target', 'current' or a DiskGraph, "
                         f"got {graph_from!r}")

    def errors(p):
        return (float(np.linalg.norm(p - target)),
                float(np.linalg.norm(p.mean(axis=0) - goal.centroid)))

    ef = np.empty(steps + 1)
    ec = np.empty(steps + 1)
    n_edges = np.zeros(steps, dtype=np.int64)
    ef[0], ec[0] = errors(state.positions)
    size = max(1.0, ef[0], float(np.abs(target).max()))
    limit = divergence_factor * size
    frames, frame_steps = [state.positions.copy()], [0]

    stacked = StackedController(fixed_graph, goal, gains) if fixed_graph is not None else None
    p, v, c, q = (state.positions, state.velocities, state.centroid_estimates,
                  state.previous_positions)
    diverged = False
    last = 0
    for t in range(steps):
        if rebuild:
            graph = disk_graph(p, goal.radius)
            if not allow_disconnected and not graph.is_connected:
                raise _assumption1_error(graph, f"the current positions at step {t}")
        else:
            graph = fixed_graph
        n_edges[t] = graph.n_edges
        if method == "local":
            new = step_local(SwarmState(p, v, c, q, t), goal, gains, graph)
            p_new, v_new, c_new, q_new = new.p, new.v, new.c, new.q
        else:
            ctrl = stacked if not rebuild else StackedController(graph, goal, gains)
            p_new, v_new, c_new, q_new = ctrl.step_arrays(p, v, c, q)
        if command_filter is not None:
            v_new = command_filter(p_new, v_new, v)
        e_f, e_c = errors(p_new)
        if not (math.isfinite(e_f) and e_f <= limit and np.isfinite(v_new).all()
                and np.isfinite(c_new).all()):
            if on_divergence == "raise":
                raise ControllerDivergedError(
                    f"controller diverged at step {t + 1} (formation error {e_f:.3g} > "
                    f"{limit:.3g} or non-finite) with alpha={gains.alpha}, kp={gains.kp}; "
                    "the gains are outside the stable set (see `hsiopt stability`)")
            diverged = True
            break
        p, v, c, q = p_new, v_new, c_new, q_new
        last = t + 1
        ef[last], ec[last] = e_f, e_c
        if last % record_every == 0 or last == steps:
            frames.append(p.copy())
            frame_steps.append(last)
    if diverged and frame_steps[-1] != last:
        frames.append(p.copy())
        frame_steps.append(last)
    final = SwarmState(p.copy(), v.copy(), c.copy(), q.copy(), state.step + last)
    trace = ExecutionTrace(
        formation_error=ef[:last + 1].copy(), centroid_error=ec[:last + 1].copy(),
        positions=np.array(frames), position_steps=np.array(frame_steps, dtype=np.int64),
        edges=n_edges[:last].copy(), target=target, diverged=diverged,
    )
    return final, trace


def converged(trace: ExecutionTrace, goal: FormationGoal, tol: float = 1e-3) -> bool:
    """Convergence test used by ``hsiopt simulate``.

    True iff the run did not diverge and at the last step both the RMS per-agent formation error
    ``e^f / sqrt(M)`` and the centroid error ``e^c`` are at most ``tol`` times the formation size
    (:attr:`FormationGoal.formation_size`; 1 world unit if the formation is a single point).
    """
    if trace.diverged:
        return False
    size = goal.formation_size or 1.0
    m = goal.n_agents
    return bool(trace.formation_error[-1] / math.sqrt(m) <= tol * size
                and trace.centroid_error[-1] <= tol * size)
