"""The agent, its round protocol, the payload and the in-process transport (no Zenoh needed).

References are independent of the code under test: the stacked sparse controller of
hsiopt.swarm.controller (and hsiopt run / execute_plan), binomial counts for the loss model,
hand-built message sequences for the miss / drop / reinstate rules.
"""

import json
import struct
from dataclasses import replace

import numpy as np
import pytest
from _scenarios import swarm_scenario

from hsiopt.cli import main
from hsiopt.graphs.disk import disk_graph
from hsiopt.interpreter import execute_plan, interpret
from hsiopt.scenario import scenario_from_dict
from hsiopt.swarm.agent import AgentConfig, AgentController, AgentNode, StateStore
from hsiopt.swarm.controller import ControllerGains, FormationGoal, StackedController, initial_state
from hsiopt.swarm.coordinator import SwarmPlan, load_swarm_plan
from hsiopt.swarm.launch import execution_result, launch, plan_scenario
from hsiopt.swarm.transport import SwarmKeys, key_matches, link_kept
from hsiopt.swarm.transport import payload as wire
from hsiopt.swarm.transport.inproc import InProcessBus
from hsiopt.swarm.worker import format_agent_ids, parse_agent_ids

SMALL = swarm_scenario()


@pytest.fixture(scope="module")
def small():
    scenario = scenario_from_dict(SMALL)
    plan = scenario.plan()
    return scenario, plan, plan_scenario(scenario, plan)


def goal_message(goal: FormationGoal, graph="target", gains=None):
    gains = ControllerGains() if gains is None else gains
    return wire.GoalMessage(goal=1, start_step=0, steps=10, graph=graph, mode=0, scale=goal.scale,
                            theta=goal.theta, centroid=goal.centroid, radius=goal.radius,
                            alpha=gains.alpha, kp=gains.kp, slots=goal.slots,
                            positions=goal.target_positions)


# ------------------------------------------------------------------------------ payload
def test_state_message_round_trip_and_size():
    data = wire.encode_state(7, 2, 123, 5, (1.5, -2.0), (1.25, -1.0), (0.1, 1e-300))
    assert len(data) == 66
    msg = wire.decode_state(data)
    assert (msg.sender, msg.goal, msg.step, msg.degree) == (7, 2, 123, 5)
    assert msg.position == (1.5, -2.0) and msg.next_position == (1.25, -1.0)
    assert msg.centroid_estimate == (0.1, 1e-300)  # doubles travel bit-exactly


@pytest.mark.parametrize("mutate, word", [
    (lambda d: d[:-1], "bytes"),
    (lambda d: d + b"\0", "bytes"),
    (lambda d: b"XX" + d[2:], "magic"),
    (lambda d: d[:2] + bytes([wire.PAYLOAD_VERSION + 1]) + d[3:], "version"),
    (lambda d: d[:3] + bytes([wire.KIND_GOAL]) + d[4:], "kind"),
    (lambda d: d[:-8] + struct.pack("<d", float("nan")), "non-finite"),
    (lambda d: b"", "shorter"),
])
def test_bad_state_messages_are_rejected(mutate, word):
    data = wire.encode_state(1, 1, 0, 3, (0, 0), (1, 1), (2, 2))
    with pytest.raises(wire.PayloadError, match=word):
        wire.decode_state(mutate(data))


def test_goal_init_status_stats_round_trip():
    rng = np.random.default_rng(0)
    goal = FormationGoal(rng.normal(size=(9, 2)), scale=2.5, theta=0.7, centroid=(3, -1), radius=4)
    data = wire.encode_goal(goal_message(goal, graph="range"))
    assert len(data) == 79 + 32 * 9
    back = wire.decode_goal(data)
    assert back.graph == "range" and back.n_agents == 9 and back.end_step == 10
    assert np.array_equal(back.slots, goal.slots) and np.array_equal(back.centroid, goal.centroid)
    with pytest.raises(wire.PayloadError, match="does not hold"):
        wire.decode_goal(data[:-32])
    init = wire.decode_init(wire.encode_init(4, 17, True, (1, 2), (0, 0), (1, 2), (1, 2)))
    assert init.resume and init.step == 17 and np.array_equal(init.position, [1, 2])
    status = wire.decode_status(wire.encode_status(wire.PHASE_DONE, 3, 99))
    assert (status.phase, status.goal, status.step) == (wire.PHASE_DONE, 3, 99)
    assert wire.decode_join(wire.encode_join(5)) == (5, False)
    agent, stats = wire.decode_stats(wire.encode_stats(5, {"sent": 3}))
    assert agent == 5 and stats == {"sent": 3}


