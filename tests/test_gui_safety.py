"""The safety overlay of the GUI's environment panel (issue 15): d_safe and the closest pair."""

import json

import numpy as np
import pytest
from _scenarios import small_scenario
from scipy.spatial.distance import pdist, squareform

from hsiopt.cli import main

SMALL = small_scenario()


def session():
    """Draw a quadrilateral, close it, scroll, click a centroid (as test_gui_headless.py)."""
    events, t = [], 0.0
    for x, y in [(0.1, 0.1), (0.6, 0.15), (0.55, 0.5), (0.15, 0.45)]:
        events.append({"t": t, "type": "click", "panel": "desired", "x": x, "y": y,
                       "button": "left"})
        t += 0.3
    events.append({"t": t, "type": "click", "panel": "desired", "x": 0.5, "y": 0.9,
                   "button": "right"})
    for panel, step in (("rotation", 1), ("scaling", 1)):
        t += 0.2
        events.append({"t": t, "type": "scroll", "panel": panel, "x": 0.5, "y": 0.5, "step": step})
    events.append({"t": t + 0.5, "type": "click", "panel": "environment", "x": 0.6, "y": 0.55,
                   "button": "left"})
    return {"events": events}


def test_overlay_shows_the_closest_pair_of_the_swarm(tmp_path):
    from hsiopt.gui.app import make_loop, run_headless
    from hsiopt.gui.inputs import ScriptedMouse
    from hsiopt.gui.safety_overlay import SafetyOverlay
    from hsiopt.gui.session import session_from_dict
    from hsiopt.scenario import scenario_from_dict

    scenario = scenario_from_dict({**SMALL, "safety": {"radius": 0.4}})
    loop = make_loop(scenario, threaded=False)
    app = run_headless(loop, ScriptedMouse(session_from_dict(session())), exit_after_execution=True,
                       frames_dir=tmp_path)
    overlays = [o for o in app.view.overlays if isinstance(o, SafetyOverlay)]
    assert len(overlays) == 1
    overlay = overlays[0]
    positions = np.asarray(loop.swarm.positions)
    distances = squareform(pdist(positions))
    np.fill_diagonal(distances, np.inf)
    i, j = np.unravel_index(np.argmin(distances), distances.shape)
    assert overlay.closest[0] == pytest.approx(distances.min(), rel=1e-12)
    assert set(overlay.closest[1]) == {i, j}
    assert np.array_equal(overlay._pair.get_xydata(), positions[[min(i, j), max(i, j)]])
    assert overlay._bodies.get_offsets().shape == positions.shape
    assert "d_safe = 0.4" in overlay._text.get_text()
    guard = loop.execution.safety_filter
    assert guard is not None and guard.steps > 0 and guard.min_distance >= 0.4 - 1e-6
    assert list(tmp_path.glob("frame_*.png"))


def test_gui_cli_takes_a_safety_radius(tmp_path, capsys):
    scenario = tmp_path / "small.json"
    scenario.write_text(json.dumps(SMALL))
    script = tmp_path / "session.json"
    script.write_text(json.dumps(session()))
    assert main(["gui", "--headless", "--script", str(script), "--scenario", str(scenario),
                 "--safety-radius", "0.4", "--exit-after-execution", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["scenario"]["safety"]["radius"] == 0.4
