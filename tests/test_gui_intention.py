"""The intention panels' state (hsiopt.gui.intention) and SESSION.json validation."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsiopt.config import defaults
from hsiopt.errors import FileFormatError, InputError
from hsiopt.gui.intention import DESIRED_EXTENT, IntentionEditor, IntentionSettings
from hsiopt.gui.session import SessionRecorder, session_from_dict

MAX_SCALE_STEPS = defaults["limits.max_scale_steps"]
LIMITS = (-20.0, 140.0, -40.0, 60.0)


def editor(**kw):
    return IntentionEditor(IntentionSettings(theta0_deg=50.0, scale0=11.6, environment_limits=LIMITS,
                                             **kw))


def test_vertices_are_the_affine_image_of_the_clicked_fractions():
    e = editor()
    clicks = [(0.0, 0.0), (0.9, 0.0), (1.0, 0.6), (0.1, 0.7)]
    for fx, fy in clicks:
        e.add_vertex(fx, fy)
    assert e.vertices is None  # not closed yet
    assert e.right_click() == "closed"
    xmin, xmax, ymin, ymax = DESIRED_EXTENT
    expected = [[xmin + fx * (xmax - xmin), ymin + fy * (ymax - ymin)] for fx, fy in clicks]
    np.testing.assert_allclose(e.vertices, expected, rtol=0, atol=1e-12)
    # the paper's desired quadrilateral of examples/scenario_paper.json
    np.testing.assert_allclose(e.vertices, [[0, 0], [9, 0], [10, 6], [1, 7]], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.sampled_from([1, -1]), max_size=30), st.lists(st.sampled_from([1, -1]), max_size=30))
def test_theta_and_scale_follow_the_net_scroll_steps(rotations, scalings):
    e = editor(theta_step_deg=5.0, scale_step=1.1)
    for step in rotations:
        e.rotate(step)
    for step in scalings:
        e.rescale(step)
    assert e.theta_deg == pytest.approx(50.0 + 5.0 * sum(rotations), abs=1e-12)
    assert e.scale == pytest.approx(11.6 * 1.1 ** sum(scalings), rel=1e-12)


def test_centroid_maps_linearly_through_the_environment_limits():
    e = editor()
    assert not e.set_centroid(0.25, 0.75)  # no shape yet: refused, and the panel says why
    assert "no desired shape" in e.messages["environment"]
    for p in [(0, 0), (0.2, 0.2), (0.2, 0.9)]:
        e.add_vertex(*p)
    e.right_click()
    assert e.set_centroid(0.25, 0.75)
    np.testing.assert_allclose(e.centroid, [-20 + 0.25 * 160, -40 + 0.75 * 100])
    state = e.desired_state()
    assert state.theta == pytest.approx(math.radians(50.0))
    assert state.scale == pytest.approx(11.6)


def test_too_few_vertices_are_refused_and_the_last_shape_kept():
    e = editor()
    for p in [(0.1, 0.1), (0.9, 0.1), (0.5, 0.9)]:
        e.add_vertex(*p)
    assert e.right_click() == "closed"
    kept = e.vertices.copy()
    e.add_vertex(0.2, 0.2)
    e.add_vertex(0.3, 0.3)
    assert e.right_click() == "refused"
    assert "at least 3 vertices" in e.messages["desired"]
    assert "kept the last shape" in e.messages["desired"]
    np.testing.assert_array_equal(e.vertices, kept)


def test_self_intersecting_drawing_is_refused():
    e = editor()
    for p in [(0.1, 0.1), (0.9, 0.8), (0.9, 0.1), (0.2, 0.95)]:  # a lopsided bow tie
        e.add_vertex(*p)
    assert e.right_click() == "refused"
    assert "is not simple" in e.messages["desired"]
    assert e.vertices is None


def test_right_click_on_a_closed_shape_clears_it():
    e = editor()
    for p in [(0.1, 0.1), (0.9, 0.1), (0.5, 0.9)]:
        e.add_vertex(*p)
    e.right_click()
    assert e.right_click() == "cleared"
    assert e.vertices is None
    assert e.right_click() == "nothing"


def test_a_double_click_adds_one_vertex():
    e = editor()
    e.add_vertex(0.1, 0.1)
    e.add_vertex(0.1, 0.1)
    assert e.drawing == [(0.1, 0.1)]


def test_scale_steps_are_bounded():
    e = editor()
    for _ in range(MAX_SCALE_STEPS + 5):
        e.rescale(1)
    assert e.scale_steps == MAX_SCALE_STEPS
    assert "limit" in e.messages["scaling"]


@pytest.mark.parametrize("kw, words", [
    ({"scale_step": 1.0}, "scale_step must be > 1"),
    ({"theta_step_deg": 0.0}, "theta_step_deg"),
    ({"environment_limits": (1, 0, 0, 1)}, "environment_limits"),
])
def test_bad_settings(kw, words):
    with pytest.raises(InputError, match=words):
        IntentionSettings(**kw)


def test_fractions_outside_the_panel_are_refused():
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        editor().add_vertex(1.2, 0.5)


# ------------------------------------------------------------------------------- SESSION.json
GOOD = {"t": 0.5, "kind": "click", "panel": "desired", "x": 0.1, "y": 0.2, "button": "left"}


@pytest.mark.parametrize("event, words", [
    ({**GOOD, "panel": "kitchen"}, "event 0 ('click' at t=0.5): unknown panel 'kitchen'"),
    ({**GOOD, "kind": "drag"}, "unknown event kind 'drag'"),
    ({**GOOD, "type": "click"}, "both 'kind' and its old name 'type'"),
    ({**GOOD, "x": 1.5}, "panel fractions in [0, 1]"),
    ({**GOOD, "button": "middle"}, "button 'left' or 'right'"),
    ({"t": 1, "type": "scroll", "panel": "rotation", "x": 0.5, "y": 0.5, "step": 2}, "step +1 or -1"),
    ({"t": 1, "type": "move", "panel": "rotation", "x": 0.5}, "missing key 'y'"),
    ({**GOOD, "colour": "red"}, "unknown key 'colour'"),
    ({**GOOD, "t": float("nan")}, "finite"),
])
def test_bad_session_events_are_named(event, words):
    with pytest.raises(InputError) as info:
        session_from_dict({"events": [event]}, source="s.json")
    assert words in str(info.value)
    assert str(info.value).startswith("s.json: event 0")


def test_unsorted_times_are_refused():
    events = [dict(GOOD, t=2.0), dict(GOOD, t=1.0)]
    with pytest.raises(InputError, match="event 1 .* not sorted"):
        session_from_dict({"events": events})


def test_session_file_level_errors():
    with pytest.raises(FileFormatError):
        session_from_dict([GOOD])
    with pytest.raises(FileFormatError, match="newer"):
        session_from_dict({"format_version": 3, "events": []})
    with pytest.raises(FileFormatError, match="'events' must be a list"):
        session_from_dict({"events": {}})


def test_recorded_sessions_round_trip_and_thin_moves():
    events = session_from_dict({"events": [
        {"t": 0.0, "type": "move", "panel": "desired", "x": 0.1, "y": 0.1},
        {"t": 0.05, "type": "move", "panel": "desired", "x": 0.2, "y": 0.1},   # thinned
        {"t": 0.06, "type": "move", "panel": "rotation", "x": 0.2, "y": 0.1},  # new panel: kept
        {"t": 0.3, "type": "scroll", "panel": "rotation", "x": 0.2, "y": 0.1, "step": -1,
         "gesture": "wave_down", "source": "armband"},
    ]})
    recorder = SessionRecorder(move_interval_s=0.1)
    for event in events:
        recorder.add(event)
    data = json.loads(json.dumps(recorder.to_dict()))
    assert data["format_version"] == 2 and all("kind" in e and "type" not in e for e in data["events"])
    again = session_from_dict(data)  # written as version 2 ("kind"); the input above was version 1
    assert [e.t for e in again] == [0.0, 0.06, 0.3]
    assert again[-1] == events[-1]