def test_key_layout_and_matching():
    keys = SwarmKeys("lab-1")
    assert keys.state(3) == "hsiopt/lab-1/agent/3/state"
    assert keys.agent_of(keys.init(12)) == 12 and keys.agent_of(keys.goal) is None
    assert key_matches(keys.all_states, keys.state(3))
    assert not key_matches(keys.all_states, keys.agent_status(3))
    assert key_matches("hsiopt/**", keys.state(3)) and not key_matches("hsiopt/*", keys.state(3))
    for bad in ("a/b", "x*", "", "a" * 65):
        with pytest.raises(ValueError):
            SwarmKeys(bad)


def test_link_loss_is_deterministic_and_has_the_asked_rate():
    senders = np.arange(400)
    kept = np.array([link_kept(0.1, 7, i, senders, t) for i in range(10) for t in range(25)])
    n = kept.size
    lost = n - kept.sum()
    # binomial(n = 100 000, 0.1): std 95; 5 std either side
    assert abs(lost - 0.1 * n) < 5 * np.sqrt(n * 0.1 * 0.9)
    assert np.array_equal(kept[3], link_kept(0.1, 7, 0, senders, 3))
    assert not np.array_equal(link_kept(0.1, 8, 0, senders, 3), link_kept(0.1, 7, 0, senders, 3))
    assert link_kept(0.0, 7, 0, senders, 3).all()


# ------------------------------------------------------------------------------ the rule
@pytest.mark.parametrize("seed, m, factor", [(0, 15, 1.6), (1, 30, 2.5), (2, 8, 50.0)])
def test_agent_controller_equals_stacked_step(seed, m, factor):
    rng = np.random.default_rng(seed)
    slots = rng.uniform(-3, 3, size=(m, 2))
    goal = FormationGoal(slots, scale=1.7, theta=-0.4, centroid=(2, 1), radius=1.0)
    spacing = np.median(np.sort(np.linalg.norm(goal.target_positions[:, None] -
                                               goal.target_positions[None], axis=2), 1)[:, 1])
    goal = replace(goal, radius=factor * spacing)
    graph = disk_graph(goal.target_positions, goal.radius)
    gains = ControllerGains(alpha=0.3, kp=0.05)
    state = initial_state(rng.normal(size=(m, 2)) * 3, velocities=rng.normal(size=(m, 2)),
                          centroid_estimates=rng.normal(size=(m, 2)))
    p, v, c, q = StackedController(graph, goal, gains).step_arrays(state.p, state.v, state.c, state.q)
    message = goal_message(goal, gains=gains)
    d = graph.degrees
    for i in range(m):
        nbrs = graph.neighbors(i)
        agent = AgentController(i, state.p[i], state.v[i], state.c[i], state.q[i])
        agent.step(message, int(d[i]), nbrs, state.p[nbrs] + state.v[nbrs], state.c[nbrs], d[nbrs])
        assert np.allclose(agent.position, p[i], rtol=0, atol=1e-12)
        assert np.allclose(agent.velocity, v[i], rtol=0, atol=1e-12)
        assert np.allclose(agent.centroid_estimate, c[i], rtol=0, atol=1e-12)
        assert np.array_equal(agent.previous_position, q[i])


# ------------------------------------------------------------------------------ round rules
def _node(config=None):
    config = AgentConfig(deadline=0.1, max_misses=2) if config is None else config
    slots = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    goal = FormationGoal(slots, radius=1.1)  # a path 0 - 1 - 2
    message = replace(goal_message(goal), steps=100)
    store = StateStore()
    store.resize(3)
    node = AgentNode(1, config, store)
    node.initialise(AgentController(1, (1.0, 0.0)), resume=False)
    node.set_goal(message, disk_graph(goal.target_positions, goal.radius).neighbors(1))
    return node, store


