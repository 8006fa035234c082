"""The GUI without a screen: synthesized matplotlib events on the real app objects, scripted
sessions through the CLI, RESULT.json's contract, bad input and faults."""

import json
import subprocess
import sys

import numpy as np
import pytest
from _scenarios import small_scenario

from hsiopt.cli import main

SMALL = small_scenario()
DRAW = [(0.1, 0.1), (0.6, 0.15), (0.55, 0.5), (0.15, 0.45)]


def session(*extra, draw=DRAW, centroid=(0.6, 0.55)):
    events, t = [], 0.0
    for x, y in draw:
        events.append({"t": t, "type": "click", "panel": "desired", "x": x, "y": y, "button": "left"})
        t += 0.3
    events.append({"t": t, "type": "click", "panel": "desired", "x": 0.5, "y": 0.9, "button": "right"})
    for panel, step in (("rotation", 1), ("rotation", 1), ("rotation", -1), ("rotation", 1),
                        ("scaling", -1), ("scaling", 1), ("scaling", 1)):
        t += 0.2
        events.append({"t": t, "type": "scroll", "panel": panel, "x": 0.5, "y": 0.5, "step": step})
    t += 0.5
    events.append({"t": t, "type": "click", "panel": "environment", "x": centroid[0],
                   "y": centroid[1], "button": "left"})
    return {"events": events + list(extra)}


@pytest.fixture
def small_scenario(tmp_path):
    path = tmp_path / "small.json"
    path.write_text(json.dumps(SMALL))
    return path


def new_app(scenario_dict=SMALL, events=None):
    from hsiopt.gui.app import GuiApp, _agg_figure, make_loop
    from hsiopt.gui.inputs import MouseInput, ScriptedMouse
    from hsiopt.scenario import scenario_from_dict

    loop = make_loop(scenario_from_dict(json.loads(json.dumps(scenario_dict))), threaded=False)
    pointer = MouseInput() if events is None else ScriptedMouse(events)
    return GuiApp(_agg_figure(), loop, pointer, headless=True)


def mouse(app, name, panel, px, py, **kw):
    """A matplotlib event at a panel point, processed by the canvas like a real one."""
    from matplotlib.backend_bases import MouseEvent

    x, y = app.view.display_point(panel, px, py)
    event = MouseEvent(name, app.view.canvas, x, y, **kw)
    event.x, event.y = x, y
    app.view.canvas.callbacks.process(name, event)


def test_synthesized_matplotlib_events_drive_the_real_app():
    from matplotlib.backend_bases import MouseButton

    app = new_app()
    editor, loop = app.loop.editor, app.loop
    app.frame(0.0)
    mouse(app, "motion_notify_event", "rotation", 0.5, 0.5)
    assert app.view.hover == "rotation"  # hovering selects (highlights) the panel
    app.frame(0.1)
    assert app.view._highlight.get_visible()
    for x, y in DRAW:
        mouse(app, "button_press_event", "desired", x, y, button=MouseButton.LEFT)
    mouse(app, "button_press_event", "desired", 0.9, 0.9, button=MouseButton.RIGHT)
    np.testing.assert_allclose(editor.panel_points, DRAW, atol=1e-12)
    for _ in range(3):
        mouse(app, "scroll_event", "rotation", 0.5, 0.5, button="up", step=1)
    mouse(app, "scroll_event", "scaling", 0.5, 0.5, button="down", step=-1)
    assert editor.theta_deg == pytest.approx(30.0 + 15.0)
    assert editor.scale == pytest.approx(2.0 / 1.1)
    mouse(app, "motion_notify_event", "environment", 0.5, 0.5)
    mouse(app, "button_press_event", "environment", 0.62, 0.4, button=MouseButton.LEFT)
    assert loop.planning or loop.executing
    t = 1.0
    while app.frame(t) is None:
        t += 1 / 30
    result = app.result()
    assert result["completed"]
    assert result["final_errors"]["formation"] < 0.5 * result["initial_errors"]["formation"]
    assert result["timing"]["frames"] > 10 and result["timing"]["first_goal_drawn_s"] > 0
    kinds = [(e["kind"], e["panel"]) for e in result["events"] if e["kind"] != "move"]
    assert kinds.count(("click", "desired")) == 5 and kinds.count(("scroll", "rotation")) == 3


