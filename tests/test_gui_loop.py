"""The closed loop of Fig. 1: PlanExecution, fit_swarm_shape and the GUI's SwarmLoop model."""

import itertools
import json
import math
from dataclasses import replace

import numpy as np
import pytest
from _scenarios import small_scenario
from scipy.optimize import minimize

from hsiopt.errors import InputError, PolygonError
from hsiopt.gui.intention import IntentionSettings
from hsiopt.gui.model import SwarmLoop, default_scenario
from hsiopt.interpreter import PlanExecution, execute_plan, fit_swarm_shape
from hsiopt.scenario import scenario_from_dict

SMALL = small_scenario()


def rot(theta):
    return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


@pytest.fixture(scope="module")
def small_plan():
    return scenario_from_dict(json.loads(json.dumps(SMALL))).plan()


# ----------------------------------------------------------------------------- PlanExecution
def test_chunked_execution_is_execute_plan_step_for_step(small_plan):
    whole = execute_plan(small_plan, steps_per_goal=40, record_every=10)
    ex = PlanExecution(small_plan, steps_per_goal=40, record_every=10)
    rng = np.random.default_rng(1)
    while not ex.done:
        ex.advance(int(rng.integers(0, 13)))
    part = ex.result()
    np.testing.assert_array_equal(part.formation_error, whole.formation_error)
    np.testing.assert_array_equal(part.centroid_error, whole.centroid_error)
    np.testing.assert_array_equal(part.positions, whole.positions)
    np.testing.assert_array_equal(part.position_steps, whole.position_steps)
    np.testing.assert_array_equal(part.mode, whole.mode)
    np.testing.assert_array_equal(part.goal_end_errors, whole.goal_end_errors)


def test_agents_are_assigned_to_the_plans_rows_by_least_travel():
    plan = scenario_from_dict(json.loads(json.dumps({**SMALL, "agents": 6}))).plan()
    start = plan.steps[0].positions
    rng = np.random.default_rng(3)
    swarm = start[rng.permutation(6)] + rng.normal(scale=0.05, size=start.shape)
    ex = PlanExecution(plan, swarm, steps_per_goal=40)
    # brute force over all 720 assignments (an independent definition of the optimum)
    best = min(itertools.permutations(range(6)),
               key=lambda order: np.linalg.norm(swarm - start[list(order)], axis=1).sum())
    np.testing.assert_array_equal(ex.order, best)
    # the execution starts from the swarm where it is, and the formation errors use the
    # agents' own slots
    np.testing.assert_array_equal(ex.positions, swarm)
    ex.run()
    target = plan.steps[-1].positions[ex.order]
    assert np.linalg.norm(ex.positions - target) == pytest.approx(ex.formation_error[-1])


# ----------------------------------------------------------------------------- fit_swarm_shape
def test_fit_recovers_an_exact_similarity():
    rng = np.random.default_rng(0)
    z = rng.normal(size=(30, 2))
    z -= z.mean(axis=0)
    polygon = np.array([[-3.0, -3], [3, -3], [3, 3], [-3, 3]])
    s, theta, c = 7.3, 2.1, np.array([40.0, -12.0])
    p = c + s * z @ rot(theta).T
    fit = fit_swarm_shape(p, slots=z, polygon=polygon)
    assert fit.polygon_from == "reference"
    assert fit.state.scale == pytest.approx(s, rel=1e-12)
    assert math.remainder(fit.state.theta - theta, 2 * math.pi) == pytest.approx(0, abs=1e-12)
    np.testing.assert_allclose(fit.state.centroid, c, atol=1e-12)
    np.testing.assert_array_equal(fit.state.vertices, polygon)
    assert fit.residual < 1e-9