def _say(store, sender, step, x):
    sender, _, step, row = wire.decode_state_row(
        wire.encode_state(sender, 1, step, 1, (x, 0), (x, 0), (x, 0)))
    store.put(sender, step, row, 0.0)


def test_round_waits_for_neighbours_then_counts_misses_drops_and_reinstates():
    node, store = _node()
    node.start_round(0, now=0.0)
    assert not node.complete()
    _say(store, 0, 0, -0.1)
    assert not node.complete()
    _say(store, 2, 0, 2.1)
    assert node.complete()
    node.finish_round(now=0.01)
    assert node.stats["deadline_misses"] == 0 and node.stats["received"] == 2
    # agent 2 falls silent: miss, miss (K = 2) -> dropped at step 2, then reinstated
    for t in (1, 2):
        node.start_round(t, now=float(t))
        _say(store, 0, t, -0.1)
        assert not node.complete()
        node.finish_round(now=t + 0.2)
    assert node.stats["deadline_misses"] == 2
    assert node.stats["dropped_neighbours"] == [[2, 2]]
    payload = wire.decode_state(node.start_round(3, now=3.0))
    assert payload.degree == 1  # only agent 0 left
    _say(store, 0, 3, -0.1)
    _say(store, 2, 3, 2.1)  # it speaks again ...
    assert node.complete()  # ... but is not waited for in this round
    node.finish_round(now=3.01)
    assert wire.decode_state(node.start_round(4, now=4.0)).degree == 2  # reinstated
    assert node.stats["reinstated_neighbours"] == [[2, 4]]


def test_stale_message_is_used_for_a_missing_neighbour():
    """After a miss the agent uses the neighbour's last message: the same update as a stacked step
    in which that neighbour's p(t+1), c(t) are its old ones."""
    node, store = _node(AgentConfig(deadline=0.1, max_misses=5))
    for t, (x0, x2) in enumerate([(-0.2, 2.3), (-0.1, None)]):
        node.start_round(t, now=float(t))
        _say(store, 0, t, x0)
        if x2 is not None:
            _say(store, 2, t, x2)
        node.finish_round(now=t + 0.2)
    ctrl = AgentController(1, (1.0, 0.0))
    goal = node._goal
    ctrl.step(goal, 2, np.array([0, 2]), np.array([[-0.2, 0], [2.3, 0]]),
              np.array([[-0.2, 0], [2.3, 0]]), np.array([1.0, 1.0]))
    ctrl.step(goal, 2, np.array([0, 2]), np.array([[-0.1, 0], [2.3, 0]]),
              np.array([[-0.1, 0], [2.3, 0]]), np.array([1.0, 1.0]))
    assert np.array_equal(node.controller.position, ctrl.position)
    assert np.array_equal(node.controller.centroid_estimate, ctrl.centroid_estimate)
    assert node.stats["deadline_misses"] == 1 and node.stats["dropped_neighbours"] == []


# ------------------------------------------------------------------------------ whole runs
def _compare(a, b, tol=1e-9):
    for key in ("formation_error", "centroid_error", "positions", "goal_end_errors"):
        x, y = np.asarray(getattr(a, key)), np.asarray(getattr(b, key))
        assert x.shape == y.shape, key
        assert np.max(np.abs(x - y)) <= tol, (key, np.max(np.abs(x - y)))
    assert np.array_equal(a.position_steps, b.position_steps)
    assert np.array_equal(a.mode, b.mode) and np.array_equal(a.goal, b.goal)


@pytest.mark.parametrize("shared", [False, True])
def test_inproc_run_equals_hsiopt_run(small, shared):
    scenario, plan, swarm_plan = small
    _, reference = interpret(scenario)
    run = launch(swarm_plan, processes=3, transport="inproc", shared_session=shared,
                 config=AgentConfig(deadline=5.0))
    _compare(execution_result(run.plan, run.trace), reference)
    assert run.trace.lost == [] and run.trace.malformed == 0
    stats = [run.trace.agents[i] for i in range(12)]
    assert all(s["deadline_misses"] == 0 and s["rounds"] == 90 for s in stats)