def test_keys_toggle_the_edges():
    from matplotlib.backend_bases import KeyEvent

    app = new_app()
    app.frame(0.0)
    event = KeyEvent("key_press_event", app.view.canvas, "e", 10, 10)
    app.view.canvas.callbacks.process("key_press_event", event)
    assert app.view.show_edges


def test_result_contract(tmp_path, small_scenario, capsys):
    script = tmp_path / "session.json"
    script.write_text(json.dumps(session()))
    out = tmp_path / "result.json"
    assert main(["gui", "--headless", "--script", str(script), "--scenario", str(small_scenario),
                 "--out", str(out)]) == 0
    capsys.readouterr()
    result = json.loads(out.read_text())
    intention = result["intention"]
    assert result["completed"] is True
    # vertices: the axis-aligned affine image of the clicked fractions (panel 0..10 drawn units)
    x0, x1, y0, y1 = intention["desired_extent"]
    expected = [[x0 + fx * (x1 - x0), y0 + fy * (y1 - y0)] for fx, fy in intention["panel_points"]]
    np.testing.assert_allclose(intention["vertices"], expected, atol=1e-12)
    np.testing.assert_allclose(intention["panel_points"], DRAW, atol=1e-9)
    # theta^d = theta0 + net steps x step; s^d = s0 x step^(net steps)
    assert intention["theta0_deg"] == pytest.approx(30.0) and intention["scale0"] == pytest.approx(2.0)
    assert intention["theta_deg"] == pytest.approx(30.0 + 2 * 5.0)
    assert intention["scale"] == pytest.approx(2.0 * 1.1 ** 1)
    xmin, xmax, ymin, ymax = intention["environment_limits"]
    np.testing.assert_allclose(intention["centroid"], [xmin + 0.6 * (xmax - xmin),
                                                       ymin + 0.55 * (ymax - ymin)], atol=1e-9)
    # the scenario holds the intention and the swarm's current shape, and hsiopt plan accepts it
    desired = result["scenario"]["desired"]
    assert desired["vertices"] == intention["vertices"] and desired["scale"] == intention["scale"]
    assert desired["theta_deg"] == intention["theta_deg"]
    assert desired["centroid"] == intention["centroid"]
    assert result["scenario"]["current"] == SMALL["current"]  # no command yet moved the swarm
    path = tmp_path / "planned.json"
    path.write_text(json.dumps(result["scenario"]))
    assert main(["plan", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == result["plan"]
    for key in ("formation", "centroid"):
        assert result["final_errors"][key] < result["initial_errors"][key]
    assert result["timing"]["frames"] > 0 and result["timing"]["fps_median"] > 0
    assert [e["kind"] for e in result["events"]].count("scroll") == 7


def test_record_then_replay_gives_the_same_intention(tmp_path, small_scenario, capsys):
    script = tmp_path / "session.json"
    script.write_text(json.dumps(session()))
    record = tmp_path / "recorded.json"
    first = tmp_path / "first.json"
    second = tmp_path / "second.json"
    common = ["gui", "--headless", "--scenario", str(small_scenario)]
    assert main(common + ["--script", str(script), "--record", str(record), "--out", str(first)]) == 0
    assert main(common + ["--script", str(record), "--out", str(second)]) == 0
    capsys.readouterr()
    a, b = (json.loads(p.read_text())["intention"] for p in (first, second))
    assert a == b


def test_fewer_than_three_vertices_and_no_shape(tmp_path, small_scenario, capsys):
    events = [
        {"t": 0.0, "type": "click", "panel": "desired", "x": 0.1, "y": 0.1, "button": "left"},
        {"t": 0.1, "type": "click", "panel": "desired", "x": 0.4, "y": 0.1, "button": "left"},
        {"t": 0.2, "type": "click", "panel": "desired", "x": 0.4, "y": 0.1, "button": "right"},
        {"t": 0.3, "type": "click", "panel": "environment", "x": 0.5, "y": 0.5, "button": "left"},
    ]
    script = tmp_path / "s.json"
    script.write_text(json.dumps({"events": events}))
    out = tmp_path / "r.json"
    assert main(["gui", "--headless", "--script", str(script), "--scenario", str(small_scenario),
                 "--out", str(out)]) == 0
    capsys.readouterr()
    result = json.loads(out.read_text())
    assert result["completed"] is False and result["plan"] is None
    assert result["intention"]["vertices"] is None
    assert "no desired shape" in result["status"]


def test_closing_mid_execution_is_not_completed():
    app = new_app(events=None)
    editor = app.loop.editor
    for x, y in DRAW:
        editor.add_vertex(x, y)
    editor.right_click()
    editor.set_centroid(0.6, 0.5)
    app.loop.request_plan()
    for k in range(5):
        app.frame(k / 30)
    assert app.loop.executing
    result = app.result()  # what the window writes when it is closed now
    assert result["completed"] is False
    assert result["final_errors"]["step"] == app.loop.execution.t > 0
    assert result["plan"] is not None


@pytest.mark.parametrize("event, words", [
    ({"t": 0, "type": "click", "panel": "sofa", "x": 0.1, "y": 0.1, "button": "left"}, "unknown panel"),
    ({"t": 0, "type": "wiggle", "panel": "desired", "x": 0.1, "y": 0.1}, "unknown event kind"),
    ({"t": 0, "type": "move", "panel": "desired", "x": -0.1, "y": 0.1}, "[0, 1]"),
])
def test_bad_sessions_exit_2_with_one_line(tmp_path, event, words, capsys):
    script = tmp_path / "s.json"
    script.write_text(json.dumps({"events": [event]}))
    out = tmp_path / "r.json"
    assert main(["gui", "--headless", "--script", str(script), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "event 0" in err[0] and words in err[0]
    assert not out.exists()


def test_unsorted_session_through_a_real_process(tmp_path):
    script = tmp_path / "s.json"
    events = [{"t": 1.0, "type": "move", "panel": "desired", "x": 0.1, "y": 0.1},
              {"t": 0.5, "type": "move", "panel": "desired", "x": 0.2, "y": 0.1}]
    script.write_text(json.dumps({"events": events}))
    done = subprocess.run([sys.executable, "-m", "hsiopt", "gui", "--headless", "--script", str(script)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "event 1" in done.stderr and "not sorted" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("argv, words", [
    (["gui", "--headless"], "--headless needs --script"),
    (["gui", "--input", "joystick", "--headless", "--script", "S"], None),
    (["gui", "--scale-step", "1.0", "--headless"], "--scale-step must be > 1"),
])
def test_bad_options(tmp_path, argv, words, capsys):
    if "S" in argv:
        script = tmp_path / "s.json"
        script.write_text(json.dumps(session()))
        argv = [str(script) if a == "S" else a for a in argv]
        words = "unknown --input 'joystick'"
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_output_never_overwrites_an_input(tmp_path, capsys):
    script = tmp_path / "s.json"
    script.write_text(json.dumps(session()))
    before = script.read_text()
    assert main(["gui", "--headless", "--script", str(script), "--out", str(script)]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert script.read_text() == before


def test_an_unreachable_armband_says_so_and_suggests_synthetic(tmp_path, capsys):
    from hsiopt.myo.gestures import GestureHMM
    from hsiopt.myo.samples import GESTURES

    rng = np.random.default_rng(0)
    model = GestureHMM().fit_frames(rng.normal(size=(500, 8)) + np.repeat(np.eye(5, 8) * 5, 100, 0),
                                    np.repeat(np.arange(len(GESTURES)), 100))
    path = tmp_path / "model.json"
    model.save(path)
    assert main(["gui", "--input", "myo:00:11:22:33:44:55", "--model", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--input synthetic" in err[0]


def test_a_dropped_armband_shows_keeps_the_intention_and_recovers():
    import time

    from hsiopt.errors import DeviceError
    from hsiopt.gui.app import GuiApp, _agg_figure, make_loop
    from hsiopt.gui.inputs import LiveArmband, layout_point
    from hsiopt.myo.events import PointerEvent
    from hsiopt.scenario import scenario_from_dict

    clicks = [layout_point("desired", x, y) for x, y in DRAW]
    gate = {"second": False}

    class Source:
        def __init__(self, fail):
            self.fail = fail

        def blocks(self):
            yield from range(2)
            if self.fail:
                raise DeviceError("link lost")
            while True:
                time.sleep(0.01)
                yield None

    class Decoder:
        """Turns block k into a click on vertex k (what the intention decoder would emit)."""

        def __init__(self):
            self.frames = []
            self.offset = 2 if gate["second"] else 0
            gate["second"] = True

        def feed(self, block):
            if block is None:
                return []
            x, y = clicks[self.offset + block]
            return [PointerEvent(0.0, "click", x, y, "left")]

    sources = [Source(fail=True), Source(fail=False)]  # the band drops, then streams again
    armband = LiveArmband(lambda: sources.pop(0), Decoder, retry_s=0.3)
    loop = make_loop(scenario_from_dict(json.loads(json.dumps(SMALL))), threaded=False)
    app = GuiApp(_agg_figure(), loop, armband, headless=True)
    statuses, shown = [], []
    deadline = time.time() + 20
    while time.time() < deadline and len(loop.editor.drawing) < 4:
        app.frame(time.time())
        statuses.append(armband.feedback(0.0)["input_status"])
        shown.append(app.view._status_text.get_text())
        time.sleep(0.01)
    armband.close()
    # the status line shows armband.status every frame; its history:
    assert [s.split(" (")[0] for _, s in armband.log] == ["streaming", "disconnected", "streaming"]
    assert armband.log[1][1].startswith("disconnected (link lost); the intention is kept")
    assert statuses[-1] == "streaming" and armband.disconnects == 1
    assert not shown[-1].startswith("ARMBAND")  # recovered: the status line is the loop's again
    # while the link is down the status line says so (deterministic: the feedback of that moment)
    app.view.feedback = {"input_status": armband.log[1][1]}
    app.view.update()
    assert app.view._status_text.get_text().startswith("ARMBAND disconnected (link lost)")
    np.testing.assert_allclose(loop.editor.drawing, DRAW, atol=1e-12)  # kept across the drop


def test_tracing_task_headless_matches_an_independent_metric(tmp_path, capsys):
    from shapely.geometry import Point, Polygon

    from hsiopt.tracing import target_pentagon

    out = tmp_path / "tracing.json"
    assert main(["gui", "--task", "tracing", "--input", "synthetic", "--headless", "--seconds", "12",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    result = json.loads(out.read_text())
    samples = np.array(result["samples"])
    assert result["completed"] and len(samples) == 12 * 50 + 1
    np.testing.assert_allclose(np.diff(samples[:, 0]), 0.02, atol=1e-9)
    boundary = Polygon(target_pentagon()).exterior
    distance = np.array([boundary.distance(Point(p)) for p in samples[:, 1:]])
    assert result["metrics"]["average_error"] == pytest.approx(distance.mean(), rel=1e-9)
    assert result["metrics"]["total_error"] == pytest.approx(distance.sum(), rel=1e-9)
    # the simulated hand (hsiopt.myo.human) goes round the pentagon at its own tempo
    from hsiopt.gui.tracing_task import tracing_hand
    from hsiopt.tracing import loops_completed

    _, hand, _ = tracing_hand(13.0, seed=0)
    assert abs(result["metrics"]["loops"] - loops_completed(hand[: 12 * 50 + 1], target_pentagon())) <= 1


def test_synthetic_user_draws_through_the_decoder(tmp_path, small_scenario, capsys):
    triangle = DRAW[:3]
    events = [{"t": 0.0, "type": "click", "panel": "desired", "x": x, "y": y, "button": "left"}
              for x, y in triangle]
    events += [{"t": 0.0, "type": "click", "panel": "desired", "x": 0.5, "y": 0.9, "button": "right"},
               {"t": 0.0, "type": "scroll", "panel": "rotation", "x": 0.5, "y": 0.5, "step": 1},
               {"t": 0.0, "type": "click", "panel": "environment", "x": 0.6, "y": 0.5,
                "button": "left"}]
    script = tmp_path / "session.json"
    script.write_text(json.dumps({"events": events}))
    out = tmp_path / "r.json"
    assert main(["gui", "--headless", "--input", "synthetic", "--script", str(script),
                 "--scenario", str(small_scenario), "--seed", "3", "--out", str(out)]) == 0
    capsys.readouterr()
    result = json.loads(out.read_text())
    user = result["synthetic_user"]
    assert [g for _, g in user["intended"]] == ["fist"] * 3 + ["spread", "wave_up", "fist"]
    clicked = [e for e in result["events"] if e["kind"] == "click" and e["panel"] == "desired"]
    assert all(e["source"] == "armband" and e["gesture"] in ("fist", "spread") for e in clicked)
    # the decoded vertices are where the simulated user pointed, to within the decoder's error
    np.testing.assert_allclose(result["intention"]["panel_points"], triangle, atol=0.06)
    assert result["intention"]["theta_steps"] == 1
    assert result["completed"]