def test_fit_is_the_least_squares_similarity():
    rng = np.random.default_rng(2)
    z = rng.normal(size=(25, 2))
    z -= z.mean(axis=0)
    p = np.array([5.0, 1.0]) + 3.0 * z @ rot(0.7).T + rng.normal(scale=0.4, size=z.shape)
    fit = fit_swarm_shape(p, slots=z, polygon=np.array([[-2.0, -2], [2, -2], [0, 2]]))

    def cost(x):  # the definition, minimised numerically from a different start
        s, theta, cx, cy = x
        return np.sum((p - np.array([cx, cy]) - s * z @ rot(theta).T) ** 2)

    best = minimize(cost, x0=[1.0, 0.0, 0.0, 0.0], method="Nelder-Mead",
                    options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 20000, "maxfev": 40000})
    s, theta, cx, cy = best.x
    assert fit.state.scale == pytest.approx(s, rel=1e-6)
    assert math.remainder(fit.state.theta - theta, 2 * math.pi) == pytest.approx(0, abs=1e-6)
    np.testing.assert_allclose(fit.state.centroid, [cx, cy], atol=1e-6)
    assert fit.residual == pytest.approx(math.sqrt(best.fun / len(p)), rel=1e-6)


def test_a_swarm_between_shapes_gets_its_hull():
    from shapely.geometry import Point, Polygon

    rng = np.random.default_rng(4)
    z = rng.uniform(-1, 1, size=(40, 2))
    z -= z.mean(axis=0)
    p = rng.uniform(0, 10, size=(40, 2))  # nothing like the reference
    fit = fit_swarm_shape(p, slots=z, polygon=np.array([[-1.0, -1], [1, -1], [1, 1], [-1, 1]]))
    assert fit.polygon_from == "hull"
    outline = Polygon(fit.state.centroid + fit.state.scale * fit.state.vertices @ rot(fit.state.theta).T)
    assert outline.is_valid
    assert all(outline.contains(Point(q)) for q in p)


def test_collinear_agents_do_not_span_a_polygon():
    p = np.column_stack([np.arange(5.0), 2 * np.arange(5.0)])
    with pytest.raises(PolygonError, match="do not span a polygon"):
        fit_swarm_shape(p)


# ----------------------------------------------------------------------------- SwarmLoop
def make_loop(data=None, threaded=False):
    scenario = scenario_from_dict(json.loads(json.dumps(data or SMALL)))
    settings = IntentionSettings(theta0_deg=30.0, scale0=2.0, environment_limits=(-10, 30, -10, 20))
    return SwarmLoop(scenario, settings, steps_per_frame=7, threaded=threaded)


def draw_square(loop):
    for p in [(0.1, 0.1), (0.5, 0.1), (0.5, 0.4), (0.1, 0.4)]:
        loop.editor.add_vertex(*p)
    assert loop.editor.right_click() == "closed"


def run_to_end(loop):
    outcome = None
    for _ in range(10_000):
        loop.poll(wait=True)
        outcome = loop.tick()
        if outcome is not None:
            return outcome
    raise AssertionError("execution never ended")


def test_the_second_command_starts_from_the_swarms_positions():
    loop = make_loop()
    draw_square(loop)
    loop.editor.set_centroid(0.4, 0.5)
    first = loop.request_plan()
    assert run_to_end(loop) == "done"
    assert first.completed and loop.execution.t == loop.execution.total_steps
    final_positions = loop.execution.positions.copy()
    last_goal = first.plan.steps[-1]
    expected = fit_swarm_shape(final_positions, slots=loop.execution.slots(last_goal.l),
                               polygon=last_goal.state.vertices - last_goal.outline_offset)
    # panel 1 now shows the swarm's own shape ...
    assert loop.current is not first.scenario and loop.current_fit is not None
    np.testing.assert_allclose(loop.current.centroid, final_positions.mean(axis=0), atol=1e-12)
    loop.editor.set_centroid(0.7, 0.2)
    second = loop.request_plan()
    # ... the second scenario's current intention is that fit ...
    current = second.scenario["current"]
    np.testing.assert_allclose(current["vertices"], expected.state.vertices, atol=1e-12)
    assert current["scale"] == pytest.approx(expected.state.scale, rel=1e-12)
    assert math.radians(current["theta_deg"]) == pytest.approx(expected.state.theta, abs=1e-12)
    np.testing.assert_allclose(current["centroid"], final_positions.mean(axis=0), atol=1e-12)
    # ... and the second execution starts exactly where the swarm stopped
    loop.poll(wait=True)
    np.testing.assert_array_equal(loop.execution.positions, final_positions)
    assert run_to_end(loop) == "done"
    assert second.final_errors["formation"] < second.initial_errors["formation"]