def test_inproc_range_graph_equals_graph_rebuilt_every_step(small):
    scenario, plan, swarm_plan = small
    reference = execute_plan(plan, alpha=scenario.alpha, kp=scenario.kp,
                             steps_per_goal=scenario.steps_per_goal, record_every=1,
                             initial_positions=swarm_plan.initial_positions, graph_from="current")
    run = launch(swarm_plan, processes=2, transport="inproc", graph="range",
                 config=AgentConfig(deadline=5.0))
    _compare(execution_result(run.plan, run.trace), reference)


@pytest.mark.parametrize("shared", [False, True])
def test_inproc_lossy_run_completes_and_counts_its_losses(small, shared):
    _, _, swarm_plan = small
    config = AgentConfig(deadline=0.01, max_misses=3, drop_rate=0.1, seed=4)
    run = launch(swarm_plan, processes=2, transport="inproc", shared_session=shared, config=config)
    result = execution_result(run.plan, run.trace)
    lossless = execution_result(swarm_plan, launch(swarm_plan, processes=1, transport="inproc",
                                                   config=AgentConfig(deadline=5.0)).trace)
    assert np.max(np.abs(result.positions - lossless.positions)) > 1e-6
    assert np.isfinite(result.formation_error).all() and run.trace.lost == []
    totals = {k: sum(run.trace.agents[i][k] for i in range(12))
              for k in ("received", "link_dropped", "deadline_misses", "rounds")}
    assert totals["rounds"] == 12 * 90  # every agent ran every step
    n = totals["received"] + totals["link_dropped"]
    assert abs(totals["link_dropped"] - 0.1 * n) < 5 * np.sqrt(n * 0.09)
    assert totals["deadline_misses"] > 0


def test_swarm_plan_round_trip(tmp_path, small):
    _, _, swarm_plan = small
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(swarm_plan.to_dict()))
    back = load_swarm_plan(path)
    assert back.n_agents == 12 and back.horizon == 3 and back.modes == swarm_plan.modes
    for a, b in zip(back.goals, swarm_plan.goals):
        # FormationGoal centres z again on load: equal up to the rounding of that mean
        assert np.allclose(a.slots, b.slots, rtol=0, atol=1e-15) and a.radius == b.radius
    bad = swarm_plan.to_dict()
    bad["format_version"] = 99
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="format_version"):
        load_swarm_plan(path)
    with pytest.raises(ValueError, match="same number of agents"):
        SwarmPlan(goals=[swarm_plan.goals[0], FormationGoal(np.zeros((3, 2)))], modes=[0, 0],
                  initial_positions=swarm_plan.initial_positions, gains=ControllerGains(),
                  steps_per_goal=5)


def test_agent_id_ranges():
    assert parse_agent_ids("0-3,7, 9-10") == [0, 1, 2, 3, 7, 9, 10]
    assert format_agent_ids([0, 1, 2, 3, 7, 9, 10]) == "0-3,7,9-10"
    for bad in ("", "a", "3-1", "-2"):
        with pytest.raises(ValueError):
            parse_agent_ids(bad)


def test_inproc_bus_delivers_by_key_expression():
    bus = InProcessBus()
    a, b = bus.transport(), bus.transport()
    got = []
    b.subscribe("hsiopt/s/agent/*/state", lambda key, data: got.append((key, data)))
    a.publish("hsiopt/s/agent/3/state", b"x")
    a.publish("hsiopt/s/goal", b"y")
    b.close()
    a.publish("hsiopt/s/agent/4/state", b"z")
    assert got == [("hsiopt/s/agent/3/state", b"x")]


