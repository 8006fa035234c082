"""Scenario files, the interpreter (plan -> execute) and the plan/run commands."""

import json
import subprocess
import sys

import numpy as np
import pytest
from _scenarios import small_scenario

from hsiopt.cli import main
from hsiopt.errors import FileFormatError, InputError, PolygonError, ProblemError
from hsiopt.scenario import load_scenario, scenario_from_dict

SMALL = small_scenario(hid={"Q": 1, "R": 100, "Qf": 1500}, alpha=0.15, kp=0.03,
                       planner="sequential", seed=0)


def write(tmp_path, data, name="s.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def with_(**changes):
    data = json.loads(json.dumps(SMALL))
    for key, value in changes.items():
        if value is None:
            data.pop(key)
        else:
            data[key] = value
    return data


@pytest.mark.parametrize("data, error, words", [
    (with_(agents=None), InputError, "missing key 'n_agents'"),
    (with_(agents="ten"), InputError, "n_agents must be a number, got str"),
    (with_(agents=10.5), InputError, "n_agents must be an integer >= 2"),
    (with_(n_agents=12), InputError, "both 'n_agents' and its format-version-1 name 'agents'"),
    (with_(horizon=0), InputError, "horizon must be an integer >= 1"),
    (with_(radii=[10, -1]), InputError, "radii[1] must be a finite number > 0"),
    (with_(kappa=[1, 2]), InputError, "kappa must be three numbers"),
    (with_(alpha=True), InputError, "alpha must be a number, got bool"),
    (with_(planner="greedy"), InputError, "planner must be one of"),
    (with_(colour="red"), InputError, "unknown key 'colour'"),
    (with_(format_version=99), FileFormatError, "format_version 99"),
    (with_(hid={"Q": 1, "R": 0, "Qf": 1}), ProblemError, "R is not positive definite"),
    (with_(current={"vertices": [[0, 0], [1, 1], [1, 0], [0, 1.5]], "scale": 1,
                    "theta_deg": 0, "centroid": [0, 0]}), PolygonError, "polygon is not simple"),
    (with_(current={"vertices": [[0, 0], [1, 1]], "scale": 1, "theta_deg": 0,
                    "centroid": [0, 0]}), PolygonError, "at least 3"),
    (with_(desired={"vertices": [[0, 0], [4, 0], [2, 3]], "scale": 1, "theta_deg": 0}),
     InputError, "missing key 'centroid'"),
    (with_(desired={"vertices": [[0, 0], [4, 0], [2, 3]], "scale": -2, "theta_deg": 0,
                    "centroid": [0, 0]}), InputError, "desired.scale must be a finite number > 0"),
])
def test_bad_scenarios_raise_specific_errors(data, error, words):
    with pytest.raises(error) as info:
        scenario_from_dict(data, source="s.json")
    assert words in str(info.value)


def test_nan_in_file_is_rejected(tmp_path):
    text = json.dumps(SMALL).replace('"kp": 0.03', '"kp": NaN')
    with pytest.raises(InputError, match="NaN is not a JSON number"):
        load_scenario(write(tmp_path, text))


def test_round_trip_and_shipped_examples():
    from pathlib import Path

    sc = scenario_from_dict(SMALL)
    again = scenario_from_dict(sc.to_dict())
    assert again.to_dict() == sc.to_dict()
    examples = sorted(Path(__file__).resolve().parents[1].glob("examples/scenario_*.json"))
    assert any(p.name == "scenario_paper.json" for p in examples)
    for path in examples:
        load_scenario(path)
    paper = load_scenario(Path(__file__).resolve().parents[1] / "examples/scenario_paper.json")
    assert paper.agents == 50 and paper.horizon == 8
    assert list(paper.radii) == [10, 40, 150] and paper.kappa == (1e6, 0.05, 2e4)
    assert paper.desired.scale == 11.6 and paper.desired.theta == pytest.approx(np.radians(50))
    from hsiopt.hid.shapes import polygon_area

    assert abs(polygon_area(paper.current.vertices)) == pytest.approx(40.0)


@pytest.mark.parametrize("data", [with_(agents=None), with_(planner=3), "{not json"])
def test_cli_bad_scenario_is_one_line_exit_2(tmp_path, capsys, data):
    path = write(tmp_path, data)
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hsiopt plan: error:")
    assert main(["run", str(path), "--out", str(tmp_path / "r.json")]) == 2


def test_cli_missing_file_exit_2(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "nope.json")]) == 2
    assert "error" in capsys.readouterr().err


