"""Agents in separate processes over Zenoh on loopback: equivalence, loss, SIGKILL, rejoin, bad input.

The tests use the Zenoh router named by ``HSIOPT_ZENOH_ENDPOINT`` (CI starts one, see .ci/run) or
start their own (``python -m hsiopt.swarm.zenoh_peer``) on a free loopback port that the kernel
picks (a fixed range collided with the other suites running on a shared machine). Without Zenoh
they are skipped, except on CI (``CI=true``), where they fail.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid

import numpy as np
import pytest

from hsiopt.graphs.disk import disk_graph
from hsiopt.interpreter import interpret
from hsiopt.scenario import scenario_from_dict
from hsiopt.swarm.controller import execute_goal, initial_state
from hsiopt.swarm.coordinator import Coordinator
from hsiopt.swarm.launch import plan_scenario
from hsiopt.swarm.transport import SwarmKeys, open_transport
from hsiopt.swarm.transport import payload as wire

SCENARIO = {
    "format_version": 1, "agents": 20,
    "current": {"vertices": [[0, 0], [5, 0], [2.5, 4]], "scale": 1.0, "theta_deg": 0.0,
                "centroid": [0.0, 0.0]},
    "desired": {"vertices": [[0, 0], [5, 0], [5, 5], [0, 5]], "scale": 2.0, "theta_deg": 30.0,
                "centroid": [8.0, 4.0]},
    "horizon": 3, "hid": {"Q": 1.0, "R": 100.0, "Qf": 1500.0}, "radii": [1.5, 3.0, 30.0],
    "kappa": [1e6, 0.05, 2e4], "alpha": 0.15, "kp": 0.03, "steps_per_goal": 40,
    "seed": 3, "initial_spread": 0.2, "record_every": 1,
}


def _unavailable(reason: str):
    if os.environ.get("CI") == "true":
        pytest.fail(f"Zenoh is required on CI: {reason}")
    pytest.skip(reason)


def free_port() -> int:
    """A loopback TCP port free now, from the kernel's ephemeral range (it can be taken before
    it is used: whoever listens on it retries on "Address already in use")."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def endpoint():
    given = os.environ.get("HSIOPT_ZENOH_ENDPOINT")
    if given:
        yield given
        return
    try:
        import zenoh  # noqa: F401
    except ImportError as exc:
        _unavailable(f"eclipse-zenoh is not installed ({exc})")
    for _ in range(5):  # another process may take the port between free_port() and the bind
        here = f"tcp/127.0.0.1:{free_port()}"
        proc = subprocess.Popen([sys.executable, "-m", "hsiopt.swarm.zenoh_peer", "--listen", here],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if "listening" in proc.stdout.readline():
            break
        proc.kill()
        problem = proc.communicate()[1].strip()
        if "already in use" not in problem:
            _unavailable(f"could not start a Zenoh router: {problem}")
    else:
        _unavailable(f"could not start a Zenoh router: {problem}")
    yield here
    proc.terminate()
    proc.wait(10)


def hsiopt(*args) -> list[str]:
    return [sys.executable, "-m", "hsiopt", *map(str, args)]


def test_twenty_agents_in_two_processes_equal_hsiopt_run(endpoint, tmp_path):
    """Every step of every goal equals `hsiopt run` to 1e-9; four malformed messages injected
    mid-run are counted by every agent and change nothing."""
    scenario_path = tmp_path / "scenario.json"
    scenario_path.write_text(json.dumps(SCENARIO))
    _, reference = interpret(scenario_from_dict(SCENARIO))
    swarm = f"eq-{uuid.uuid4().hex[:8]}"
    out = tmp_path / "result.json"
    keys = SwarmKeys(swarm)
    running = threading.Event()
    probe = open_transport("zenoh", connect=[endpoint])
    probe.subscribe(keys.status, lambda key, data: running.set()
                    if wire.decode_status(data).phase == wire.PHASE_RUNNING else None)
    proc = subprocess.Popen(hsiopt("swarm", "launch", scenario_path, "--processes", 2, "--connect",
                                   endpoint, "--swarm", swarm, "--deadline", 20000, "--out", out,
                                   "--json"), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        assert running.wait(90), "the coordinator never reported RUNNING"
        good = wire.encode_state(3, 1, 0, 2, (0, 0), (0, 0), (0, 0))
        probe.publish(keys.state(3), b"garbage")
        probe.publish(keys.state(3), good[:2] + bytes([wire.PAYLOAD_VERSION + 1]) + good[3:])
        probe.publish(keys.state(3), good[:-3])
        probe.publish(keys.goal, good)  # a state where a goal belongs
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        probe.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    summary = json.loads(stdout)
    record = json.loads(out.read_text())
    execution = record["execution"]
    for key in ("formation_error", "centroid_error", "positions", "goal_end_errors"):
        ours, theirs = np.asarray(execution[key]), np.asarray(getattr(reference, key))
        assert ours.shape == theirs.shape
        assert np.max(np.abs(ours - theirs)) <= 1e-9, key
    assert execution["position_steps"] == reference.position_steps.tolist()
    swarm_stats = summary["swarm"]
    assert swarm_stats["lost_agents"] == [] and swarm_stats["totals"]["deadline_misses"] == 0
    assert [a["malformed"] for a in swarm_stats["per_agent"]] == [4] * 20
    assert swarm_stats["coordinator_malformed"] == 3  # it listens to states, not to goals
    assert swarm_stats["processes"] == 2 and swarm_stats["transport"] == "zenoh"


def test_ten_percent_loss_completes_and_reports_final_errors(tmp_path):
    """The launcher hosts the router itself (--listen) here.

    With a 40 ms deadline, how many messages arrive in time depends on the machine's load (a
    loaded CI box once saw 84 % of them in time); what is asserted holds whatever the timing.
    """
    scenario = dict(SCENARIO, steps_per_goal=25)
    plan_path = tmp_path / "plan.json"
    plan_path.write_text(json.dumps(plan_scenario(scenario_from_dict(scenario)).to_dict()))
    for _ in range(5):  # another process may take the port between free_port() and the bind
        proc = subprocess.run(hsiopt("swarm", "launch", "--plan", plan_path, "--processes", 2,
                                     "--listen", f"tcp/127.0.0.1:{free_port()}", "--drop-rate", 0.1,
                                     "--deadline", 40, "--seed", 3, "--session", "shared", "--json"),
                              capture_output=True, text=True, timeout=120)
        if "already in use" not in proc.stderr:
            break
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert np.isfinite(summary["final_formation_error"]) and summary["steps"] == 75
    assert len(summary["goal_end_formation_error"]) == 3
    totals = summary["swarm"]["totals"]
    assert totals["rounds"] == totals["sent"] == 20 * 75  # every agent ran and sent every step
    # n: messages that reached a receiver before its deadline, kept or lost on the link; with
    # the late ones, each of the 20 x 19 x 75 (sender, receiver, step) messages counts once at most
    n = totals["received"] + totals["link_dropped"]
    assert 0 < n and n + totals["late"] <= 20 * 19 * 75
    # the loss model drops 10 % of the messages that reach a receiver, whichever those are
    assert totals["link_dropped"] > 0
    assert abs(totals["link_dropped"] - 0.1 * n) < 5 * np.sqrt(n * 0.09)
    assert totals["deadline_misses"] > 0
    assert summary["swarm"]["lost_agents"] == []


def test_sigkill_lost_agent_is_noticed_and_a_restarted_agent_rejoins(endpoint):
    """What is asserted is counted in steps, not seconds, so that it holds on a loaded machine:
    the replacement of agent 9 is started (and JOINs, ignored while agent 9 lives) before agent
    9 is killed, so its interpreter start-up -- seconds under load -- does not decide where it
    rejoins; the 0.25 s deadline (the default) keeps a slow round from looking like a dead agent."""
    scenario = dict(SCENARIO, horizon=4, steps_per_goal=50)
    plan = plan_scenario(scenario_from_dict(scenario))
    swarm, deadline, k = f"kill-{uuid.uuid4().hex[:8]}", 0.25, 3
    progress = {"goal": 0, "step": -1}
    transport = open_transport("zenoh", connect=[endpoint])
    coordinator = Coordinator(transport, swarm, plan, deadline=deadline, max_misses=k,
                              on_status=lambda g, s: progress.update(goal=g, step=s))
    outcome = {}

    def coordinate():
        try:
            outcome["trace"] = coordinator.run()
        except BaseException as exc:  # noqa: BLE001 - reported by the test thread
            outcome["error"] = exc

    def agents(ids):
        return subprocess.Popen(hsiopt("swarm", "agent", "--id", ids, "--swarm", swarm, "--connect",
                                       endpoint, "--deadline", deadline * 1e3, "--max-misses", k,
                                       "--rate", 25, "--json"),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def wait_for(condition, what, timeout=60.0):
        end = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < end, f"timed out waiting for {what} ({progress})"
            time.sleep(0.02)

    thread = threading.Thread(target=coordinate, daemon=True)
    thread.start()
    procs = {ids: agents(ids) for ids in ("0-8", "9", "10-18", "19")}
    try:
        wait_for(lambda: progress["step"] >= 20, "step 20")
        # agent 9's own JOINs ended with its INIT at the start: a JOIN now is its replacement's
        replacement_joined = threading.Event()
        keys = SwarmKeys(swarm)
        transport.subscribe(keys.agent_status(9), lambda key, data: replacement_joined.set()
                            if wire.message_kind(data) == wire.KIND_JOIN else None)
        procs["9 again"] = agents("9")
        wait_for(replacement_joined.is_set, "the replacement's JOIN")
        procs["9"].send_signal(signal.SIGKILL)
        wait_for(lambda: any(e["event"] == "lost" and e["agent"] == 9 for e in coordinator.events),
                 "agent 9 lost")
        restart_goal = progress["goal"]
        wait_for(lambda: any(e["event"] == "rejoined" for e in coordinator.events), "agent 9 back")
        wait_for(lambda: progress["step"] >= 150, "step 150")
        procs["19"].send_signal(signal.SIGKILL)
        thread.join(timeout=90)
        assert not thread.is_alive(), "the run deadlocked"
        outputs = {name: proc.communicate(timeout=30) for name, proc in procs.items()}
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
        transport.close()
    assert "error" not in outcome, outcome.get("error")
    trace = outcome["trace"]
    total = plan.total_steps
    assert trace.lost == [19]
    events = [(e["agent"], e["event"]) for e in trace.events if e["event"] != "joined"]
    assert events == [(9, "lost"), (9, "rejoined"), (19, "lost")]
    rejoined_at = next(e["step"] for e in trace.events if e["event"] == "rejoined")
    assert restart_goal <= 1 + rejoined_at // 50  # after it was lost (how long after is timing)
    # everybody else ran to the end; agent 9 reported again from its rejoining step on
    others = [j for j in range(20) if j != 19]
    assert trace.reported[total - 1, others].all()
    assert trace.reported[rejoined_at:total, 9].all()
    last_alive = int(np.flatnonzero(trace.reported[:rejoined_at, 9]).max())
    second_life = trace.agents[9]
    assert second_life["first_step"] == rejoined_at
    assert second_life["goals"][0][0] == 1 + rejoined_at // 50
    # its neighbours noticed: dropped it within K + 1 rounds of its last message, took it back
    goal = plan.goals[last_alive // 50]
    neighbours = [int(j) for j in disk_graph(goal.target_positions, goal.radius).neighbors(9)
                  if j != 19]  # agent 19 was killed too: it never reported
    assert neighbours
    for j in neighbours:
        drops = [s for who, s in trace.agents[j]["dropped_neighbours"] if who == 9]
        assert drops and last_alive < drops[0] <= last_alive + k + 1, (j, drops, last_alive)
        assert any(who == 9 and s > drops[0] for who, s in trace.agents[j]["reinstated_neighbours"])
    assert procs["19"].returncode == -signal.SIGKILL and procs["9"].returncode == -signal.SIGKILL
    for name in ("0-8", "10-18", "9 again"):
        assert procs[name].returncode == 0, outputs[name][1]


def test_coordinator_and_agents_started_separately(endpoint, tmp_path):
    """What several machines run: `swarm coordinator` on one, `swarm agent` on the others."""
    scenario = dict(SCENARIO, agents=8, horizon=2, steps_per_goal=30)
    plan = plan_scenario(scenario_from_dict(scenario))
    plan_path = tmp_path / "plan.json"
    plan_path.write_text(json.dumps(plan.to_dict()))
    swarm = f"sep-{uuid.uuid4().hex[:8]}"
    out = tmp_path / "result.json"
    coordinator = subprocess.Popen(hsiopt("swarm", "coordinator", "--plan", plan_path, "--swarm",
                                          swarm, "--connect", endpoint, "--out", out, "--json"),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    robots = [subprocess.Popen(hsiopt("swarm", "agent", "--id", ids, "--swarm", swarm, "--connect",
                                      endpoint, "--deadline", 20000, "--json"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
              for ids in ("0", "1-3", "4-7")]
    try:
        stdout, stderr = coordinator.communicate(timeout=120)
        robot_out = [r.communicate(timeout=30) for r in robots]
    finally:
        for proc in (coordinator, *robots):
            if proc.poll() is None:
                proc.kill()
    assert coordinator.returncode == 0, stderr
    assert all(r.returncode == 0 for r in robots), [e for _, e in robot_out]
    state = initial_state(plan.initial_positions)
    for goal in plan.goals:
        state, _ = execute_goal(state, goal, plan.gains, steps=plan.steps_per_goal)
    summary = json.loads(stdout)
    final = np.asarray(json.loads(out.read_text())["execution"]["positions"][-1])
    assert np.max(np.abs(final - state.positions)) <= 1e-9
    assert summary["steps"] == 60 and summary["swarm"]["lost_agents"] == []
    assert [a["agent"] for a in json.loads(robot_out[2][0])["agents"]] == [4, 5, 6, 7]


@pytest.mark.parametrize("command", ["agent", "launch", "coordinator"])
def test_endpoint_nobody_listens_on_is_one_line_and_status_2(tmp_path, command):
    # a port this test holds bound but never listens on: connecting is refused, and no other
    # process (another suite's router on a shared machine) can listen there meanwhile
    held = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    held.bind(("127.0.0.1", 0))
    nobody = f"tcp/127.0.0.1:{held.getsockname()[1]}"
    if command == "agent":
        argv = hsiopt("swarm", "agent", "--id", 0, "--swarm", "s", "--connect", nobody,
                      "--connect-timeout", 1)
    else:
        path = tmp_path / "plan.json"
        path.write_text(json.dumps(plan_scenario(scenario_from_dict(
            dict(SCENARIO, agents=6, horizon=1))).to_dict()))
        argv = hsiopt("swarm", command, "--plan", path, "--connect", nobody, "--connect-timeout", 1)
        if command == "coordinator":
            argv += ["--swarm", "s"]
    with held:  # a hang fails as subprocess.TimeoutExpired, not as a wall-clock assertion
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot open a Zenoh session" in lines[0] and nobody in lines[0]
