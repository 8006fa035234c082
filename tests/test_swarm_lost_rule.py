"""The coordinator's *lost* rule on a fake clock: silence counts only while an agent owes a step.

The agents here are the test itself, speaking the wire protocol over the in-process bus, and the
coordinator's clock is a fake one that only the test moves. So what is checked does not depend on
how the threads are scheduled: an agent that finished a goal early and waits silently for the
next one is not lost, however long (in fake seconds) a slower agent takes to catch up (before the
fix it was, which turned a worker's CPU stall into spurious "lost" events, and into
``lost_agents`` at the end of a run); an agent that really goes quiet is still lost, both in the
middle of a goal and after it reported a goal's last step.
"""

import threading
import types

import numpy as np

from hsiopt.swarm import coordinator as coordinator_module
from hsiopt.swarm.controller import ControllerGains, FormationGoal
from hsiopt.swarm.coordinator import Coordinator, SwarmPlan
from hsiopt.swarm.transport import SwarmKeys, open_transport
from hsiopt.swarm.transport import payload as wire
from hsiopt.swarm.transport.inproc import InProcessBus

T = 10  # steps per goal
LOST_AFTER = 1.0  # fake seconds


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def monotonic(self) -> float:
        return self.now


def _plan() -> SwarmPlan:
    shape = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    goals = [FormationGoal(shape, centroid=(0.0, 0.0), radius=5.0),
             FormationGoal(shape, centroid=(1.0, 1.0), radius=5.0)]
    return SwarmPlan(goals=goals, modes=[0, 0], initial_positions=shape.copy(),
                     gains=ControllerGains(), steps_per_goal=T, record_every=1)


def test_waiting_at_a_goal_boundary_is_not_lost_but_silence_mid_goal_is(monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(coordinator_module, "time", types.SimpleNamespace(monotonic=clock.monotonic))
    plan = _plan()
    bus = InProcessBus()
    swarm = "lost-rule"
    keys = SwarmKeys(swarm)
    coordinator = Coordinator(open_transport("inproc", bus=bus), swarm, plan, lost_after=LOST_AFTER,
                              stats_timeout=30.0, heartbeat=0.01)
    agents = open_transport("inproc", bus=bus)
    goals_seen: dict[int, threading.Event] = {1: threading.Event(), 2: threading.Event()}
    agents.subscribe(keys.goal, lambda key, data: goals_seen[wire.decode_goal(data).goal].set())
    outcome = {}

    def coordinate():
        try:
            outcome["trace"] = coordinator.run()
        except BaseException as exc:  # noqa: BLE001 - reported by the test thread
            outcome["error"] = exc

    def drained(agent, step):  # the coordinator has read this message (real time, generous)
        for _ in range(3000):
            if coordinator.last_step[agent] >= step:
                return
            threading.Event().wait(0.01)
        raise AssertionError(f"the coordinator never read agent {agent}'s step {step}")

    def state(agent, step):
        goal = plan.goals[step // T]
        p = goal.target_positions[agent]
        agents.publish(keys.state(agent), wire.encode_state(agent, 1 + step // T, step, 2, p, p, p))

    thread = threading.Thread(target=coordinate, daemon=True)
    thread.start()
    try:
        for _ in range(600):  # JOIN until goal 1 comes, as a worker does (the coordinator
            for agent in range(3):  # subscribes in its own thread, maybe after the first JOIN)
                agents.publish(keys.agent_status(agent), wire.encode_join(agent))
            if goals_seen[1].wait(0.05):
                break
        assert goals_seen[1].is_set(), "goal 1 was never published"
        # goal 1: agents 0 and 2 report all of it at once; agent 1 lags, 0.2 fake s a step, for
        # 2 fake s in all (twice lost_after) while the other two wait in silence
        for step in range(T):
            state(0, step)
            state(2, step)
        drained(0, T - 1)
        drained(2, T - 1)
        for step in range(T):
            clock.now += 0.2
            state(1, step)
        assert goals_seen[2].wait(30), "goal 2 was never published"
        # goal 2: agent 1 starts at once, 0.2 fake s a step; agent 0 starts 0.6 fake s later
        # (its silence counts from goal 2's publication, not from its last message of goal 1,
        # 2 fake s before), reports three steps and goes silent mid-goal; agent 2 stays silent
        # (it died after reporting goal 1's last step)
        for step in range(T, T + 3):
            clock.now += 0.2
            state(1, step)
        drained(1, T + 2)
        for step in range(T, T + 3):
            state(0, step)
        drained(0, T + 2)
        for step in range(T + 3, 2 * T):
            clock.now += 0.2
            state(1, step)
        agents.publish(keys.agent_status(1), wire.encode_stats(1, {"rounds": 2 * T}))
        clock.now += 2 * LOST_AFTER  # agent 1 is done and waits; agent 0 still owes steps
        thread.join(60)
        assert not thread.is_alive(), "the coordinator never finished"
    finally:
        agents.close()
    assert "error" not in outcome, outcome.get("error")
    trace = outcome["trace"]
    events = [(e["agent"], e["event"], e["step"]) for e in trace.events if e["event"] != "joined"]
    assert sorted(events) == [(0, "lost", T + 2), (2, "lost", T - 1)]
    assert trace.lost == [0, 2]
    assert trace.reported[:T].all()  # everybody reported all of goal 1
    assert trace.reported[T:2 * T, 1].all() and not trace.reported[T:, 2].any()
