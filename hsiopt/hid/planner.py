"""The switching planner (Problem 3): HID trajectory, intermediate formations and operating modes.

Given the current and desired intentions (polygon, scale, rotation, centroid), the planner returns
the intermediate goals ``V^s = {v^s(l) = (z(l), s(l), theta(l), c(l), mu(l))}``, ``l = 1..N``:

1. **Shapes.** The two polygons are put in correspondence (``hsiopt.hid.shapes``: CCW, centred,
   perimeter vertices added to the one with fewer, least-displacement cyclic shift).
2. **HID.** The finite-horizon LQR of ``hsiopt.hid.dynamics`` gives ``h(0..N)``. Every S(l) must be a
   simple polygon; if the best correspondence makes one self-intersect, the next-best shift is
   tried, and :class:`~hsiopt.errors.PolygonError` is raised if none keeps the path simple.
3. **Formations.** Each S(l) is filled with M agents (``hsiopt.hid.formation.fill_polygon``) and the
   slots are assigned to agents by minimum squared travel in the world frame,
   ``min_sigma sum_i ||p_i(l-1) - p_sigma(i)(l)||^2`` with ``p(l) = c(l) + s(l) R(theta(l)) z(l)``
   (hsiopt's choice, the paper does not say; ``assignment="distance"`` minimises the total
   travel instead), so ``z(l)[i]`` is agent i's slot at every step. Exact dense assignment
   (``scipy.optimize.linear_sum_assignment``) up to 500 agents, sparse candidate assignment
   (``scipy.sparse.csgraph.min_weight_full_bipartite_matching``) above (:func:`assign_slots`).
4. **Operating costs.** For every step and mode (radius nu), ``J_nu(l) = J_CON + J_COM`` of the nu-disk
   graph on ``s(l) z(l) R(theta(l))`` (``hsiopt.graphs.costs``); a disconnected graph makes the mode
   infeasible at that step (cost ``+inf``, reported as JSON ``null``).
5. **Modes.**

   - ``"sequential"`` (the paper): the HID trajectory is fixed first, then the DSLQR engine
     (``hsiopt.dslqr``) solves the augmented problem on ``[h^e; 1]`` with
     ``Qbar_nu(k) = blkdiag(Q, Jtilde_nu(k + 1))`` for DSLQR step ``k = 0..N-1`` (the mode chosen at
     step k is the radius used to reach goal ``l = k + 1``). ``Jtilde`` is the operating cost shifted
     per step so the cheapest feasible mode costs 0 (this keeps ``Qbar`` PSD and well scaled and does
     not change the argmin); an infeasible mode gets a finite penalty larger than every feasible
     shifted cost, never ``inf`` or ``NaN``. The chosen modes are checked to be feasible.
   - ``"joint"`` (beyond the paper): the mode sequence may change the *scale* trajectory. Rotation
     and translation do not change pairwise distances, so the operating cost at step l depends on
     the scale and the shape; the joint planner keeps the shape path S(l) (hence z(l)), theta(l) and
     c(l) of the HID and re-optimises the scale path ``s(1..N)`` together with the modes, minimising
     ``J_HID + sum_l min_nu J_nu(l, s(l))`` exactly on a scale grid by dynamic programming (the
     grid contains the sequential plan's scales, so the joint cost is never above the sequential
     one), then polishes the scales with one CasADi QP inside the cells where the chosen graphs do not
     change (``J_nu(l, s)`` is piecewise constant in s: an edge (i, j) exists iff ``s d_ij <= nu``).
     It needs the scale coordinate decoupled from the others in A, B, Q, R, Q_f (true for the
     paper's scalar weights).

The total cost reported is ``J = J_HID + sum_{l=1}^{N} J_{mu(l)}(l)``, the same formula for both
planners, so they can be compared directly.

(About 800 lines: the sequential and joint planners share the cost tables and private helpers;
the slot assignment is in :mod:`hsiopt.hid.assignment`, the multi-radius costs in
:mod:`hsiopt.graphs.operating`.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from numbers import Integral

import numpy as np

from hsiopt._validation import Interval, Options, validate_params
from hsiopt.config import defaults, get_param
from hsiopt.errors import DisconnectedGraphError, InputError, PolygonError, ProblemError, SolverError
from hsiopt.geometry import formation_positions, rotation_matrix  # noqa: F401 - re-exported
from hsiopt.hid.assignment import (  # noqa: F401 - re-exported: planner.assign_slots
    ASSIGNMENT_CANDIDATES,
    DENSE_ASSIGNMENT_AGENTS,
    assign_slots,
    assignment_candidates,
)
from hsiopt.hid.dynamics import HIDState, HIDTrajectory, hid_trajectory
from hsiopt.hid.shapes import PolygonMatch, candidate_matches, first_invalid_polygon
from hsiopt.matrices import square_matrix, weight_matrix

#: From this M on, plan_formation computes the operating costs beside the slot assignments
#: (a second thread; both release the GIL). Measured on 2 cores: 1.31x faster at M = 10 000, 8 %
#: slower at M = 1500 and 0.2 s slower at M = 50 (the threads contend for the GIL).
OVERLAP_AGENTS = 3000

#: Where the mode of an interval is charged: on its target goal (hsiopt) or its start (the paper).
COST_INDICES = ("target", "paper")

__all__ = [
    "PlanStep",
    "Plan",
    "rotation_matrix",
    "operating_costs",
    "assign_slots",
    "intermediate_formations",
    "select_modes",
    "plan_formation",
    "plan_joint_scale",
]


@dataclass(frozen=True)
class PlanStep:
    """One intermediate goal v^s(l) of a plan.

    Attributes
    ----------
    l : int
        Step index, 0 (the current intention) .. N.
    state : HIDState
        Polygon S(l) (centred, drawn units), scale s(l), rotation theta(l) (rad), centroid c(l).
    slots : ndarray, shape (M, 2)
        Agent slots z(l), centred (sum zero), in the units of S; row i is agent i's slot.
    mode : int
        0-based index of the radius used to reach this goal (for l = 0: the cheapest feasible
        mode of the current formation, i.e. the mode the swarm is assumed to start in).
    mode_costs : ndarray, shape (m,)
        J_CON + J_COM of every mode on this formation; ``inf`` where the graph is disconnected.
    outline_offset : ndarray, shape (2,)
        Where the centre of z lies in the polygon's coordinates (see :attr:`outline`).
    """

    l: int
    state: HIDState
    slots: np.ndarray
    mode: int
    mode_costs: np.ndarray
    outline_offset: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __repr__(self) -> str:
        from hsiopt._repr import short_repr

        s = self.state
        return short_repr(self, l=self.l, n_agents=self.slots.shape[0], mode=self.mode,
                          scale=s.scale, theta=s.theta, centroid=s.centroid,
                          n_vertices=s.n_vertices, mode_costs=self.mode_costs)

    @property
    def outline(self) -> np.ndarray:
        """The polygon S(l) placed in the world like the agents, shape (V, 2).

        ``c + s R(theta) (S - offset)`` where ``offset`` is the mean of the fill's raw points in
        the polygon's coordinates (the fill centres z by that mean).
        """
        s = self.state
        return formation_positions(s.vertices - self.outline_offset, s.scale, s.theta, s.centroid)

    @property
    def positions(self) -> np.ndarray:
        """World positions of the agents at this goal, ``c + s R(theta) z``, shape (M, 2)."""
        return formation_positions(self.slots, self.state.scale, self.state.theta,
                                   self.state.centroid)

    @property
    def formation(self) -> np.ndarray:
        """The slots z(l) under their pre-0.2 name (deprecated: use :attr:`slots`)."""
        return self.slots


@dataclass(frozen=True)
class Plan:
    """A plan V^s with its costs.

    Attributes
    ----------
    steps : list of PlanStep, length N + 1
        l = 0..N.
    radii : ndarray, shape (m,)
        Communication radius of every mode.
    kappa : tuple of float
        (kappa1, kappa2, kappa3).
    planner : str
        ``"sequential"`` or ``"joint"``.
    hid_cost : float
        J_HID of the (possibly re-optimised) HID trajectory.
    operating_cost : float
        ``sum_{l=1}^{N} J_{mu(l)}(l)`` (``cost_index="target"``) or the paper's literal
        ``sum_{l=0}^{N-1} J_{mu(l+1)}(l)`` (``"paper"``).
    match : PolygonMatch
        The vertex correspondence used.
    hid : HIDTrajectory
        The sequential HID trajectory (before any joint re-optimisation of the scale).
    details : dict
        Solver details (DSLQR value and method, joint DP grid size, ...).
    cost_index : {"target", "paper"}
        Which formation the mode of each interval is charged on (see :func:`plan_formation`).
    connectivity : {"logdet", "lambda2", "kirchhoff"}
        Connectivity measure of J_CON (``"logdet"`` is the paper's).
    """

    steps: list[PlanStep]
    radii: np.ndarray
    kappa: tuple[float, float, float]
    planner: str
    hid_cost: float
    operating_cost: float
    match: PolygonMatch
    hid: HIDTrajectory
    details: dict = field(default_factory=dict)
    cost_index: str = "target"
    connectivity: str = "logdet"

    @property
    def horizon(self) -> int:
        """N."""
        return len(self.steps) - 1

    @property
    def modes(self) -> np.ndarray:
        """Mode mu(l) for l = 1..N, 0-based, shape (N,)."""
        return np.array([step.mode for step in self.steps[1:]], dtype=int)

    @property
    def cost(self) -> float:
        """Total cost ``J_HID + sum_l J_mu(l)(l)``."""
        return self.hid_cost + self.operating_cost

    @property
    def mode_costs(self) -> np.ndarray:
        """Per-step, per-mode operating costs, shape (N + 1, m); ``inf`` = infeasible."""
        return np.array([step.mode_costs for step in self.steps])

    def switch_steps(self) -> list[tuple[int, int, int]]:
        """Mode changes as ``(l, from_mode, to_mode)`` (0-based modes), including a change at l = 1."""
        out = []
        for before, after in zip(self.steps[:-1], self.steps[1:]):
            if after.mode != before.mode:
                out.append((after.l, before.mode, after.mode))
        return out

    def __repr__(self) -> str:
        from hsiopt._repr import short_repr

        return short_repr(self, planner=self.planner, horizon=self.horizon,
                          n_agents=self.steps[0].slots.shape[0], radii=self.radii,
                          modes=self.modes, cost=self.cost, hid_cost=self.hid_cost,
                          operating_cost=self.operating_cost)

    def to_dict(self) -> dict:
        """The JSON form printed by ``hsiopt plan --json``."""
        steps = []
        for step in self.steps:
            steps.append({
                "l": step.l,
                "scale": step.state.scale,
                "theta_deg": float(np.degrees(step.state.theta)),
                "centroid": step.state.centroid.tolist(),
                "vertices": step.state.vertices.tolist(),
                "mode": int(step.mode),
                "mode_costs": [float(c) if np.isfinite(c) else None for c in step.mode_costs],
            })
        return {
            "planner": self.planner,
            "radii": self.radii.tolist(),
            "steps": steps,
            "modes": self.modes.tolist(),
            "switches": [list(s) for s in self.switch_steps()],
            "cost": self.cost,
            "hid_cost": self.hid_cost,
            "operating_cost": self.operating_cost,
            "cost_index": self.cost_index,
            "connectivity": self.connectivity,
        }


# --------------------------------------------------------------------------- operating costs
def operating_costs(positions, radii, kappa, measure: str = "logdet") -> np.ndarray:
    """J_CON + J_COM of the nu-disk graph on ``positions`` for every radius.

    Parameters
    ----------
    positions : array_like, shape (M, 2)
        Agent positions (world units; only pairwise distances matter).
    radii : array_like, shape (m,)
        Communication radii nu, same units.
    kappa : sequence of 3 floats
        (kappa1, kappa2, kappa3) of eq. (Connectivity cost) and (Communication cost).
    measure : {"logdet", "lambda2", "kirchhoff"}
        Connectivity measure of J_CON; ``"logdet"`` is the paper's (see
        :func:`hsiopt.graphs.costs.connectivity_measure`).

    Returns
    -------
    ndarray, shape (m,)
        Costs; ``inf`` where the graph is disconnected (the mode is infeasible).

    Notes
    -----
    One KD-tree serves all radii; complete graphs use closed forms and dense ones LAPACK's
    Cholesky (:func:`hsiopt.graphs.operating.operating_costs`).
    """
    from hsiopt.graphs.operating import operating_costs as costs_for_radii

    return costs_for_radii(positions, np.asarray(radii, dtype=float).ravel(), kappa, measure=measure)


# --------------------------------------------------------------------------- formations
def intermediate_formations(states, n_agents: int, metric: str = "squared",
                            with_offsets: bool = False):
    """Fill every S(l) with M agents and chain the slot assignments by minimum travel.

    Parameters
    ----------
    states : sequence of HIDState
        h(0..N).
    n_agents : int
        M.
    metric : {"squared", "distance"}
        See :func:`assign_slots`.

    with_offsets : bool
        Also return, per step, the mean of the raw fill points in the polygon's coordinates.

    Returns
    -------
    list of ndarray, shape (M, 2) each
        z(0..N), centred; row i of z(l) is agent i's slot at step l.
    offsets : list of ndarray, shape (2,) each
        Only with ``with_offsets``.
    """
    from hsiopt.hid.formation import fill_polygon

    formations, offsets = [], []
    previous_world = None
    for state in states:
        fill = fill_polygon(state.vertices, n_agents)
        raw = np.asarray(fill.slots, dtype=float) + np.asarray(fill.offset, dtype=float)
        offsets.append(raw.mean(axis=0))
        z = raw - offsets[-1]
        world = formation_positions(z, state.scale, state.theta, state.centroid)
        if previous_world is not None:
            order = assign_slots(previous_world, world, metric)
            z, world = z[order], world[order]
        formations.append(z)
        previous_world = world
    return (formations, offsets) if with_offsets else formations


def _fill_costs(states, n_agents: int, radii, kappa, measure: str) -> np.ndarray:
    """Operating costs, shape (N + 1, m), of every S(l) filled with M agents, before the slot
    assignment (the same positions as ``intermediate_formations``' z(l) * s(l), in fill order)."""
    from hsiopt.hid.formation import fill_polygon

    costs = []
    for state in states:
        fill = fill_polygon(state.vertices, n_agents)
        raw = np.asarray(fill.slots, dtype=float) + np.asarray(fill.offset, dtype=float)
        costs.append(operating_costs((raw - raw.mean(axis=0)) * state.scale, radii, kappa,
                                     measure=measure))
    return np.array(costs)


# --------------------------------------------------------------------------- mode selection
def _dslqr_solve(problem, method: str):
    from hsiopt.dslqr.solve import solve

    return solve(problem, method=method)


def select_modes(hid: HIDTrajectory, costs, A=None, B=None, Q=None, R=None, Qf=None,
                 method: str | None = None) -> tuple[np.ndarray, dict]:
    """The paper's sequential mode selection by the DSLQR engine on ``[h^e; 1]``.

    Parameters
    ----------
    hid : HIDTrajectory
        The fixed HID trajectory (N steps).
    costs : array_like, shape (N, m)
        ``costs[k, i]`` = operating cost of mode i for goal l = k + 1; ``inf`` = infeasible.
    A, B, Q, R, Qf
        The HID matrices (as given to :func:`hsiopt.hid.dynamics.hid_trajectory`; weights
        default to ``hs.defaults["hid.*"]``).
    method : str, optional
        DSLQR method (default ``defaults["planner.dslqr_method"]``, ``"pruned"``: with eps = 0
        it is exact, and here the cheap dominance screen removes almost every matrix because
        modes differ only in the constant coordinate; ``"exact"``, ``"brute"``, ``"miqp"``).

    Returns
    -------
    modes : ndarray of int, shape (N,)
        mu(1..N), 0-based.
    details : dict
        ``dslqr_value``, ``dslqr_method``, ``penalty``, ``state_mismatch`` (max deviation of the
        DSLQR state trajectory from the HID's, a consistency check).

    Raises
    ------
    DisconnectedGraphError
        At some step no radius gives a connected graph.
    SolverError
        The DSLQR engine returned an infeasible mode.
    """
    from hsiopt.dslqr.problem import Mode, SwitchedLQRProblem

    costs = np.asarray(costs, dtype=float)
    N, m = costs.shape
    if N != hid.horizon:
        raise ProblemError(f"costs have {N} steps, the HID trajectory {hid.horizon}")
    if np.any(np.isnan(costs)):
        raise ProblemError("operating costs contain NaN")
    feasible = np.isfinite(costs)
    for k in range(N):
        if not feasible[k].any():
            raise DisconnectedGraphError(
                f"no communication radius connects the formation at step l = {k + 1} "
                "(Assumption 1); add a larger radius"
            )
    best = np.where(feasible, costs, np.inf).min(axis=1, keepdims=True)
    shifted = np.where(feasible, costs - best, 0.0)
    penalty = max(1.0, 10.0 * float(shifted.max()))
    shifted = np.where(feasible, shifted, penalty)

    Q, R, Qf = (get_param("hid", name, value) for name, value in (("Q", Q), ("R", R), ("Qf", Qf)))
    method = get_param("planner", "dslqr_method", method)
    x0 = hid.lqr.states[0]
    n = x0.shape[0]
    A_h = np.eye(n) if A is None else square_matrix(A, n, "A")
    B_h = np.eye(n) if B is None else square_matrix(B, n, "B")
    Q_h = weight_matrix(Q, n, "Q")
    R_h = weight_matrix(R, n, "R", definite=True)
    Qf_h = weight_matrix(Qf, n, "Qf")
    A_bar = np.zeros((n + 1, n + 1))
    A_bar[:n, :n] = A_h
    A_bar[n, n] = 1.0
    B_bar = np.vstack([B_h, np.zeros((1, B_h.shape[1]))])
    Qf_bar = np.zeros((n + 1, n + 1))
    Qf_bar[:n, :n] = Qf_h
    modes = []
    for i in range(m):
        Q_steps = np.zeros((N, n + 1, n + 1))
        Q_steps[:, :n, :n] = Q_h
        Q_steps[:, n, n] = shifted[:, i]
        modes.append(Mode(A=A_bar, B=B_bar, Q=Q_steps, R=R_h))
    problem = SwitchedLQRProblem(modes, Qf_bar, N, np.append(x0, 1.0))
    solution = _dslqr_solve(problem, method)
    chosen = np.asarray(solution.modes, dtype=int).ravel()
    if chosen.shape != (N,) or np.any(~feasible[np.arange(N), chosen]):
        _check_cost_resolution(x0, Q_h, Qf_h, N, penalty)
        raise SolverError(f"the DSLQR engine chose an infeasible mode sequence {chosen.tolist()}")
    states = np.asarray(solution.states, dtype=float)
    mismatch = float(np.max(np.abs(states[:, :n] - hid.lqr.states))) if states.shape == (
        N + 1, n + 1) else float("nan")
    details = {
        "dslqr_method": method,
        "dslqr_value": float(solution.value),
        "penalty": penalty,
        "state_mismatch": mismatch,
    }
    return chosen, details


def _check_cost_resolution(x0, Q, Qf, horizon: int, penalty: float) -> None:
    """Raise :class:`ProblemError` if the HID state is so large that, in double precision, its
    quadratic cost swamps the differences between the modes' operating costs (then the DSLQR
    engine cannot tell the modes apart, and may pick an infeasible one)."""
    size = np.abs(np.asarray(x0, dtype=float))
    with np.errstate(over="ignore", invalid="ignore"):
        cost_scale = float(size @ (np.abs(Qf) + horizon * np.abs(Q)) @ size)
    resolution = np.finfo(float).eps * cost_scale
    if not resolution < 1e-3 * penalty:
        raise ProblemError(
            f"the planner cannot resolve the modes' costs: the HID state (centroids, scales) "
            f"reaches {float(np.max(size)):.3g}, so its quadratic cost (~{cost_scale:.3g}) swamps "
            f"the differences between the modes' costs (~{penalty:.3g}) in double precision; "
            "keep centroids and scales nearer the origin (translate the scene or change units)")


# --------------------------------------------------------------------------- the planner
def _hid_with_valid_shapes(current: HIDState, desired: HIDState, horizon, Q, R, Qf, A, B,
                           hid_method):
    failures = []
    for match in candidate_matches(current.vertices, desired.vertices):
        start = HIDState(match.source, current.scale, current.theta, current.centroid)
        goal = HIDState(match.target, desired.scale, desired.theta, desired.centroid)
        hid = hid_trajectory(start, goal, horizon, Q=Q, R=R, Qf=Qf, A=A, B=B, method=hid_method)
        bad = first_invalid_polygon([h.vertices for h in hid.states])
        if bad is None:
            return match, hid, failures
        failures.append((match.shift, bad))
    shift, (index, reason) = failures[0]
    raise PolygonError(
        f"every vertex correspondence makes an intermediate HID shape invalid "
        f"(best shift {shift}: S({index}) {reason}); draw shapes that are closer, or change Q/R"
    )


@validate_params({
    "n_agents": Interval(Integral, 2, None),
    "horizon": Interval(Integral, 1, "limits.max_plan_horizon"),
    "planner": [Options("sequential", "joint"), None],
    "hid_method": Options("riccati", "casadi"),
    "dslqr_method": [Options("brute", "exact", "pruned", "miqp"), None],
    "assignment": [Options("squared", "distance"), None],
    "scale_grid": [Interval(Integral, 2, "limits.max_scale_grid"), None],
    "cost_index": [Options(*COST_INDICES), None],
    "connectivity": [Options("logdet", "lambda2", "kirchhoff"), None],
})
def plan_formation(
    current: HIDState,
    desired: HIDState,
    n_agents: int,
    horizon: int,
    radii,
    kappa=None,
    Q=None,
    R=None,
    Qf=None,
    A=None,
    B=None,
    planner: str | None = None,
    hid_method: str = "riccati",
    dslqr_method: str | None = None,
    assignment: str | None = None,
    scale_grid: int | None = None,
    cost_index: str | None = None,
    connectivity: str | None = None,
) -> Plan:
    """Plan the intermediate goals V^s from the current to the desired intention.

    Parameters
    ----------
    current, desired : HIDState
        Intentions; vertices in drawn units, any orientation and vertex count, theta in radians.
        The desired rotation is taken modulo 2 pi so that the HID turns the shorter way
        (``theta^d - theta(0)`` in ``[-pi, pi)``).
    n_agents : int
        M.
    horizon : int
        N.
    radii : array_like, shape (m,)
        Communication radius of each mode (world units).
    kappa : sequence of 3 floats, optional
        (kappa1, kappa2, kappa3); default ``defaults["costs.kappa"]`` (the paper's).
    Q, R, Qf, A, B
        HID weights and matrices (scalars mean multiples of I); the weights default to
        ``hs.defaults["hid.*"]`` (the paper's 1, 100, 1500), A and B to I.
    planner : {"sequential", "joint"}, optional
        See the module docstring. This and the options below default to
        ``hs.defaults["planner.*"]``.
    hid_method : {"riccati", "casadi"}
        HID solver.
    dslqr_method : str
        Method of the DSLQR engine for the sequential mode selection.
    assignment : {"squared", "distance"}
        Slot assignment metric (:func:`assign_slots`; default ``"squared"``).
    scale_grid : int
        Number of uniform scale grid points per step of the joint planner's DP.
    cost_index : {"target", "paper"}
        Where the mode mu(l) that moves the swarm from goal l - 1 to goal l is charged.
        ``"target"`` (hsiopt's default): on goal l, ``sum_{l=1}^{N} J_{mu(l)}(l)`` -- the graph
        the controller uses with ``graph_from="target"``. ``"paper"``: the paper's literal sum
        ``sum_{l=0}^{N-1} J_{nu(l)}(l)``, i.e. on the formation l - 1 the interval starts from.
    connectivity : {"logdet", "lambda2", "kirchhoff"}
        Connectivity measure of J_CON (:func:`hsiopt.graphs.costs.connectivity_measure`);
        ``"logdet"`` is the paper's ``-kappa1 log det(kappa2 G)``.

    Returns
    -------
    Plan
    """
    kappa = get_param("costs", "kappa", kappa)
    Q, R, Qf = (get_param("hid", name, value) for name, value in (("Q", Q), ("R", R), ("Qf", Qf)))
    planner, dslqr_method, assignment, scale_grid, cost_index, connectivity = (
        get_param("planner", name, value) for name, value in (
            ("planner", planner), ("dslqr_method", dslqr_method), ("assignment", assignment),
            ("scale_grid", scale_grid), ("cost_index", cost_index),
            ("connectivity", connectivity)))
    if planner == "joint" and n_agents > defaults["limits.max_joint_agents"]:
        raise InputError(f"the joint planner evaluates up to {defaults['limits.max_joint_agents']} "
                         f"agents, got {n_agents}; use the sequential planner")
    radii = np.asarray(radii, dtype=float).ravel()
    if radii.size < 1 or not np.all(np.isfinite(radii)) or np.any(radii <= 0):
        raise InputError("radii must be a non-empty list of finite positive numbers")
    kappa = tuple(float(k) for k in kappa)
    if len(kappa) != 3 or not all(np.isfinite(kappa)) or any(k <= 0 for k in kappa):
        raise InputError("kappa must be three finite positive numbers [k1, k2, k3]")

    # rotate the shorter way: a rotation is defined modulo 2 pi
    turn = (desired.theta - current.theta + np.pi) % (2 * np.pi) - np.pi
    desired = HIDState(desired.vertices, desired.scale, current.theta + turn, desired.centroid)
    match, hid, _ = _hid_with_valid_shapes(current, desired, horizon, Q, R, Qf, A, B, hid_method)
    for l, state in enumerate(hid.states):
        if state.scale <= 0:
            raise ProblemError(
                f"the HID drives the scale to {state.scale:.3g} <= 0 at step l = {l}; "
                "change the HID matrices A, B or the weights"
            )
    if n_agents >= OVERLAP_AGENTS:
        from concurrent.futures import ThreadPoolExecutor

        # The costs depend only on each formation's set of positions, not on which agent takes
        # which slot, so for large plans they are computed on the fills beside the slot
        # assignments (LAPACK and LAPMOD release the GIL: at M = 10 000 the 8 assignments, 14 s,
        # run beside 37 s of costs; the whole plan 51 s -> 39 s on 2 cores at load 1).
        with ThreadPoolExecutor(max_workers=1) as pool:
            pending = pool.submit(_fill_costs, hid.states, int(n_agents), radii, kappa,
                                  connectivity)
            formations, offsets = intermediate_formations(hid.states, int(n_agents), assignment,
                                                          with_offsets=True)
            costs = pending.result()
    else:  # smaller plans: two threads only contend for the GIL (+0.2 s at M = 50, +8 % at 1500)
        formations, offsets = intermediate_formations(hid.states, int(n_agents), assignment,
                                                      with_offsets=True)
        costs = np.array([operating_costs(z * state.scale, radii, kappa, measure=connectivity)
                          for state, z in zip(hid.states, formations)])
    stage = _charged(costs, cost_index)
    modes, details = select_modes(hid, stage, A=A, B=B, Q=Q, R=R, Qf=Qf, method=dslqr_method)
    details["sequential_modes"] = modes.tolist()
    details["sequential_cost"] = hid.value + float(np.sum(stage[np.arange(len(stage)), modes]))
    states = list(hid.states)
    hid_cost = hid.value
    if planner == "joint":
        joint = plan_joint_scale(hid, formations, radii, kappa, A=A, B=B, Q=Q, R=R, Qf=Qf,
                                 grid=scale_grid, cost_index=cost_index, measure=connectivity)
        states = [HIDState(h.vertices, s, h.theta, h.centroid) for h, s in zip(hid.states,
                                                                                 joint["scales"])]
        costs = np.array([
            operating_costs(z * state.scale, radii, kappa, measure=connectivity)
            for state, z in zip(states, formations)
        ])
        stage = _charged(costs, cost_index)
        modes = _cheapest(stage)
        hid_cost = hid.value - joint["sequential_scale_hid_cost"] + joint["scale_hid_cost"]
        details.update({k: v for k, v in joint.items() if k not in ("scales", "grids")})
    operating = float(np.sum(stage[np.arange(len(stage)), modes]))
    if not np.isfinite(operating):
        raise SolverError("the plan uses an infeasible mode")
    start_costs = costs[0]
    start_mode = int(np.argmin(start_costs)) if np.isfinite(start_costs).any() else int(modes[0])
    steps = [PlanStep(0, states[0], formations[0], start_mode, costs[0], offsets[0])]
    for l in range(1, len(states)):
        steps.append(PlanStep(l, states[l], formations[l], int(modes[l - 1]), costs[l],
                              offsets[l]))
    return Plan(steps=steps, radii=radii, kappa=kappa, planner=planner, hid_cost=float(hid_cost),
                operating_cost=operating, match=match, hid=hid, details=details,
                cost_index=cost_index, connectivity=connectivity)


# ``hs.defaults["limits.max_joint_agents"]`` (1000): largest M of the joint planner; it evaluates
# one graph per scale cell, step and radius (up to ``scale_grid`` x N x m dense factorizations),
# which beyond this takes many minutes.



def _charged(costs, cost_index: str) -> np.ndarray:
    """Rows of the (N + 1, m) cost table charged to the modes mu(1..N), shape (N, m).

    ``"target"``: row k + 1 (goal l = k + 1) for mode mu(k + 1); ``"paper"``: row k (the formation
    the interval starts from), the paper's ``sum_{l=0}^{N-1}``.
    """
    return costs[1:] if cost_index == "target" else costs[:-1]


def _cheapest(costs) -> np.ndarray:
    costs = np.asarray(costs, dtype=float)
    for k in range(costs.shape[0]):
        if not np.isfinite(costs[k]).any():
            raise DisconnectedGraphError(
                f"no communication radius connects the formation at step l = {k + 1} (Assumption 1)"
            )
    return np.argmin(np.where(np.isfinite(costs), costs, np.inf), axis=1).astype(int)


# --------------------------------------------------------------------------- joint planner
def _scale_coefficients(n, index, A, B, Q, R, Qf):
    mats = {}
    for name, value, kind in (("A", A, "system"), ("B", B, "system"), ("Q", Q, "weight"),
                              ("R", R, "weight"), ("Qf", Qf, "weight")):
        if value is None:
            mat = np.eye(n)
        elif kind == "system":
            mat = square_matrix(value, n, name)
        else:
            mat = weight_matrix(value, n, name, definite=(name == "R"))
        off = np.delete(mat[index], index), np.delete(mat[:, index], index)
        if np.any(off[0] != 0) or np.any(off[1] != 0):
            raise ProblemError(
                f"the joint planner needs the scale decoupled from the other HID coordinates, "
                f"but {name} couples it"
            )
        mats[name] = float(mat[index, index])
    if mats["B"] == 0:
        raise ProblemError("the joint planner needs B to act on the scale (B[s, s] != 0)")
    return mats


def plan_joint_scale(hid: HIDTrajectory, formations, radii, kappa, A=None, B=None, Q=None, R=None,
                     Qf=None, grid: int | None = None, polish: bool = True,
                     cost_index: str = "target", measure: str = "logdet") -> dict:
    """Re-optimise the scale path jointly with the modes (dynamic programming on a scale grid).

    Model: the shape path S(l) (so z(l)), theta(l) and c(l) stay as in ``hid``; the scale error
    ``e(l) = s(l) - s^d`` follows ``e(l+1) = a e(l) + b u(l)`` with the scale entries of A, B and
    costs ``q e^2 + r u^2`` (``q_f e(N)^2`` at the end), plus ``C_l(s) = min_nu J_nu(l, s)`` for
    l = 1..N, where ``J_nu(l, s)`` is the operating cost on ``s z(l)``. The DP is exact on a grid
    per step made of ``grid`` uniform points between the smallest and largest scale of the HID
    path, the HID's own s(l), and s^d. A CasADi QP then moves each s(l) inside its cell (the scale
    interval on which the chosen graph has the same edges), which can only lower the cost.
    With ``cost_index="paper"`` the operating costs are charged on l = 0..N-1 instead (see
    :func:`plan_formation`); ``measure`` is the connectivity measure of J_CON.

    Returns
    -------
    dict
        ``scales`` (N + 1,), ``scale_hid_cost``, ``sequential_scale_hid_cost``, ``dp_value``
        (optimal value of the DP on the grid), ``dp_scales`` (its path), ``grids`` (list of the
        per-step grids), ``grid_points``, ``polished`` (bool: the QP improved the DP path).
    """
    from scipy.spatial.distance import pdist

    Q, R, Qf = (get_param("hid", name, value) for name, value in (("Q", Q), ("R", R), ("Qf", Qf)))
    grid = get_param("planner", "scale_grid", grid)
    N = hid.horizon
    V = hid.states[0].n_vertices
    n = 2 * V + 4
    index = 2 * V
    c = _scale_coefficients(n, index, A, B, Q, R, Qf)
    a, b, q, r, qf = c["A"], c["B"], c["Q"], c["R"], c["Qf"]
    target = hid.desired.scale
    seq_scales = np.array([h.scale for h in hid.states])
    lo, hi = float(seq_scales.min()), float(seq_scales.max())
    lo, hi = min(lo, target), max(hi, target)
    if hi - lo < 1e-12:
        hi = lo + 1.0
    grids = [np.array([seq_scales[0]])]
    for l in range(1, N + 1):
        points = np.concatenate([np.linspace(lo, hi, grid), [seq_scales[l], target]])
        points = np.unique(points[points > 0])
        grids.append(points)
    charged = range(1, N + 1) if cost_index == "target" else range(0, N)
    stage = [np.zeros(len(g)) for g in grids]
    for l in charged:
        stage[l] = _min_cost_on_grid(formations[l], grids[l], radii, kappa, measure)

    def scale_cost(e):
        return q * e * e

    # backward DP: value[l][j] = best cost-to-go from grid point j at step l (incl. stage l costs)
    value = [None] * (N + 1)
    choice = [None] * (N + 1)
    eN = grids[N] - target
    value[N] = qf * eN * eN + stage[N]
    for l in range(N - 1, -1, -1):
        e_now = grids[l] - target
        e_next = grids[l + 1] - target
        u = (e_next[None, :] - a * e_now[:, None]) / b
        total = r * u * u + value[l + 1][None, :]
        j = np.argmin(total, axis=1)
        choice[l] = j
        value[l] = scale_cost(e_now) + stage[l] + total[np.arange(len(e_now)), j]
    path_index = [0]
    for l in range(N):
        path_index.append(int(choice[l][path_index[-1]]))
    scales = np.array([grids[l][path_index[l]] for l in range(N + 1)])
    dp_value = float(value[0][0])

    def hid_scale_cost(path):
        e = path - target
        u = (e[1:] - a * e[:-1]) / b
        return float(q * np.sum(e[:-1] ** 2) + r * np.sum(u ** 2) + qf * e[-1] ** 2)

    polished = False
    if polish:
        bounds = []
        for l in range(1, N + 1):
            s = scales[l]
            if l not in charged:  # the last scale carries no operating cost
                bounds.append((min(1e-9, s), np.inf))
                continue
            costs_here = operating_costs(formations[l] * s, radii, kappa, measure)
            mode = int(np.argmin(costs_here))
            t = np.asarray(radii[mode]) / pdist(formations[l])
            below = t[t < s * (1 - 1e-12)]
            above = t[t >= s * (1 - 1e-12)]
            lower = float(below.max()) * (1 + 1e-9) if below.size else 1e-9
            upper = float(above.min()) * (1 - 1e-9) if above.size else np.inf
            bounds.append((min(lower, s), max(upper, s)))
        try:
            candidate = _polish_scales(scales[0], target, bounds, a, b, q, r, qf)
        except SolverError:
            candidate = None
        if candidate is not None:
            new_stage = sum(operating_costs(formations[l] * candidate[l], radii, kappa,
                                            measure).min() for l in charged)
            old_stage = sum(stage[l][path_index[l]] for l in charged)
            if hid_scale_cost(candidate) + new_stage <= hid_scale_cost(scales) + old_stage:
                scales = candidate
                polished = True
    return {
        "scales": scales,
        "scale_hid_cost": hid_scale_cost(scales),
        "sequential_scale_hid_cost": hid_scale_cost(seq_scales),
        "dp_value": dp_value,
        "dp_scales": np.array([grids[l][path_index[l]] for l in range(N + 1)]),
        "grids": grids,
        "grid_points": int(sum(len(g) for g in grids)),
        "polished": polished,
    }


def _min_cost_on_grid(z, scales, radii, kappa, measure: str = "logdet") -> np.ndarray:
    """``min_nu J_nu`` on ``s z`` for every s, evaluating each distinct graph once.

    The nu-disk graph on ``s z`` is determined by how many pairwise distances of z are
    ``<= nu / s``, so grid points with the same count for a radius share its cost.
    """
    from scipy.spatial.distance import pdist

    distances = np.sort(pdist(z))
    best = np.full(len(scales), np.inf)
    for nu in radii:
        counts = np.searchsorted(distances, nu / np.asarray(scales), side="right")
        cache: dict[int, float] = {}
        for j, (s, k) in enumerate(zip(scales, counts)):
            if k not in cache:
                cache[int(k)] = float(operating_costs(z * s, [nu], kappa, measure)[0])
            best[j] = min(best[j], cache[int(k)])
    return best


def _polish_scales(s0, target, bounds, a, b, q, r, qf) -> np.ndarray:
    """Box-constrained scale QP (CasADi conic) with the operating cost fixed per cell."""
    import casadi as ca

    N = len(bounds)
    opti = ca.Opti("conic")
    e = opti.variable(N + 1)
    opti.subject_to(e[0] == s0 - target)
    cost = 0
    for l in range(N):
        u = (e[l + 1] - a * e[l]) / b
        cost = cost + q * e[l] ** 2 + r * u ** 2
        low, high = bounds[l]
        opti.subject_to(e[l + 1] >= low - target)
        if np.isfinite(high):
            opti.subject_to(e[l + 1] <= high - target)
    cost = cost + qf * e[N] ** 2
    opti.minimize(cost)
    opti.solver("qrqp", {"print_iter": False, "print_header": False, "print_info": False,
                         "error_on_fail": False})
    try:
        sol = opti.solve()
    except RuntimeError as exc:
        raise SolverError(f"joint scale QP failed: {str(exc).splitlines()[0]}") from None
    if not sol.stats().get("success", False):
        raise SolverError("joint scale QP did not converge")
    return np.asarray(sol.value(e), dtype=float).ravel() + target
