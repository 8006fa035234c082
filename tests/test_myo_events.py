"""Gesture → pointer event mapping with onset/release hysteresis, on hand-built sequences."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsiopt.errors import InputError
from hsiopt.myo.events import GestureEventMapper, PointerEvent, map_gestures_to_events
from hsiopt.myo.samples import GESTURES


def _run(sequence, **kw):
    kw.setdefault("onset_frames", 2)
    words = sequence.split()
    return map_gestures_to_events([0.2 * k for k in range(len(words))], words,
                                  mapper=GestureEventMapper(**kw))


def _kinds(events):
    return [(e.kind, e.button, e.step) for e in events]


def test_paper_mapping():
    events = _run("fist fist rest rest spread spread rest rest wave_up wave_up rest rest "
                  "wave_down wave_down rest rest rest")
    assert _kinds(events) == [("click", "left", 0), ("click", "right", 0),
                              ("scroll", None, 1), ("scroll", None, -1)]
    assert [e.gesture for e in events] == ["fist", "spread", "wave_up", "wave_down"]


def test_held_fist_gives_one_click_at_the_onset_frame():
    events = _run("rest fist fist fist fist fist fist fist rest")
    assert len(events) == 1
    assert events[0].t == pytest.approx(0.4)  # second consecutive fist frame


def test_short_glitch_gives_nothing():
    assert _run("rest fist rest rest spread rest wave_up rest") == []


def test_glitch_inside_a_held_gesture_does_not_re_fire():
    assert len(_run("fist fist fist rest fist fist fist")) == 1
    assert len(_run("fist fist fist spread fist fist fist")) == 1


def test_re_arm_needs_release_frames():
    assert len(_run("fist fist rest rest fist fist")) == 2
    assert len(_run("fist fist rest rest fist fist", release_frames=3)) == 1
    assert len(_run("fist fist rest rest rest fist fist", release_frames=3)) == 2


def test_switching_gestures_without_rest():
    events = _run("fist fist spread spread fist fist")
    assert _kinds(events) == [("click", "left", 0), ("click", "right", 0), ("click", "left", 0)]
    # the mixed frames in between count as absence of the active gesture
    assert len(_run("fist fist rest spread fist fist", release_frames=2)) == 2


def test_onset_frames_one_and_three():
    assert len(_run("rest fist rest fist rest", onset_frames=1, release_frames=1)) == 2
    assert len(_run("fist fist rest fist fist fist", onset_frames=3, release_frames=1)) == 1


def test_scroll_repeat_when_holding_a_wave():
    assert len(_run("wave_up " * 9)) == 1
    events = _run("wave_up " * 9, scroll_repeat_frames=3)
    # fires at frame 2 (onset) then every 3 frames held: frames 5 and 8
    assert [round(e.t, 6) for e in events] == [0.2, 0.8, 1.4]
    assert len(_run("fist " * 9, scroll_repeat_frames=3)) == 1  # clicks never repeat


def test_from_seconds_rounds_up_to_frames():
    m = GestureEventMapper.from_seconds(onset_s=0.4, release_s=0.5, frame_rate=5.0)
    assert (m.onset_frames, m.release_frames) == (2, 3)


def test_default_thresholds():
    m = GestureEventMapper()
    assert (m.onset_frames, m.release_frames) == (2, 2)
    m = GestureEventMapper.from_seconds(frame_rate=10.0)
    assert (m.onset_frames, m.release_frames) == (4, 4)
    seq = "rest fist fist fist rest fist fist fist fist".split()
    events = map_gestures_to_events(range(len(seq)), seq, mapper=m)
    assert [e.t for e in events] == [8]


def test_events_carry_position():
    m = GestureEventMapper(onset_frames=2)
    assert m.update(0.0, "fist", 1.0, 2.0) == []
    (e,) = m.update(0.2, "fist", 3.0, 4.0)
    assert (e.x, e.y) == (3.0, 4.0)
    assert m.active == "fist"


def _runs_reference(gestures, onset):
    """With release_frames = 1 an event fires for every maximal run of a non-rest gesture that is
    at least ``onset`` frames long, at its onset-th frame (independent characterisation)."""
    out = []
    k = 0
    while k < len(gestures):
        j = k
        while j < len(gestures) and gestures[j] == gestures[k]:
            j += 1
        if gestures[k] != "rest" and j - k >= onset:
            out.append((k + onset - 1, gestures[k]))
        k = j
    return out


@settings(max_examples=80, deadline=None)
@given(seq=st.lists(st.sampled_from(GESTURES), max_size=60), onset=st.integers(1, 4))
def test_matches_run_reference_with_release_one(seq, onset):
    events = map_gestures_to_events(list(range(len(seq))), seq,
                                    mapper=GestureEventMapper(onset_frames=onset, release_frames=1))
    assert [(int(e.t), e.gesture) for e in events] == _runs_reference(seq, onset)


@settings(max_examples=60, deadline=None)
@given(seq=st.lists(st.sampled_from(GESTURES), max_size=60), onset=st.integers(1, 3),
       release=st.integers(1, 4))
def test_longer_release_never_adds_events(seq, onset, release):
    def count(r):
        return len(map_gestures_to_events(range(len(seq)), seq,
                                          mapper=GestureEventMapper(onset_frames=onset, release_frames=r)))
    assert count(release) <= count(1)
    assert count(release) <= len(_runs_reference(seq, onset))


def test_pointer_event_validation_and_round_trip():
    e = PointerEvent(1.5, "click", 0.1, -0.2, "left", 0, "fist")
    assert PointerEvent.from_dict(e.to_dict()) == e
    m = PointerEvent.from_dict({"t": 2.0, "kind": "move", "x": None, "y": None})
    assert math.isnan(m.x) and math.isnan(m.y)
    with pytest.raises(InputError):
        PointerEvent(0.0, "drag", 0, 0)
    with pytest.raises(InputError):
        PointerEvent(0.0, "click", 0, 0, None)
    with pytest.raises(InputError):
        PointerEvent(0.0, "scroll", 0, 0, None, 2)
    with pytest.raises(InputError):
        PointerEvent(0.0, "move", 0, 0, "left")
    with pytest.raises(InputError):
        PointerEvent(float("nan"), "move", 0, 0)
    with pytest.raises(InputError):
        PointerEvent.from_dict({"kind": "move"})


def test_bad_mapper_input():
    with pytest.raises(InputError):
        GestureEventMapper(onset_frames=0)
    with pytest.raises(InputError):
        GestureEventMapper(release_frames=1.5)
    with pytest.raises(InputError, match="unknown gesture"):
        GestureEventMapper().update(0.0, "thumbs_up")
    with pytest.raises(InputError):
        map_gestures_to_events([0.0], ["fist", "rest"])
