"""The coordinator of a swarm run: it publishes the goals v^s(l) in turn and observes the agents.

The coordinator is the interpreter's end of the paper's Fig. 1: it holds the plan (a
:class:`SwarmPlan`: the goals, the gains, the start positions), answers each agent's JOIN with its
INIT, publishes goal l + 1 once every live agent has finished goal l, and records every STATE
message, so that it can report the same traces ``hsiopt run`` reports. It takes no part in the
control loop: the agents exchange their states among themselves.

It also decides who is *lost*: an agent not heard for ``lost_after`` seconds (default ``(K + 1)
deadline + 1 s``) while it still owes a step of the current goal. An agent that has reported the
goal's last step is silent because it waits for the next goal, not lost: its silence counts from
the moment that goal is published (so agents that finish early never look lost while slower ones
catch up, e.g. after one worker's CPU stall). A lost agent holds its last position in the traces;
the run goes on without it. If it comes back (restarted with the same id, it sends JOIN again) the
coordinator answers with a *resume* INIT -- the position where it was last seen, v = 0 and a
restarted estimator c = q = p -- and publishes the current goal again, so it rejoins at the current
goal.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hsiopt.config import defaults
from hsiopt.errors import FileFormatError, InputError
from hsiopt.swarm.controller import ControllerDivergedError, ControllerGains, FormationGoal
from hsiopt.swarm.transport import SwarmError, SwarmKeys, Transport
from hsiopt.swarm.transport import payload as wire

__all__ = ["SWARM_PLAN_FORMAT_VERSION", "Coordinator", "SwarmPlan", "SwarmTrace", "load_swarm_plan"]

SWARM_PLAN_FORMAT_VERSION = 1
# The largest (steps + 1) x agents the coordinator records (two float arrays of that many points):
# ``hs.defaults["limits.max_recorded_points"]``.


@dataclass(frozen=True, eq=False)
class SwarmPlan:
    """What a coordinator executes: the goals in order, the gains and where the agents start.

    Attributes
    ----------
    goals : list of FormationGoal
        v^s(1..N): slots z(l) (M, 2), s(l), theta(l), c(l) and the radius nu of the mode mu(l).
    modes : list of int
        mu(l), 0-based (for the record).
    initial_positions : ndarray (M, 2)
        p(0); the estimator starts at c(0) = q(0) = p(0).
    gains : ControllerGains
    steps_per_goal : int
        T, controller steps per goal.
    record_every : int
        Keep the positions every this many steps in the result.
    graph : {"target", "range"}
        The neighbour rule the goals ask for (see :mod:`hsiopt.swarm.agent`).
    meta : dict
        The scenario and the plan summary it came from (written to the result as they are).
    """

    goals: list
    modes: list
    initial_positions: np.ndarray
    gains: ControllerGains
    steps_per_goal: int
    record_every: int = 10
    graph: str = "target"
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        if not self.goals:
            raise InputError("a swarm plan needs at least one goal")
        m = self.goals[0].n_agents
        if any(g.n_agents != m for g in self.goals):
            raise InputError("every goal of a swarm plan must have the same number of agents")
        if len(self.modes) != len(self.goals):
            raise InputError("a swarm plan needs one mode per goal")
        p0 = np.asarray(self.initial_positions, dtype=float)
        if p0.shape != (m, 2) or not np.isfinite(p0).all():
            raise InputError(f"initial positions must be finite with shape ({m}, 2)")
        for name in ("steps_per_goal", "record_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise InputError(f"{name} must be an integer >= 1, got {value!r}")
        if self.graph not in wire.GRAPH_MODES:
            raise InputError(f"graph must be one of {wire.GRAPH_MODES}, got {self.graph!r}")
        points = (self.horizon * self.steps_per_goal + 1) * m
        if points > defaults["limits.max_recorded_points"]:
            raise InputError(f"{self.horizon * self.steps_per_goal} steps x {m} agents is more than "
                             f"the coordinator records ({defaults['limits.max_recorded_points']} points)")

    @property
    def n_agents(self) -> int:
        return self.goals[0].n_agents

    @property
    def horizon(self) -> int:
        """N, the number of goals."""
        return len(self.goals)

    @property
    def total_steps(self) -> int:
        """N T."""
        return self.horizon * self.steps_per_goal

    def to_dict(self) -> dict:
        """The JSON form (``kind: hsiopt-swarm-plan``, inverse of :meth:`from_dict`)."""
        return {
            "format_version": SWARM_PLAN_FORMAT_VERSION,
            "kind": "hsiopt-swarm-plan",
            "alpha": self.gains.alpha,
            "kp": self.gains.kp,
            "steps_per_goal": int(self.steps_per_goal),
            "record_every": int(self.record_every),
            "graph": self.graph,
            "initial_positions": np.asarray(self.initial_positions).tolist(),
            "goals": [{"l": l, "mode": int(mode), "radius": g.radius, "scale": g.scale,
                       "theta": g.theta, "centroid": g.centroid.tolist(), "slots": g.slots.tolist()}
                      for l, (g, mode) in enumerate(zip(self.goals, self.modes), start=1)],
            "meta": self.meta,
        }

    @classmethod
    def from_dict(cls, data, source: str = "swarm plan") -> SwarmPlan:
        """Validate and build a plan from its JSON form."""
        if not isinstance(data, dict) or data.get("kind") != "hsiopt-swarm-plan":
            raise FileFormatError(f"{source}: not an hsiopt swarm plan (kind 'hsiopt-swarm-plan')")
        if data.get("format_version") != SWARM_PLAN_FORMAT_VERSION:
            raise FileFormatError(f"{source}: swarm plan format_version {data.get('format_version')!r}"
                                  f", this hsiopt reads {SWARM_PLAN_FORMAT_VERSION}")
        try:
            goals, modes = [], []
            for k, item in enumerate(data["goals"], start=1):
                if item.get("l") != k:
                    raise InputError(f"goals must be numbered 1..N in order (goal {k})")
                goals.append(FormationGoal(slots=item["slots"], scale=item["scale"],
                                           theta=item["theta"], centroid=item["centroid"],
                                           radius=item["radius"]))
                mode = item.get("mode", 0)
                if isinstance(mode, bool) or not isinstance(mode, int) or mode < 0:
                    raise InputError(f"goal {k}: mode must be an integer >= 0")
                modes.append(mode)
            gains = ControllerGains(alpha=data["alpha"], kp=data["kp"])
            return cls(goals=goals, modes=modes, initial_positions=data["initial_positions"],
                       gains=gains, steps_per_goal=data["steps_per_goal"],
                       record_every=data.get("record_every", 10), graph=data.get("graph", "target"),
                       meta=data.get("meta") or {})
        except (KeyError, TypeError, AttributeError) as exc:
            raise FileFormatError(f"{source}: malformed swarm plan ({type(exc).__name__}: {exc})") \
                from None
        except (InputError, ValueError) as exc:
            raise FileFormatError(f"{source}: {exc}") from None


def load_swarm_plan(path) -> SwarmPlan:
    """Read a swarm plan JSON file (written by ``hsiopt swarm launch --save-plan``)."""
    from hsiopt.io import load_json

    return SwarmPlan.from_dict(load_json(path, "swarm plan"), source=str(path))


@dataclass(frozen=True, eq=False)
class SwarmTrace:
    """What the coordinator observed.

    Attributes
    ----------
    positions : ndarray (N T + 1, M, 2)
        p(t) of every agent at every step (a lost agent holds its last position).
    reported : ndarray of bool (N T + 1, M)
        Whether agent i itself reported p_i(t) (False where it was lost and held).
    agents : dict
        Agent id -> the statistics it sent at the end (missing for agents that never did).
    lost : list of int
        Agents not heard at the end of the run.
    events : list of dict
        ``{"agent", "event": "lost" | "rejoined" | "joined", "step", "time_s"}`` in order.
    malformed : int
        Messages the coordinator could not decode (dropped).
    wall_time : float
        Seconds from goal 1 to the end of the last goal.
    """

    positions: np.ndarray
    reported: np.ndarray
    agents: dict
    lost: list
    events: list
    malformed: int
    wall_time: float


class Coordinator:
    """Publish the goals of ``plan`` on ``transport`` and observe the agents of ``swarm``.

    Parameters
    ----------
    transport : Transport
    swarm : str
    plan : SwarmPlan
    deadline, max_misses : float, int
        The agents' round deadline (s) and K, to judge when an agent is lost.
    lost_after : float, optional
        Seconds without a message after which an agent counts as lost; default
        ``(max_misses + 1) deadline + 1``.
    join_timeout : float
        Seconds to wait for all M agents to JOIN before giving up (:class:`SwarmError`).
    stats_timeout : float
        Seconds to wait for the agents' statistics at the end.
    on_status : callable, optional
        ``on_status(goal, step)`` after every heartbeat (progress display, tests).
    join_watch : callable, optional
        Called while waiting for the agents to join; a non-empty string it returns ends the wait
        with :class:`SwarmError` (``launch`` uses it to notice a worker that died at start-up).
    """

    def __init__(self, transport: Transport, swarm: str, plan: SwarmPlan, deadline: float = 0.25,
                 max_misses: int = 3, lost_after: float | None = None, join_timeout: float = 60.0,
                 stats_timeout: float = 10.0, heartbeat: float = 0.2,
                 on_status: Callable[[int, int], None] | None = None,
                 join_watch: Callable[[], str | None] | None = None):
        self.transport = transport
        self.keys = SwarmKeys(swarm)
        self.plan = plan
        self.lost_after = ((max_misses + 1) * deadline + 1.0) if lost_after is None else lost_after
        self.join_timeout = float(join_timeout)
        self.stats_timeout = float(stats_timeout)
        self.heartbeat = float(heartbeat)
        self.on_status = on_status
        self.join_watch = join_watch
        self._queue: deque = deque()
        self._wake = threading.Event()

    # -- messages ----------------------------------------------------------------------------
    def _on_message(self, key: str, payload: bytes) -> None:
        self._queue.append((key, payload))
        self._wake.set()

    def _event(self, agent: int, event: str, step: int) -> None:
        self.events.append({"agent": int(agent), "event": event, "step": int(step),
                            "time_s": round(time.monotonic() - self._t0, 4)})

    def _send_init(self, agent: int, resume: bool) -> None:
        if resume:
            seen = self._latest_position(agent)
            step = int(self.last_step.max()) + 1
            payload = wire.encode_init(agent, step, True, seen, (0.0, 0.0), seen, seen)
        else:
            p0 = self.plan.initial_positions[agent]
            payload = wire.encode_init(agent, 0, False, p0, (0.0, 0.0), p0, p0)
        self.transport.publish(self.keys.init(agent), payload)

    def _latest_position(self, agent: int) -> np.ndarray:
        """Where ``agent`` is (or stopped): p(t + 1) of its newest message, else p(0)."""
        t = self.last_step[agent]
        return self.plan.initial_positions[agent] if t < 0 else self.next_positions[t, agent]

    def _drain(self, now: float) -> None:
        m = self.plan.n_agents
        while self._queue:
            key, data = self._queue.popleft()
            agent = self.keys.agent_of(key)
            try:
                if agent is None or agent >= m:
                    raise wire.PayloadError(f"message from an unknown agent on {key!r}")
                kind = wire.message_kind(data)
                if key.endswith("/state"):
                    self._on_state(wire.decode_state(data), agent, now)
                elif kind == wire.KIND_JOIN:
                    self._on_join(wire.decode_join(data)[0], agent)
                elif kind == wire.KIND_STATS:
                    sender, stats = wire.decode_stats(data)
                    if sender != agent:
                        raise wire.PayloadError("stats for another agent")
                    self.agents[agent] = stats
                else:
                    raise wire.PayloadError(f"unexpected message kind {kind} on {key!r}")
            except wire.PayloadError:
                self.malformed += 1

    def _on_state(self, msg: wire.StateMessage, agent: int, now: float) -> None:
        if msg.sender != agent:
            raise wire.PayloadError("state message sender does not match its key")
        t = msg.step
        if t >= self.plan.total_steps:
            raise wire.PayloadError(f"state message for step {t} beyond the plan")
        self.positions[t, agent] = msg.position
        self.next_positions[t, agent] = msg.next_position
        self.reported[t, agent] = True
        self.last_heard[agent] = now
        if t > self.last_step[agent]:
            self.last_step[agent] = t
        if agent in self.lost:
            self.lost.discard(agent)
            self._resuming.discard(agent)
            self._event(agent, "rejoined", t)

    def _on_join(self, sender: int, agent: int) -> None:
        if sender != agent:
            raise wire.PayloadError("join for another agent")
        if not self._started:
            if agent not in self.joined:
                self.joined.add(agent)
                self._event(agent, "joined", 0)
            self._send_init(agent, resume=False)
        elif agent in self.lost or agent in self._resuming:
            self._resuming.add(agent)
            self._send_init(agent, resume=True)
            self._publish_goal(self._current)
        elif self.last_step[agent] < 0:
            self._send_init(agent, resume=False)  # a late duplicate JOIN before its first state

    def _publish_goal(self, l: int) -> None:
        goal, plan = self.plan.goals[l - 1], self.plan
        start = (l - 1) * plan.steps_per_goal
        snapshot = np.array([self._position_at(start, j) for j in range(plan.n_agents)])
        message = wire.GoalMessage(
            goal=l, start_step=start, steps=plan.steps_per_goal, graph=plan.graph,
            mode=int(plan.modes[l - 1]), scale=goal.scale, theta=goal.theta,
            centroid=goal.centroid, radius=goal.radius, alpha=plan.gains.alpha, kp=plan.gains.kp,
            slots=goal.slots, positions=snapshot)
        self.transport.publish(self.keys.goal, wire.encode_goal(message))

    def _position_at(self, t: int, agent: int) -> np.ndarray:
        if t == 0:
            return self.plan.initial_positions[agent]
        if self.reported[t - 1, agent]:
            return self.next_positions[t - 1, agent]
        return self._latest_position(agent)

    def _status(self, phase: int) -> None:
        step = int(self.last_step.max()) if self.last_step.size else 0
        self.transport.publish(self.keys.status, wire.encode_status(phase, self._current, max(step, 0)))
        if self.on_status is not None:
            self.on_status(self._current, step)

    # -- run ---------------------------------------------------------------------------------
    def run(self) -> SwarmTrace:
        """Join, publish every goal in turn, collect the statistics; returns the trace.

        Raises
        ------
        SwarmError
            Agents never joined within ``join_timeout``, or every agent was lost.
        ControllerDivergedError
            The observed formation error blew up (gains outside the stable set).
        """
        m, total = self.plan.n_agents, self.plan.total_steps
        self.positions = np.full((total + 1, m, 2), np.nan)
        self.next_positions = np.full((total, m, 2), np.nan)
        self.reported = np.zeros((total + 1, m), dtype=bool)
        self.last_step = np.full(m, -1, dtype=np.int64)
        self.last_heard = np.zeros(m)
        self.joined: set[int] = set()
        self.lost: set[int] = set()
        self._resuming: set[int] = set()
        self.agents: dict[int, dict] = {}
        self.events: list[dict] = []
        self.malformed = 0
        self._started = False
        self._current = 0
        self._t0 = time.monotonic()
        self.transport.subscribe(self.keys.all_states, self._on_message)
        self.transport.subscribe(self.keys.all_agent_status, self._on_message)
        try:
            self._join_all()
            started = time.monotonic()
            self._execute()
            wall = time.monotonic() - started
            self._finish(wire.PHASE_DONE)
        except BaseException:
            self._status(wire.PHASE_ABORTED)
            raise
        return SwarmTrace(positions=self._filled_positions(), reported=self.reported,
                          agents=self.agents, lost=sorted(self.lost), events=self.events,
                          malformed=self.malformed, wall_time=wall)

    def _join_all(self) -> None:
        m = self.plan.n_agents
        deadline = time.monotonic() + self.join_timeout
        while len(self.joined) < m:
            self._wake.clear()
            self._drain(time.monotonic())
            if len(self.joined) >= m:
                break
            problem = self.join_watch() if self.join_watch is not None else None
            if problem:
                raise SwarmError(f"swarm {self.keys.swarm!r}: {problem}")
            if time.monotonic() > deadline:
                missing = sorted(set(range(m)) - self.joined)
                shown = ", ".join(map(str, missing[:10])) + (" ..." if len(missing) > 10 else "")
                raise SwarmError(f"swarm {self.keys.swarm!r}: {len(missing)} of {m} agents never "
                                 f"joined within {self.join_timeout:g} s (agents {shown})")
            self._wake.wait(min(0.1, max(0.0, deadline - time.monotonic())))
        self._started = True
        self.last_heard[:] = time.monotonic()

    def _execute(self) -> None:
        plan, steps = self.plan, self.plan.steps_per_goal
        next_beat = 0.0
        for l in range(1, plan.horizon + 1):
            self._current = l
            self._publish_goal(l)
            end = l * steps
            # who finished goal l - 1 has waited silently for this goal: its silence starts now
            self.last_heard[self.last_step >= end - steps - 1] = time.monotonic()
            while True:
                self._wake.clear()
                now = time.monotonic()
                self._drain(now)
                # silent while owing a step of goal l (one that has reported the goal's last step
                # is waiting for the next goal, however long the others take)
                quiet = (now - self.last_heard > self.lost_after) & (self.last_step < end - 1)
                for agent in np.flatnonzero(quiet):
                    if agent not in self.lost:
                        self.lost.add(int(agent))
                        self._event(agent, "lost", self.last_step[agent])
                live = [j for j in range(plan.n_agents) if j not in self.lost]
                if not live:
                    raise SwarmError(f"swarm {self.keys.swarm!r}: every agent is lost (nothing heard "
                                     f"for {self.lost_after:g} s) at goal {l}")
                if all(self.last_step[j] >= end - 1 for j in live):
                    break
                if now >= next_beat:
                    self._status(wire.PHASE_RUNNING)
                    next_beat = now + self.heartbeat
                self._wake.wait(min(self.heartbeat, 0.05))
            self._check_divergence(l)

    def _check_divergence(self, l: int, factor: float = 1e6) -> None:
        t = l * self.plan.steps_per_goal
        goal = self.plan.goals[l - 1]
        p = np.array([self._position_at(t, j) for j in range(self.plan.n_agents)])
        error = float(np.linalg.norm(p - goal.target_positions))
        p0 = self.plan.initial_positions
        size = max(1.0, float(np.linalg.norm(p0 - self.plan.goals[0].target_positions)),
                   float(np.abs(goal.target_positions).max()))
        if not (math.isfinite(error) and error <= factor * size):
            raise ControllerDivergedError(
                f"the swarm diverged by the end of goal {l} (formation error {error:.3g}) with "
                f"alpha={self.plan.gains.alpha}, kp={self.plan.gains.kp}; the gains are outside "
                "the stable set (see `hsiopt stability`)")

    def _finish(self, phase: int) -> None:
        deadline = time.monotonic() + self.stats_timeout
        while True:
            self._status(phase)
            self._wake.clear()
            self._drain(time.monotonic())
            expected = [j for j in range(self.plan.n_agents) if j not in self.lost]
            if all(j in self.agents for j in expected) or time.monotonic() > deadline:
                return
            self._wake.wait(self.heartbeat)

    def _filled_positions(self) -> np.ndarray:
        """p(t) for t = 0..N T: reported positions, the last p(t+1) at t = N T, held otherwise."""
        p = self.positions.copy()
        total = self.plan.total_steps
        last = self.reported[total - 1]
        p[total, last] = self.next_positions[total - 1, last]
        p[0] = np.where(np.isnan(p[0]), self.plan.initial_positions, p[0])
        for t in range(1, total + 1):
            gap = np.isnan(p[t, :, 0])
            if gap.any():
                known = gap & self.reported[t - 1]
                p[t, known] = self.next_positions[t - 1, known]
                held = gap & ~self.reported[t - 1]
                p[t, held] = p[t - 1, held]
        return p