# ------------------------------------------------------------------------------ CLI
def run_cli(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_cli_inproc_launch_json_has_run_keys_and_agent_statistics(capsys, tmp_path, small):
    scenario_path = tmp_path / "s.json"
    scenario_path.write_text(json.dumps(SMALL))
    out = tmp_path / "result.json"
    status, stdout, _ = run_cli(capsys, "swarm", "launch", str(scenario_path), "--transport",
                                "inproc", "--processes", "2", "--out", str(out), "--json",
                                "--save-plan", str(tmp_path / "plan.json"))
    assert status == 0
    summary = json.loads(stdout)
    for key in ("planner", "modes", "switches", "cost", "steps", "final_formation_error",
                "goal_end_formation_error", "goal_end_centroid_error"):
        assert key in summary
    swarm = summary["swarm"]
    assert swarm["lost_agents"] == [] and len(swarm["per_agent"]) == 12
    assert swarm["totals"]["sent"] == 12 * 90 and swarm["bytes_per_agent_step"] == 66
    record = json.loads(out.read_text())
    assert record["kind"] == "hsiopt-swarm-run" and record["format_version"] == 1
    _, reference = interpret(small[0])
    assert np.allclose(record["execution"]["formation_error"], reference.formation_error,
                       rtol=0, atol=1e-9)
    # the saved plan runs again and gives the same traces
    status, stdout, _ = run_cli(capsys, "swarm", "launch", "--plan", str(tmp_path / "plan.json"),
                                "--transport", "inproc", "--json")
    assert status == 0
    assert json.loads(stdout)["final_formation_error"] == pytest.approx(
        summary["final_formation_error"], abs=1e-12)


@pytest.mark.parametrize("argv, word", [
    (["swarm", "launch", "--transport", "inproc"], "exactly one"),
    (["swarm", "launch", "missing.json", "--transport", "inproc"], "missing.json"),
    (["swarm", "agent", "--id", "x", "--swarm", "s", "--connect", "tcp/127.0.0.1:1"], "--id"),
    (["swarm", "agent", "--id", "1", "--swarm", "a/b", "--connect", "tcp/127.0.0.1:1"], "swarm name"),
    (["swarm", "launch", "s.json", "--drop-rate", "1.5"], "probability"),
    (["swarm", "launch", "s.json", "--deadline", "0"], "> 0"),
    (["swarm", "launch", "s.json", "--transport", "inproc", "--out", "s.json"], "refusing"),
])
def test_cli_bad_input_is_one_line_and_status_2(capsys, tmp_path, monkeypatch, argv, word):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.json").write_text(json.dumps(SMALL))
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2
    assert word in err and len(err.strip().splitlines()) == 1
    assert json.loads((tmp_path / "s.json").read_text()) == SMALL


# ------------------------------------------------------------------------------ command filter
def clamp_speed(vmax):
    def command_filter(agent_id, next_position, velocity, neighbours, neighbour_next_positions):
        speed = float(np.hypot(*velocity))
        return velocity if speed <= vmax else velocity * (vmax / speed)

    return command_filter


def test_command_filter_shapes_the_motion_and_keeps_the_fodac_invariant():
    rng = np.random.default_rng(5)
    goal = FormationGoal(rng.uniform(-2, 2, size=(10, 2)), scale=1.0, centroid=(4, 0), radius=2.5)
    graph = disk_graph(goal.target_positions, goal.radius)
    message = goal_message(goal)
    agents = [AgentController(i, rng.normal(size=2), command_filter=clamp_speed(0.05))
              for i in range(10)]
    invariant = sum(a.centroid_estimate - a.previous_position for a in agents)
    d = graph.degrees
    for _ in range(200):
        nxt = np.array([a.next_position for a in agents])
        est = np.array([a.centroid_estimate for a in agents])
        for i, a in enumerate(agents):
            nbrs = graph.neighbors(i)
            a.step(message, int(d[i]), nbrs, nxt[nbrs], est[nbrs], d[nbrs])
            assert np.hypot(*a.velocity) <= 0.05 + 1e-15
    assert np.allclose(sum(a.centroid_estimate - a.previous_position for a in agents), invariant,
                       rtol=0, atol=1e-9)


def test_command_filter_hook_runs_inside_every_agent(small):
    _, _, swarm_plan = small
    run = launch(swarm_plan, processes=2, transport="inproc", config=AgentConfig(deadline=5.0),
                 command_filter=clamp_speed(0.02))
    steps = np.linalg.norm(np.diff(run.trace.positions, axis=0), axis=2)
    assert steps[1:].max() <= 0.02 + 1e-12  # p(1) - p(0) = v(0) = 0, the first filtered step is v(1)
    free = launch(swarm_plan, processes=2, transport="inproc", config=AgentConfig(deadline=5.0))
    assert np.linalg.norm(np.diff(free.trace.positions, axis=0), axis=2).max() > 0.05
    with pytest.raises(ValueError, match="in-process only"):
        launch(swarm_plan, transport="zenoh", command_filter=clamp_speed(0.02))
