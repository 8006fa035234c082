"""The decentralised safety filter inside the per-agent runtime (``hsiopt.swarm.agent``'s hook)."""

import numpy as np
import pytest
from _scenarios import swarm_scenario
from scipy.spatial.distance import pdist

from hsiopt.interpreter import execute_plan
from hsiopt.scenario import scenario_from_dict
from hsiopt.swarm.agent import AgentConfig
from hsiopt.swarm.launch import execution_result, launch, plan_scenario
from hsiopt.swarm.safety import AgentSafetyFilter, SafetyConfig

SMALL = swarm_scenario(assignment="distance")
# slots assigned by distance: without the filter this run comes closer than d_safe.
# sensing 0.9 implies the speed limit (0.9 - 0.3) / 2 = 0.3, so every pair within sensing at
# p(t+1) was within nu >= 1.5 at p(t): the range graph hears every neighbour the filter needs
CONFIG = SafetyConfig(0.3, sensing=0.9, mode="decentralised")


@pytest.fixture(scope="module")
def small():
    scenario = scenario_from_dict(SMALL)
    plan = scenario.plan()
    return scenario, plan, plan_scenario(scenario, plan)


def test_agent_runtime_with_the_filter_equals_the_in_process_decentralised_filter(small):
    scenario, plan, swarm_plan = small
    assert pdist(swarm_plan.initial_positions).min() > CONFIG.radius
    hook = AgentSafetyFilter(CONFIG)
    run = launch(swarm_plan, processes=2, transport="inproc", graph="range",
                 config=AgentConfig(deadline=5.0), command_filter=hook)
    result = execution_result(run.plan, run.trace)
    reference = execute_plan(plan, alpha=scenario.alpha, kp=scenario.kp,
                             steps_per_goal=scenario.steps_per_goal, record_every=1,
                             initial_positions=swarm_plan.initial_positions,
                             graph_from="current", safety=CONFIG)
    distances = np.array([pdist(frame).min() for frame in result.positions])
    assert distances.min() >= CONFIG.radius - 1e-6
    assert np.abs(result.positions - reference.positions).max() < 1e-6
    active = sum(c["active"] + c["relaxed"] for c in hook.status_counts.values())
    assert active > 0 and sum(c["brake"] for c in hook.status_counts.values()) == 0
    # the same run without the filter comes closer than d_safe
    free = execution_result(swarm_plan, launch(swarm_plan, processes=2, transport="inproc",
                                               graph="range", config=AgentConfig(deadline=5.0)).trace)
    assert min(pdist(frame).min() for frame in free.positions) < CONFIG.radius


def test_zenoh_worker_processes_run_the_filter(small):
    """launch() forwards an AgentSafetyFilter's configuration to the worker processes
    (``hsiopt swarm agent --safety JSON``), which build their own."""
    scenario, plan, swarm_plan = small
    run = launch(swarm_plan, processes=2, transport="zenoh", graph="range",
                 config=AgentConfig(deadline=5.0), command_filter=AgentSafetyFilter(CONFIG))
    result = execution_result(run.plan, run.trace)
    reference = execute_plan(plan, alpha=scenario.alpha, kp=scenario.kp,
                             steps_per_goal=scenario.steps_per_goal, record_every=1,
                             initial_positions=swarm_plan.initial_positions,
                             graph_from="current", safety=CONFIG)
    assert np.abs(result.positions - reference.positions).max() < 1e-6
    assert min(pdist(frame).min() for frame in result.positions) >= CONFIG.radius - 1e-6


def test_swarm_agent_refuses_a_bad_safety_option(capsys):
    from hsiopt.cli import main

    for text, word in [("{radius", "invalid JSON"), ('{"radius": -1}', "radius must be > 0"),
                       ('{"radus": 1}', "unknown key 'radus'")]:
        status = main(["swarm", "agent", "--id", "0", "--swarm", "s", "--connect",
                       "tcp/127.0.0.1:1", "--safety", text])
        err = capsys.readouterr().err
        assert status == 2 and word in err and err.count("\n") == 1, err


def test_swarm_launch_takes_the_scenario_safety_key(capsys, tmp_path):
    import json

    from hsiopt.cli import main

    path = tmp_path / "scenario.json"
    out = tmp_path / "result.json"
    path.write_text(json.dumps({**SMALL, "safety": CONFIG.to_dict()}))
    status = main(["swarm", "launch", str(path), "--transport", "inproc", "--graph", "range",
                   "--deadline", "5000", "--out", str(out), "--json"])
    assert status == 0, capsys.readouterr().err
    capsys.readouterr()
    frames = np.array(json.loads(out.read_text())["execution"]["positions"])
    assert min(pdist(frame).min() for frame in frames) >= CONFIG.radius - 1e-6
    # the target graph cannot guarantee that an agent hears the robot next to it: refused
    status = main(["swarm", "launch", str(path), "--transport", "inproc", "--graph", "target",
                   "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and "needs the range graph" in err and err.count("\n") == 1