def test_a_centroid_click_during_execution_replans_from_where_the_swarm_is():
    data = {**SMALL, "steps_per_goal": 150}
    loop = make_loop(data)
    draw_square(loop)
    loop.editor.set_centroid(0.4, 0.5)
    first = loop.request_plan()
    loop.poll(wait=True)
    for _ in range(6):
        loop.tick()
    assert loop.executing
    where = loop.execution.positions.copy()
    velocities = loop.execution.state.velocities.copy()
    loop.editor.set_centroid(0.8, 0.8)
    second = loop.request_plan()
    assert second.replanned
    np.testing.assert_allclose(second.scenario["current"]["centroid"], where.mean(axis=0), atol=1e-12)
    loop.poll(wait=True)  # the new plan takes over from the swarm's full state
    assert first.interrupted and not first.completed
    np.testing.assert_array_equal(loop.execution.positions, where)
    np.testing.assert_array_equal(loop.execution.state.velocities, velocities)
    run_to_end(loop)
    assert second.completed
    # it arrives as well as the same command given to a swarm at rest on the start shape
    fresh = make_loop(data)
    draw_square(fresh)
    fresh.editor.set_centroid(0.8, 0.8)
    baseline = fresh.request_plan()
    run_to_end(fresh)
    assert second.final_errors["centroid"] < 2 * baseline.final_errors["centroid"] + 1e-3
    assert second.final_errors["formation"] < 2 * baseline.final_errors["formation"] + 1e-3
    assert second.final_errors["centroid"] < 0.01 * second.initial_errors["centroid"] + 0.1


def test_the_plan_runs_off_the_calling_thread_and_equals_hsiopt_plan(capsys):
    from hsiopt.cli import main

    loop = make_loop(threaded=True)
    draw_square(loop)
    loop.editor.set_centroid(0.3, 0.6)
    command = loop.request_plan()
    assert command.future is not None  # submitted, not computed here
    loop.poll(wait=True)
    loop.close()
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "s.json"
        path.write_text(json.dumps(command.scenario))
        assert main(["plan", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == command.plan_dict


def test_a_failed_plan_is_reported_and_the_swarm_stays():
    data = json.loads(json.dumps(SMALL))
    data["radii"] = [0.01]  # no radius connects any formation
    loop = make_loop(data)
    draw_square(loop)
    loop.editor.set_centroid(0.4, 0.5)
    before = loop.swarm.positions.copy()
    command = loop.request_plan()
    assert loop.poll(wait=True) is False
    assert command.error and "planning failed" in loop.status
    np.testing.assert_array_equal(loop.swarm.positions, before)
    assert loop.finished()


def test_default_scenario_is_the_papers_example():
    from pathlib import Path

    example = json.loads((Path(__file__).parent.parent / "examples" / "scenario_paper.json").read_text())
    notes = ("description", "provenance")  # free text and which values are the paper's
    # the GUI's copy lists only the case; the example file also spells out the defaults it uses
    gui = {k: v for k, v in default_scenario().to_dict().items() if k not in notes}
    assert gui == {k: v for k, v in scenario_from_dict(example).to_dict().items() if k not in notes}
    assert default_scenario().n_agents == 50
    assert replace(default_scenario(), n_agents=7).n_agents == 7
    with pytest.raises(InputError, match="n_agents must be an integer >= 2"):
        replace(default_scenario(), n_agents=1)