def test_plan_json_output(tmp_path, capsys):
    path = write(tmp_path, SMALL)
    assert main(["plan", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["l"] for s in out["steps"]] == [0, 1, 2, 3]
    assert len(out["modes"]) == 3
    for step in out["steps"]:
        assert len(step["mode_costs"]) == 3
        assert set(step) >= {"l", "scale", "theta_deg", "centroid", "vertices", "mode", "mode_costs"}
        assert step["mode_costs"][step["mode"]] is not None
    assert out["steps"][0]["scale"] == 1.0
    assert 25 < out["steps"][-1]["theta_deg"] < 30
    total = out["hid_cost"] + sum(
        s["mode_costs"][s["mode"]] for s in out["steps"][1:])
    assert out["cost"] == pytest.approx(total, rel=1e-12)


def test_run_writes_traces_and_the_errors_are_the_papers(tmp_path, capsys):
    from hsiopt.interpreter import interpret

    path = write(tmp_path, SMALL)
    out = tmp_path / "result.json"
    assert main(["run", str(path), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    record = json.loads(out.read_text())
    assert record["format_version"] == 1 and record["kind"] == "hsiopt-run"
    ex = record["execution"]
    T, N = SMALL["steps_per_goal"], SMALL["horizon"]
    assert len(ex["formation_error"]) == N * T + 1 == len(ex["centroid_error"])
    assert len(ex["mode"]) == N * T and ex["goal"][0] == 1 and ex["goal"][-1] == N
    assert ex["position_steps"][0] == 0 and ex["position_steps"][-1] == N * T
    assert np.array(ex["positions"]).shape == (len(ex["position_steps"]), 12, 2)
    assert summary["final_formation_error"] == pytest.approx(ex["formation_error"][-1])
    # independent check of e^f and e^c at the end against the last goal
    sc = load_scenario(path)
    plan, result = interpret(sc)
    last = plan.steps[-1]
    target = last.positions
    p = result.final_positions
    assert result.formation_error[-1] == pytest.approx(np.linalg.norm(p - target), rel=1e-9)
    assert result.centroid_error[-1] == pytest.approx(
        np.linalg.norm(p.mean(axis=0) - last.state.centroid), rel=1e-9, abs=1e-12)
    assert np.all(result.mode[: T] == plan.steps[1].mode)
    # the swarm gets closer to each goal while executing it
    fe = result.formation_error
    for l in range(N):
        assert fe[(l + 1) * T] < fe[l * T + 1]


def test_help_does_not_import_heavy_modules():
    code = ("import sys; from hsiopt.cli import main\n"
            "try:\n    main(['plan', '--help'])\nexcept SystemExit:\n    pass\n"
            "try:\n    main(['run', '--help'])\nexcept SystemExit:\n    pass\n"
            "bad = [m for m in ('casadi', 'scipy', 'cvxpy', 'matplotlib') if m in sys.modules]\n"
            "print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_paper_switching_is_reproduced_with_smaller_drawn_shapes():
    """docs/planner.md: with the shapes at 0.6x, the switches are the paper's (1->2 at l=2, 2->3 at l=7)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    plan = load_scenario(root / "examples/scenario_paper_switching.json").plan()
    assert plan.modes.tolist() == [0, 1, 1, 1, 1, 1, 2, 2]
    assert plan.switch_steps() == [(2, 0, 1), (7, 1, 2)]
    paper = load_scenario(root / "examples/scenario_paper.json").plan()
    assert paper.switch_steps() == [(1, 0, 1), (4, 1, 2)]
