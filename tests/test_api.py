"""The public API: ``import hsiopt as hs`` (lazy, complete), hs.defaults, parameter checks, reprs."""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
from numbers import Integral, Real
from pathlib import Path

import numpy as np
import pytest

import hsiopt as hs
from hsiopt._validation import Interval, Options, check_param, validate_params

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------------------ the namespace
def test_import_hsiopt_loads_nothing_heavy():
    code = ("import sys, hsiopt; heavy = [m for m in ('numpy', 'scipy', 'matplotlib', 'cvxpy', "
            "'casadi', 'shapely') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    # --help reads the defaults for its texts but builds no checks and no numbers grammar
    code = ("import sys, contextlib, io; sys.argv = ['hsiopt', '--help']\n"
            "from hsiopt.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit): main()\n"
            "print([m for m in ('numpy', 'hsiopt._validation', 'hsiopt._text') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_every_public_name_resolves_to_the_module_that_defines_it():
    assert len(hs.__all__) == len(set(hs.__all__))
    for name, module in hs._EXPORTS.items():
        obj = getattr(hs, name)
        assert obj is getattr(importlib.import_module(module), name)
        home = getattr(obj, "__module__", module)
        if callable(obj) and name != "defaults":
            assert home == module, f"hs.{name} is defined in {home}, the map says {module}"
    assert set(hs.__all__) <= set(dir(hs))
    assert {"dslqr", "myo", "graphs"} <= set(dir(hs))
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        hs.nonsense  # noqa: B018


def test_myo_exports_resolve():
    import hsiopt.myo as myo

    for name, module in myo._EXPORTS.items():
        assert getattr(myo, name) is getattr(importlib.import_module(module), name)


def test_one_rotation_one_placement():
    theta = 0.7
    r = hs.rotation_matrix(theta)
    assert np.allclose(r @ r.T, np.eye(2)) and np.isclose(np.linalg.det(r), 1.0)
    assert np.allclose(r @ [1.0, 0.0], [np.cos(theta), np.sin(theta)])  # counter-clockwise
    z = np.array([[1.0, 2.0], [-1.0, -2.0]])
    expected = np.array([3.0, 4.0]) + 2.5 * np.array([r @ row for row in z])
    assert np.allclose(hs.formation_positions(z, 2.5, theta, (3.0, 4.0)), expected)
    # every placement in the toolkit goes through it: the controller's goal and the plan's step
    goal = hs.FormationGoal(z, scale=2.5, theta=theta, centroid=(3.0, 4.0))
    assert np.array_equal(goal.target_positions, hs.formation_positions(z, 2.5, theta, (3.0, 4.0)))


# ------------------------------------------------------------------------------ defaults
def _table_rows(text: str) -> dict[str, str]:
    rows = {}
    for line in text.splitlines():
        match = re.match(r"\| `([a-z_]+\.[A-Za-z_]+)` \| (.+?) \| (paper|hsiopt) \|", line)
        if match:
            rows[match.group(1)] = (match.group(2), match.group(3))
    return rows


def _format(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple):
        return "(" + ", ".join(_format(v) for v in value) + ")"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


def test_glossary_defaults_table_is_hsiopt_config():
    from hsiopt.config import _SPEC, SOURCES

    rows = _table_rows((ROOT / "docs" / "glossary.md").read_text())
    assert set(rows) == set(_SPEC)
    for key, (value, *_rest) in _SPEC.items():
        assert rows[key] == (_format(value), SOURCES[key]), key


def test_every_default_satisfies_its_own_constraint():
    from hsiopt.config import _SPEC, constraint

    for key, (value, *_rest) in _SPEC.items():
        assert check_param(value, key, constraint(key)) == value, key


def test_set_defaults_changes_the_defaults_everywhere_and_reset_restores_them():
    graph = hs.graph_from_edges(4, [(0, 1), (1, 2), (2, 3)])
    try:
        hs.set_defaults("controller", alpha=0.3, kp=np.float64(0.05))
        assert hs.defaults["controller.alpha"] == 0.3
        assert hs.ControllerGains() == hs.ControllerGains(alpha=0.3, kp=0.05)
        report = hs.analyze_stability(graph, scan=False)
        assert (report.alpha, report.kp) == (0.3, 0.05)
        assert report.spectral_radius == hs.spectral_radius(graph, 0.3, 0.05)
    finally:
        hs.reset_defaults()
    assert hs.ControllerGains() == hs.ControllerGains(alpha=0.15, kp=0.03)


@pytest.mark.parametrize("group, values, word", [
    ("controller", {"alpha": float("nan")}, "controller.alpha must be a finite number > 0"),
    ("controller", {"alpha": -1}, "controller.alpha"),
    ("controller", {"steps_per_goal": 5.0}, "must be an integer"),
    ("costs", {"kappa": (1.0, 2.0)}, "three positive"),
    ("controller", {"gain": 1}, "unknown default 'controller.gain'"),
    ("nowhere", {"alpha": 1}, "unknown defaults group"),
])
def test_set_defaults_refuses_bad_values_and_changes_nothing(group, values, word):
    before = dict(hs.defaults)
    with pytest.raises(hs.InputError, match=re.escape(word)):
        hs.set_defaults(group, **values)
    assert hs.defaults == before


def test_a_limit_set_in_defaults_is_the_limit_the_code_applies():
    graph = hs.graph_from_edges(3, [(0, 1), (1, 2)])
    try:
        hs.set_defaults("limits", max_scan_points=10)
        with pytest.raises(hs.InputError, match="n_scan must be an integer >= 2 and <= 10"):
            hs.kp_stability_scan(graph, 0.15, n_scan=11)
    finally:
        hs.reset_defaults()


# ------------------------------------------------------------------------------ parameter checks
@pytest.mark.parametrize("value, ok", [
    (3, True), (np.int64(3), True), (np.uint8(3), True), (True, False), (np.bool_(True), False),
    (3.0, False), ("3", False), (None, False), (0, False),
])
def test_integer_interval_accepts_python_and_numpy_integers_only(value, ok):
    assert Interval(Integral, 1, None).is_satisfied_by(value) is ok


@pytest.mark.parametrize("value, ok", [
    (0.5, True), (np.float32(0.5), True), (np.int32(1), True), (float("nan"), False),
    (float("inf"), False), (np.float64("nan"), False), (0.0, False), (True, False),
    (1e101, False),
])
def test_real_interval_with_a_named_bound(value, ok):
    assert Interval(Real, 0, "limits.max_gain", closed="right").is_satisfied_by(value) is ok


def test_check_param_converts_and_names_the_parameter():
    assert type(check_param(np.int64(5), "n", Interval(Integral, 1, None))) is int
    assert type(check_param(np.float32(0.5), "x", Interval(Real))) is float
    assert check_param("joint", "planner", Options("sequential", "joint")) == "joint"
    with pytest.raises(hs.InputError) as info:
        check_param("Joint", "planner", [Options("sequential", "joint"), None])
    assert str(info.value) == "planner must be one of 'sequential', 'joint', got 'Joint'"
    assert info.value.parameter == "planner"


def test_validate_params_keeps_the_signature_and_checks_only_what_it_names():
    import inspect

    @validate_params({"k": Interval(Integral, 0, None)})
    def f(x, k=1):
        """Doc."""
        return x, k

    assert inspect.signature(f) == inspect.signature(f.__wrapped__) and f.__doc__ == "Doc."
    assert f("anything", k=np.int16(2)) == ("anything", 2)
    with pytest.raises(hs.InputError, match="k must be an integer >= 0, got -1"):
        f(None, -1)
    with pytest.raises(TypeError, match="no parameter 'y'"):
        validate_params({"y": None})(f.__wrapped__)


@pytest.mark.parametrize("make, word", [
    (lambda: hs.ControllerGains(alpha=float("nan")), "alpha must be a finite number > 0"),
    (lambda: hs.ControllerGains(kp=-0.1), "kp must be a finite number >= 0"),
    (lambda: hs.FormationGoal(np.zeros((3, 2)), scale=0), "scale must be a finite number > 0"),
    (lambda: hs.FormationGoal(np.zeros((3, 2)), radius=np.inf), "radius must be a finite"),
    (lambda: hs.execute_goal(hs.initial_state(np.zeros((2, 2))),
                             hs.FormationGoal(np.eye(2), radius=2.0), steps=5.0),
     "steps must be an integer"),
])
def test_constructors_and_functions_refuse_bad_numbers(make, word):
    with pytest.raises(hs.InputError, match=re.escape(word)):
        make()


def test_numpy_numbers_are_accepted_where_python_numbers_are():
    z = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    goal = hs.FormationGoal(z, scale=np.float32(1.0), theta=np.int64(0), radius=np.float64(2.0))
    _, a = hs.execute_goal(hs.initial_state(z), goal, steps=np.int64(5), record_every=np.int8(1))
    _, b = hs.execute_goal(hs.initial_state(z), goal, steps=5, record_every=1)
    assert np.array_equal(a.formation_error, b.formation_error)


# ------------------------------------------------------------------------------ reprs
def test_reprs_are_short_and_say_what_matters():
    fill = hs.fill_polygon([(0, 0), (10, 0), (5, 8)], 2000)
    graph = hs.disk_graph(fill.slots, radius=0.5)
    goal = hs.FormationGoal(fill.slots, radius=0.5)
    final, trace = hs.execute_goal(hs.initial_state(fill.slots + 0.01), goal, steps=3)
    for obj in (fill, graph, goal, final, trace):
        text = repr(obj)
        assert len(text) < 300, (type(obj).__name__, len(text))
    assert repr(graph) == (f"DiskGraph(n_agents=2000, n_edges={graph.n_edges}, radius=0.5, "
                           f"n_components={graph.n_components})")
    assert "n_agents=2000" in repr(fill) and f"spacing={fill.spacing:.6g}" in repr(fill)
    assert f"final_formation_error={trace.formation_error[-1]:.6g}" in repr(trace)


def test_plan_result_and_execution_reprs(small_plan):
    scenario, plan = small_plan
    result = scenario.execute(plan)
    execution = hs.PlanExecution(plan)
    for obj in (plan, plan.steps[1], plan.hid, result, execution):
        assert len(repr(obj)) < 400, (type(obj).__name__, len(repr(obj)))
    assert f"modes={plan.modes.tolist()}" in repr(plan)
    assert f"cost={plan.cost:.6g}" in repr(plan)
    assert f"steps={int(result.time[-1])}" in repr(result)


# ------------------------------------------------------------------------------ notebook use
@pytest.fixture(scope="module")
def small_plan():
    scenario = hs.load_scenario(ROOT / "examples" / "scenario_small.json")
    return scenario, scenario.plan()


def test_scenario_execute_takes_the_scenarios_options(small_plan):
    scenario, plan = small_plan
    p0 = plan.steps[0].positions + np.random.default_rng(scenario.seed).normal(
        scale=scenario.initial_spread, size=plan.steps[0].positions.shape)
    by_hand = hs.execute_plan(plan, alpha=scenario.alpha, kp=scenario.kp,
                              steps_per_goal=scenario.steps_per_goal,
                              record_every=scenario.record_every, initial_positions=p0,
                              graph_from=scenario.graph_from)
    result = scenario.execute(plan)
    assert result.steps_per_goal == scenario.steps_per_goal != hs.defaults["controller.steps_per_goal"]
    assert np.array_equal(result.formation_error, by_hand.formation_error)
    _, interpreted = hs.interpret(scenario)
    assert np.array_equal(interpreted.formation_error, result.formation_error)


def test_tour_runs_and_its_numbers_check_out(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "tour.py"), "--quick", "--json"],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["fill"]["n_agents"] == summary["scenario"]["n_agents"]
    assert summary["graph"]["connected"] is True
    plan = summary["plan"]
    assert len(plan["modes"]) == plan["horizon"] and all(0 <= m < plan["n_modes"] for m in plan["modes"])
    execution = summary["execution"]
    assert execution["final_formation_error"] < execution["initial_formation_error"]
    stability = summary["stability"]
    assert stability["stable"] == (stability["spectral_radius"] < 1)
    assert stability["theorem_bound"] < stability["kp_max_exact"]
    decode = summary["decode"]
    assert 0.0 <= decode["gesture_accuracy"] <= 1.0
