"""The interpreter: intention -> formation z^d -> plan V^s -> execution by the swarm controller.

The paper's Fig. 1 at its three time scales: the human's intention (tau_h), the planner's
intermediate goals v^s(l), l = 1..N (tau_int), and the controller steps t (tau_s). :func:`interpret`
runs the whole chain on a :class:`hsiopt.scenario.Scenario`; :func:`execute_plan` runs only the
execution of a given plan.

The loop of Fig. 1 closes with two more pieces (used by the GUI, :mod:`hsiopt.gui`):
:class:`PlanExecution` runs a plan step by step from the swarm's *actual* state (any positions,
velocities and estimates, the agents assigned to the plan's slots by least travel), so a window
can animate it and interrupt it; :func:`fit_swarm_shape` turns the swarm's positions back into an
intention (polygon S, scale s, rotation theta, centroid c) that the next plan starts from.

Execution of goal l: the controller (``hsiopt.swarm.controller.execute_goal``) drives the swarm from
where the previous goal left it toward ``c(l) + s(l) R(theta(l)) z(l)`` for ``steps_per_goal``
steps, on the graph of mode mu(l) (radius ``radii[mu(l)]``, built from the target formation by
default). Time t runs over the whole execution, ``t = 0 .. N T``: ``formation_error[t]`` and
``centroid_error[t]`` are the paper's e^f_l(t) and e^c_l(t) against the goal being executed at t
(at t = 0 against goal 1), ``mode[t]`` / ``goal[t]`` are the mode and goal index used for the step
t -> t + 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from numbers import Integral

import numpy as np

from hsiopt._validation import ALPHA, COUNT, KP, Interval, Options, validate_params
from hsiopt.config import get_param
from hsiopt.errors import InputError
from hsiopt.shape_fit import ShapeFit, fit_swarm_shape  # noqa: F401 - re-exported (closed loop)

__all__ = [
    "RUN_FORMAT_VERSION",
    "ExecutionResult",
    "PlanExecution",
    "ShapeFit",
    "execute_plan",
    "fit_swarm_shape",
    "interpret",
    "run_record",
]

RUN_FORMAT_VERSION = 1


@dataclass(frozen=True)
class ExecutionResult:
    """Traces of executing a plan.

    Attributes
    ----------
    time : ndarray of int, shape (N T + 1,)
        Controller step t.
    formation_error : ndarray, shape (N T + 1,)
        e^f(t) = ||p(t) - (1 c(l) + s(l) z(l) R(theta(l)))||_F for the goal l in force at t (world units).
    centroid_error : ndarray, shape (N T + 1,)
        e^c(t) = ||mean p(t) - c(l)|| (world units).
    mode : ndarray of int, shape (N T,)
        0-based mode used for the step t -> t + 1.
    goal : ndarray of int, shape (N T,)
        Goal index l (1..N) executed during the step t -> t + 1.
    positions : ndarray, shape (K, M, 2)
        Agent positions at the steps ``position_steps``.
    position_steps : ndarray of int, shape (K,)
        Steps at which positions were recorded (every ``record_every`` steps, every goal's end,
        and t = 0).
    goal_end_errors : ndarray, shape (N, 2)
        (e^f, e^c) at the end of each goal.
    steps_per_goal : int
        Controller steps T per goal.
    final_positions : ndarray, shape (M, 2)
        p at the end, world units.
    details : dict
        Extra facts of the run (``PlanExecution``: the agent -> row ``order``).
    """

    time: np.ndarray
    formation_error: np.ndarray
    centroid_error: np.ndarray
    mode: np.ndarray
    goal: np.ndarray
    positions: np.ndarray
    position_steps: np.ndarray
    goal_end_errors: np.ndarray
    steps_per_goal: int
    final_positions: np.ndarray
    details: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        from hsiopt._repr import short_repr

        return short_repr(self, steps=int(self.time[-1]), n_goals=self.goal_end_errors.shape[0],
                          n_agents=self.final_positions.shape[0],
                          steps_per_goal=self.steps_per_goal,
                          final_formation_error=float(self.formation_error[-1]),
                          final_centroid_error=float(self.centroid_error[-1]))

    def summary(self) -> dict:
        """Final errors and per-goal end errors (for the CLI); the safety metrics if filtered."""
        out = {
            "steps": int(self.time[-1]),
            "final_formation_error": float(self.formation_error[-1]),
            "final_centroid_error": float(self.centroid_error[-1]),
            "goal_end_formation_error": self.goal_end_errors[:, 0].tolist(),
            "goal_end_centroid_error": self.goal_end_errors[:, 1].tolist(),
        }
        if "safety" in self.details:
            out["safety"] = self.details["safety"]
        return out

    def to_dict(self) -> dict:
        """JSON-ready traces (arrays as lists)."""
        return {
            "steps_per_goal": self.steps_per_goal,
            "time": self.time.tolist(),
            "formation_error": self.formation_error.tolist(),
            "centroid_error": self.centroid_error.tolist(),
            "mode": self.mode.tolist(),
            "goal": self.goal.tolist(),
            "position_steps": self.position_steps.tolist(),
            "positions": self.positions.tolist(),
            "goal_end_errors": self.goal_end_errors.tolist(),
        }


#: The execution options and their constraints (one declaration for every entry point).
_EXECUTION_CONSTRAINTS = {
    "alpha": [ALPHA, None],
    "kp": [KP, None],
    "steps_per_goal": [Interval(Integral, 1, "limits.max_controller_steps"), None],
    "record_every": [COUNT, None],
    "graph_from": [Options("target", "current"), None],
}


def _execution_options(alpha, kp, steps_per_goal, record_every, graph_from) -> dict:
    """The options with None replaced by ``hs.defaults['controller.*']``."""
    return {name: get_param("controller", name, value) for name, value in (
        ("alpha", alpha), ("kp", kp), ("steps_per_goal", steps_per_goal),
        ("record_every", record_every), ("graph_from", graph_from))}


@validate_params(_EXECUTION_CONSTRAINTS)
def execute_plan(plan, alpha: float | None = None, kp: float | None = None,
                 steps_per_goal: int | None = None, record_every: int | None = None,
                 initial_positions=None, graph_from: str | None = None,
                 safety=None) -> ExecutionResult:
    """Execute every goal v^s(1..N) of ``plan`` with the distributed controller.

    :meth:`hsiopt.scenario.Scenario.execute` runs a plan with the scenario's own options.

    Parameters
    ----------
    plan : hsiopt.hid.planner.Plan
        The plan V^s.
    alpha, kp : float, optional
        Controller gains (JOR gain alpha, centroid gain k_p); default ``hs.defaults`` (the
        paper's 0.15 and 0.03).
    steps_per_goal : int, optional
        Controller steps T per goal; default ``defaults["controller.steps_per_goal"]`` (150).
    record_every : int, optional
        Keep positions every this many steps; default ``defaults["controller.record_every"]``.
    initial_positions : array_like, shape (M, 2), optional
        p(0); default the current formation ``plan.steps[0].positions`` (agent i in slot z(0)[i]).
        The centroid estimator starts at c_i(0) = p_i(0), q(0) = p(0).
    graph_from : {"target", "current"}, optional
        Graph of each mode from the target formation (the default) or rebuilt from p(t) each step.
    safety : hsiopt.swarm.safety.SafetyConfig, optional
        Run every step through the collision-avoidance filter (ours, not the paper's; see
        :class:`PlanExecution`); ``details["safety"]`` holds the run's safety metrics.

    Returns
    -------
    ExecutionResult

    Examples
    --------
    >>> scenario = hs.load_scenario("examples/scenario_small.json")  # doctest: +SKIP
    >>> result = hs.execute_plan(scenario.plan(), steps_per_goal=20)  # doctest: +SKIP
    """
    from hsiopt.io import require_finite
    from hsiopt.swarm.controller import initial_state

    options = _execution_options(alpha, kp, steps_per_goal, record_every, graph_from)
    p0 = plan.steps[0].positions if initial_positions is None else initial_positions
    p0 = require_finite(p0, "initial positions", (plan.steps[0].slots.shape[0], 2))
    # agent i starts in slot z(0)[i] (no re-assignment), as the plan's rows are numbered
    execution = PlanExecution(plan, initial_state(p0), assignment=None, safety=safety, **options)
    result = execution.run()
    return replace(result, details={k: v for k, v in result.details.items() if k == "safety"})


def interpret(scenario):
    """Plan and execute a scenario: intention -> z^d -> V^s -> controller traces.

    Parameters
    ----------
    scenario : hsiopt.scenario.Scenario

    Returns
    -------
    plan : hsiopt.hid.planner.Plan
    result : ExecutionResult
    """
    plan = scenario.plan()
    return plan, scenario.execute(plan)


def run_record(scenario, plan, result) -> dict:
    """The JSON document ``hsiopt run --out`` writes (format_version, scenario, plan, traces)."""
    return {
        "format_version": RUN_FORMAT_VERSION,
        "kind": "hsiopt-run",
        "scenario": scenario.to_dict(),
        "plan": plan.to_dict(),
        "execution": result.to_dict(),
        "summary": result.summary(),
    }


# --------------------------------------------------------------------------- the closed loop
class PlanExecution:
    """Execute a plan step by step from the swarm's actual state (the loop of Fig. 1).

    :func:`execute_plan` runs a whole plan at once from the plan's own start formation. A person
    steering a swarm needs more: the swarm is wherever the last command left it (or half-way
    through it, when a new command interrupts), and a window shows it moving. This class keeps
    the controller state between calls of :meth:`advance`, so execution can be animated, stopped
    and replaced by a new plan that starts from the same :class:`~hsiopt.swarm.controller.SwarmState`.

    Agents and slots: the plan's row ``k`` is a chain of slots z(0)[k] -> z(1)[k] -> ... (the
    planner assigns them by least travel). The swarm's agents are matched to the rows of the
    start formation ``plan.steps[0].positions`` by least travel as well
    (:func:`hsiopt.hid.planner.assign_slots`), so agent i follows row ``order[i]``. When the swarm
    is exactly on the start formation (the default), ``order`` is the identity and the run is the
    one :func:`execute_plan` makes, step for step.

    Parameters
    ----------
    plan : hsiopt.hid.planner.Plan
    state : SwarmState or array_like of shape (M, 2), optional
        The swarm now (positions alone mean at rest with the estimator started right,
        :func:`~hsiopt.swarm.controller.initial_state`). Default: at rest on the plan's start
        formation.
    alpha, kp : float, optional
        Controller gains; default ``hs.defaults`` (the paper's 0.15 and 0.03).
    steps_per_goal : int, optional
        Controller steps T per goal; default ``defaults["controller.steps_per_goal"]``.
    graph_from : {"target", "current"}, optional
        Graph of each mode from the goal's target formation (default) or from p(t) each step.
    record_every : int, optional
        Keep positions every this many steps of a goal (and at every goal's end).
    assignment : {"distance", "squared"} or None
        Metric of the agent -> row assignment; None keeps agent i on row i (what
        :func:`execute_plan` does with its ``initial_positions``).
    safety : hsiopt.swarm.safety.SafetyConfig, optional
        Collision avoidance (ours, not the paper's): every commanded velocity passes through
        :class:`hsiopt.swarm.safety.SafetyFilter`. The start and every goal's target formation
        are checked first (:class:`~hsiopt.swarm.safety.SafetyInfeasibleError` if agents are
        closer than d_safe); :meth:`result` reports the metrics in ``details["safety"]``.

    Attributes
    ----------
    order : ndarray of int, shape (M,)
        Agent i follows the plan's row ``order[i]``.
    state : SwarmState
        The controller state now.
    t : int
        Controller steps done, ``0 .. total_steps``.
    """

    @validate_params({**_EXECUTION_CONSTRAINTS,
                      "assignment": [Options("distance", "squared"), None]})
    def __init__(self, plan, state=None, alpha: float | None = None, kp: float | None = None,
                 steps_per_goal: int | None = None, graph_from: str | None = None,
                 record_every: int | None = None, assignment: str | None = "distance",
                 safety=None):
        from hsiopt.hid.planner import assign_slots
        from hsiopt.swarm.controller import ControllerGains, SwarmState, initial_state

        options = _execution_options(alpha, kp, steps_per_goal, record_every, graph_from)
        self.plan = plan
        self.gains = ControllerGains(alpha=options["alpha"], kp=options["kp"])
        self.steps_per_goal = options["steps_per_goal"]
        self.record_every = options["record_every"]
        self.graph_from = options["graph_from"]
        start = plan.steps[0].positions
        if state is None:
            state = initial_state(start)
        elif not isinstance(state, SwarmState):
            from hsiopt.io import require_finite

            state = initial_state(require_finite(state, "swarm positions", (start.shape[0], 2)))
        if state.positions.shape != start.shape:
            raise InputError(f"the swarm has {state.positions.shape[0]} agents but the plan "
                             f"{start.shape[0]}")
        if assignment is None or np.array_equal(state.positions, start):
            self.order = np.arange(start.shape[0])
        else:
            self.order = assign_slots(state.positions, start, assignment)
        self.state = state
        self.t = 0
        self.safety_filter = self._safety_filter(safety)
        self._fe = [float(np.linalg.norm(state.positions - self._goal(0).target_positions))]
        self._ce = [float(np.linalg.norm(state.positions.mean(axis=0) - plan.steps[1].state.centroid))]
        self._frames, self._frame_steps = [state.positions.copy()], [0]
        self._ends: list[tuple[float, float]] = []
        self._cached: tuple[int, object, object] | None = None
        self._stepper: tuple | None = None

    def __repr__(self) -> str:
        from hsiopt._repr import short_repr

        return short_repr(self, t=self.t, total_steps=self.total_steps, goal=self.goal_index,
                          mode=self.mode, alpha=self.gains.alpha, kp=self.gains.kp,
                          steps_per_goal=self.steps_per_goal, done=self.done)

    # ------------------------------------------------------------------ where we are
    @property
    def total_steps(self) -> int:
        """N T."""
        return self.plan.horizon * self.steps_per_goal

    @property
    def done(self) -> bool:
        """Every goal has been executed."""
        return self.t >= self.total_steps

    @property
    def goal_index(self) -> int:
        """Goal l (1..N) executed by the next step (N once done)."""
        return min(self.t // self.steps_per_goal, self.plan.horizon - 1) + 1

    @property
    def mode(self) -> int:
        """0-based mode mu(l) of that goal."""
        return int(self.plan.steps[self.goal_index].mode)

    @property
    def radius(self) -> float:
        """Communication radius of that mode (world units)."""
        return float(self.plan.radii[self.mode])

    @property
    def positions(self) -> np.ndarray:
        """p(t), shape (M, 2)."""
        return self.state.positions

    @property
    def formation_error(self) -> np.ndarray:
        """e^f(0..t) against the goal in force at each step (world units)."""
        return np.asarray(self._fe)

    @property
    def centroid_error(self) -> np.ndarray:
        """e^c(0..t) (world units)."""
        return np.asarray(self._ce)

    @property
    def graph(self):
        """The communication graph the controller uses now (:class:`~hsiopt.graphs.disk.DiskGraph`):
        the mode's disk graph of the goal's target formation, or of p(t) with
        ``graph_from="current"``."""
        from hsiopt.graphs.disk import disk_graph

        _, graph = self._goal_and_graph(self.goal_index - 1)
        return disk_graph(self.positions, self.radius) if isinstance(graph, str) else graph

    def slots(self, l: int) -> np.ndarray:
        """Agent i's slot in goal l, in the agents' order: ``z(l)[order]``, shape (M, 2)."""
        return self.plan.steps[l].formation[self.order]

    def target_positions(self, l: int | None = None) -> np.ndarray:
        """World positions ``c(l) + s(l) R(theta(l)) z(l)`` in the agents' order (default: the goal
        in force)."""
        return self._goal((self.goal_index if l is None else l) - 1).target_positions

    def current_shape(self, tolerance: float = 0.5) -> ShapeFit:
        """The swarm's shape now, fitted against the goal in force (:func:`fit_swarm_shape`)."""
        step = self.plan.steps[self.goal_index if self.t > 0 else 0]
        slots = self.slots(step.l)
        polygon = step.state.vertices - step.outline_offset
        return fit_swarm_shape(self.state.positions, slots=slots, polygon=polygon,
                               tolerance=tolerance)

    # ------------------------------------------------------------------ stepping
    def _goal(self, k: int):
        """FormationGoal of goal l = k + 1, agents' order."""
        from hsiopt.swarm.controller import FormationGoal

        step = self.plan.steps[k + 1]
        return FormationGoal(slots=self.slots(step.l), scale=step.state.scale,
                             theta=step.state.theta, centroid=step.state.centroid,
                             radius=float(self.plan.radii[step.mode]))

    def _goal_and_graph(self, k: int):
        if self._cached is None or self._cached[0] != k:
            from hsiopt.graphs.disk import disk_graph

            goal = self._goal(k)
            graph = (disk_graph(goal.target_positions, goal.radius)
                     if self.graph_from == "target" else "current")
            self._cached = (k, goal, graph)
        return self._cached[1], self._cached[2]

    def _controller(self, k: int):
        """The goal's StackedController (built and checked once per goal, with the graph of the
        target formation); None for ``graph_from="current"``."""
        goal, graph = self._goal_and_graph(k)
        if isinstance(graph, str):
            return None
        if self._stepper is None or self._stepper[0] != k:
            from hsiopt.swarm.controller import StackedController, execute_goal

            # zero steps: every check execute_goal makes (sizes, finite state, Assumption 1)
            execute_goal(self.state, goal, self.gains, steps=0, graph_from=graph)
            target = goal.target_positions
            size = max(1.0, self._fe[-1] if self.t % self.steps_per_goal else
                       float(np.linalg.norm(self.state.positions - target)),
                       float(np.abs(target).max()))
            self._stepper = (k, StackedController(graph, goal, self.gains), target, goal.centroid,
                             1e6 * size)
        return self._stepper

    def advance(self, steps: int) -> int:
        """Run up to ``steps`` controller steps (crossing goals as needed); returns the steps run.

        The arithmetic is :func:`~hsiopt.swarm.controller.execute_goal` 's (one
        :class:`~hsiopt.swarm.controller.StackedController` per goal, kept between calls, so a
        call costs its steps and nothing more). Raises
        :class:`hsiopt.errors.DisconnectedGraphError` if a mode's graph is disconnected and
        :class:`~hsiopt.swarm.controller.ControllerDivergedError` if the state blows up.
        """
        from hsiopt.swarm.controller import ControllerDivergedError, SwarmState, execute_goal

        if isinstance(steps, bool) or int(steps) != steps or steps < 0:
            raise InputError(f"steps must be an integer >= 0, got {steps!r}")
        left, ran = int(steps), 0
        T, every = self.steps_per_goal, self.record_every
        while left > 0 and not self.done:
            k, local = divmod(self.t, T)
            chunk = min(left, T - local, every - local % every)
            stepper = self._controller(k)
            if stepper is None:  # graph rebuilt from p(t) every step
                goal, graph = self._goal_and_graph(k)
                self.state, trace = execute_goal(self.state, goal, self.gains, steps=chunk,
                                                 graph_from=graph, record_every=chunk,
                                                 command_filter=self.safety_filter)
                self._fe.extend(trace.formation_error[1:].tolist())
                self._ce.extend(trace.centroid_error[1:].tolist())
            else:
                _, ctrl, target, centroid, limit = stepper
                st = self.state
                p, v, c, q = st.positions, st.velocities, st.centroid_estimates, st.previous_positions
                for i in range(chunk):
                    p_new, v_new, c_new, q_new = ctrl.step_arrays(p, v, c, q)
                    if self.safety_filter is not None:
                        v_new = self.safety_filter(p_new, v_new, v)
                    e_f = float(np.linalg.norm(p_new - target))
                    e_c = float(np.linalg.norm(p_new.mean(axis=0) - centroid))
                    if not (math.isfinite(e_f) and e_f <= limit and np.isfinite(v_new).all()
                            and np.isfinite(c_new).all()):
                        raise ControllerDivergedError(
                            f"controller diverged at step {local + i + 1} of goal {k + 1} "
                            f"(formation error {e_f:.3g} > {limit:.3g} or non-finite) with "
                            f"alpha={self.gains.alpha}, kp={self.gains.kp}; the gains are outside "
                            "the stable set (see `hsiopt stability`)")
                    p, v, c, q = p_new, v_new, c_new, q_new
                    self._fe.append(e_f)
                    self._ce.append(e_c)
                self.state = SwarmState(p, v, c, q, st.step + chunk)
            self.t += chunk
            left -= chunk
            ran += chunk
            local += chunk
            if local % every == 0 or local == T:
                self._frames.append(self.state.positions.copy())
                self._frame_steps.append(self.t)
            if local == T:
                self._ends.append((self._fe[-1], self._ce[-1]))
        return ran

    def run(self) -> ExecutionResult:
        """Execute what is left and return :meth:`result`."""
        self.advance(self.total_steps - self.t)
        return self.result()

    def result(self) -> ExecutionResult:
        """The traces so far, as :func:`execute_plan` returns them (positions in agent order)."""
        T = self.steps_per_goal
        goals = np.repeat(np.arange(1, self.plan.horizon + 1), T)[:self.t]
        modes = np.array([self.plan.steps[l].mode for l in goals], dtype=int)
        return ExecutionResult(
            time=np.arange(self.t + 1),
            formation_error=np.asarray(self._fe, dtype=float),
            centroid_error=np.asarray(self._ce, dtype=float),
            mode=modes,
            goal=goals.astype(int),
            positions=np.asarray(self._frames, dtype=float),
            position_steps=np.asarray(self._frame_steps, dtype=int),
            goal_end_errors=np.asarray(self._ends, dtype=float).reshape(-1, 2),
            steps_per_goal=T,
            final_positions=np.asarray(self.state.positions, dtype=float).copy(),
            details={"order": self.order.tolist(),
                     **({} if self.safety_filter is None else
                        {"safety": self.safety_filter.report()})},
        )

    def _safety_filter(self, safety):
        """The run's :class:`~hsiopt.swarm.safety.SafetyFilter`, after checking start and targets."""
        if safety is None:
            return None
        from hsiopt.swarm.safety import SafetyConfig, SafetyFilter

        if not isinstance(safety, SafetyConfig):
            raise InputError("safety must be a SafetyConfig")
        guard = SafetyFilter(safety)
        guard.check_start(self.state.positions, self.state.velocities)
        for l in range(1, self.plan.horizon + 1):
            guard.check_targets(self.target_positions(l), f"goal l = {l}")
        return guard
