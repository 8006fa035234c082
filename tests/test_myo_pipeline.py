"""Intention decoder pipeline: one time-ordered event stream from EMG frames and IMU moves.

Most tests use a stand-in gesture classifier on "coded" EMG (channel k is 40 while gesture k of
GESTURES is held, 0 otherwise; rest is all zero), so the expected events can be computed
independently: window means by plain numpy, the gesture → event rule by
:func:`map_gestures_to_events`, and positions from an offline Kalman run over the whole IMU block.
"""

import math

import numpy as np
import pytest

from hsiopt.errors import InputError
from hsiopt.myo.arm_motion import pentagon, simulate_arm_imu
from hsiopt.myo.events import map_gestures_to_events
from hsiopt.myo.features import FeatureSettings
from hsiopt.myo.kalman import ArmDecoder, decode_arm
from hsiopt.myo.pipeline import (
    IntentionDecoder,
    decode_events,
    decode_recording,
    decode_session,
    match_gesture_events,
    summarize_events,
)
from hsiopt.myo.samples import GESTURES, EmgBlock, ImuBlock

SCHEDULE = [("rest", 2.0), ("fist", 2.0), ("rest", 1.5), ("spread", 2.5), ("wave_up", 2.0),
            ("rest", 1.0), ("wave_down", 1.6), ("fist", 0.3), ("rest", 1.1)]


def code_to_gesture(channel_means):
    """Stand-in classifier rule: the dominant coded channel, rest if none is above half."""
    m = np.asarray(channel_means[:4], dtype=float)
    return GESTURES[int(np.argmax(m))] if m.max() >= 20.0 else "rest"


def classify(frame):
    """Stand-in frame decoder on mean_std features (the first 8 values are channel means)."""
    return code_to_gesture(frame[:8])


def coded_streams(schedule=SCHEDULE, t0=0.0, seed=0):
    ends = np.cumsum([d for _, d in schedule])
    n_emg = int(round(ends[-1] * 200))
    t_emg = t0 + np.arange(n_emg) / 200.0
    idx = np.searchsorted(ends, np.arange(n_emg) / 200.0, side="right")
    codes = np.array([GESTURES.index(g) for g, _ in schedule])[np.minimum(idx, len(schedule) - 1)]
    emg = np.zeros((n_emg, 8), dtype=np.int8)
    active = codes < 4
    emg[np.flatnonzero(active), codes[active]] = 40
    emg[:, 6] = np.random.default_rng(seed).integers(-20, 20, n_emg)
    t_imu = t0 + np.arange(int(round(ends[-1] * 50))) / 50.0
    q, a, g = simulate_arm_imu(t_imu - t0, pentagon(), path_kind="polygon", orientation_noise_deg=1.0,
                               gyro_noise_dps=1.0, seed=seed)
    return EmgBlock(t_emg, emg), ImuBlock(t_imu, q, a, g)


def blocks_in_arrival_order(emg, imu, emg_block=2, imu_block=1, emg_delay=0.0, imu_delay=0.0):
    items = []
    for i in range(0, len(emg), emg_block):
        b = EmgBlock(emg.t[i:i + emg_block], emg.emg[i:i + emg_block])
        items.append((b.t[-1] + emg_delay, 0, b))
    for i in range(0, len(imu), imu_block):
        b = ImuBlock(imu.t[i:i + imu_block], imu.quaternion[i:i + imu_block],
                     imu.accel[i:i + imu_block], imu.gyro[i:i + imu_block])
        items.append((b.t[-1] + imu_delay, 1, b))
    items.sort(key=lambda x: (x[0], x[1]))
    return [b for _, _, b in items]


def expected_events(emg, imu, window=200, shift=40):
    """Independent expectation for clicks/scrolls: frames, positions, mapping."""
    n_frames = (len(emg) - window) // shift + 1
    starts = np.arange(n_frames) * shift
    means = np.array([emg.emg[s:s + window].astype(float).mean(axis=0) for s in starts])
    times = emg.t[starts + window - 1]
    gestures = [code_to_gesture(m) for m in means]
    pointer = decode_arm(imu).pointer
    k = np.searchsorted(imu.t, times, side="right") - 1
    positions = [(pointer[i, 0], pointer[i, 1]) if i >= 0 else (math.nan, math.nan) for i in k]
    return map_gestures_to_events(times, gestures, positions)


def _decoder(**kw):
    return IntentionDecoder(classify, features=FeatureSettings(features="mean_std"), **kw)


def _actions(events):
    return [e for e in events if e.kind != "move"]


def _same_events(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert (x.t, x.kind, x.button, x.step, x.gesture) == (y.t, y.kind, y.button, y.step, y.gesture)
        np.testing.assert_allclose([x.x, x.y], [y.x, y.y], atol=1e-9)


@pytest.mark.parametrize(
    "arrival",
    [
        dict(),
        dict(emg_delay=0.3),                      # EMG arrives in late bursts
        dict(imu_delay=0.25, imu_block=5),        # IMU arrives late
        dict(emg_block=40, imu_block=10),         # replay-sized blocks
    ],
)
def test_events_match_independent_expectation_whatever_the_arrival(arrival):
    emg, imu = coded_streams()
    blocks = blocks_in_arrival_order(emg, imu, **arrival)
    events = list(_decoder().run(blocks))
    times = [e.t for e in events]
    assert times == sorted(times)
    moves = [e for e in events if e.kind == "move"]
    assert len(moves) == len(imu)
    expected = expected_events(emg, imu)
    # fist, spread, wave_up, wave_down fire; the 0.3 s fist does not
    assert [e.gesture for e in expected] == ["fist", "spread", "wave_up", "wave_down"]
    _same_events(_actions(events), expected)
    np.testing.assert_allclose([[e.x, e.y] for e in moves], decode_arm(imu).pointer, atol=1e-9)


def test_batching_gives_the_same_events():
    emg, imu = coded_streams(seed=1)
    blocks = blocks_in_arrival_order(emg, imu)
    live = list(_decoder().run(blocks))
    batched = list(_decoder(batch_s=0.5).run(blocks))
    _same_events(live, batched)


def test_frames_use_the_sources_clock():
    emg, imu = coded_streams(t0=1000.0)
    events = _actions(_decoder().run(blocks_in_arrival_order(emg, imu)))
    _same_events(events, expected_events(emg, imu))
    assert events[0].t > 1000.0


def test_events_are_released_incrementally():
    emg, imu = coded_streams()
    dec = _decoder()
    released_before_end = 0
    for block in blocks_in_arrival_order(emg, imu):
        out = dec.feed(block)
        released_before_end += len(out)
        if out:
            # nothing released can be older than what the other stream has delivered
            assert out[-1].t <= max(dec._emg_t, dec._imu_t)
    assert released_before_end > 0.95 * len(imu)
    dec.finish()


def test_stalled_stream_is_released_after_max_latency_and_order_kept():
    emg, imu = coded_streams()
    # IMU stops after 3 s; EMG goes on
    cut = np.searchsorted(imu.t, 3.0)
    imu_part = ImuBlock(imu.t[:cut], imu.quaternion[:cut], imu.accel[:cut], imu.gyro[:cut])
    dec = _decoder(max_latency_s=0.5)
    events = []
    for block in blocks_in_arrival_order(emg, imu_part):
        events += dec.feed(block)
    # events after the stall came out while the stream was running, not only at the end
    assert any(e.kind == "click" and e.button == "right" for e in events)
    events += dec.finish()
    times = [e.t for e in events]
    assert times == sorted(times)
    later = [e for e in _actions(events) if e.t > 3.0]
    assert later and all(np.isfinite(e.x) for e in later)  # last known position


def test_imu_only_and_emg_only():
    emg, imu = coded_streams()
    moves = decode_events([imu])  # no gesture decoder: EMG ignored, moves only
    assert len(moves) == len(imu) and all(e.kind == "move" for e in moves)
    fewer = decode_events([imu], min_move=0.02)
    assert 0 < len(fewer) < len(moves)
    steps = np.linalg.norm(np.diff([[e.x, e.y] for e in fewer], axis=0), axis=1)
    assert np.all(steps >= 0.02)
    clicks = decode_events([emg], classify, features=FeatureSettings(features="mean_std"))
    assert len(clicks) == 4 and all(math.isnan(e.x) for e in clicks)
    no_arm = decode_events(blocks_in_arrival_order(emg, imu), classify,
                           features=FeatureSettings(features="mean_std"), arm=False)
    assert len(no_arm) == 4


def test_session_history_and_summary():
    emg, imu = coded_streams()
    session = decode_session(blocks_in_arrival_order(emg, imu), classify,
                             features=FeatureSettings(features="mean_std"))
    assert session.track.shape == (len(imu), 3)
    assert len(session.frames) == (len(emg) - 200) // 40 + 1
    assert summarize_events(session.events) == {
        "moves": len(imu), "left_clicks": 1, "right_clicks": 1, "scroll_up": 1, "scroll_down": 1,
    }
    score = match_gesture_events(session.events, SCHEDULE)
    assert score["gestures"] == 5
    assert score["detected"] == 4  # the 0.3 s fist is too short to fire
    assert score["mean_latency_s"] > 0


def test_decode_recording_equals_decoding_the_blocks(tmp_path):
    from hsiopt.myo.recording import Recorder

    emg, imu = coded_streams()
    prefix = tmp_path / "rec"
    with Recorder(prefix, {"source": "test"}) as rec:
        for block in blocks_in_arrival_order(emg, imu, emg_block=20, imu_block=5):
            rec.write(block)
    settings = FeatureSettings(features="mean_std")
    from_disk = decode_recording(prefix, classify, features=settings)
    in_memory = decode_session(blocks_in_arrival_order(emg, imu), classify, features=settings,
                               arm=ArmDecoder())
    # the CSV keeps the IMU at finite precision: same clicks, positions within micrometres
    a, b = _actions(from_disk.events), _actions(in_memory.events)
    assert [(e.t, e.kind, e.button, e.step) for e in a] == [(e.t, e.kind, e.button, e.step) for e in b]
    np.testing.assert_allclose([[e.x, e.y] for e in a], [[e.x, e.y] for e in b], atol=1e-5)


def test_with_a_trained_hmm_on_the_synthetic_armband():
    from hsiopt.myo.gestures import GestureHMM
    from hsiopt.myo.samples import split_blocks
    from hsiopt.myo.synthetic import SyntheticArmband, calibration_schedule

    cal = SyntheticArmband(seed=11, gesture_schedule=calibration_schedule())
    model = GestureHMM().fit_calibration(split_blocks(cal.blocks()).__getitem__(0).emg)
    live = SyntheticArmband(seed=12, seconds=30.0, session=cal.session, arm_path=pentagon())
    events = decode_events(live, model)
    times = [e.t for e in events]
    assert times == sorted(times)
    score = match_gesture_events(events, live.gesture_schedule)
    assert score["detected"] >= 0.7 * score["gestures"]


def test_bad_configuration():
    with pytest.raises(InputError):
        IntentionDecoder(42)
    with pytest.raises(InputError):
        IntentionDecoder(classify, features="mean_std")
    with pytest.raises(InputError):
        IntentionDecoder(arm="kalman")
    with pytest.raises(InputError):
        IntentionDecoder(min_move=-1.0)
    with pytest.raises(InputError):
        _decoder().feed("not a block")
    dec = IntentionDecoder(lambda frame: "thumbs_up", features=FeatureSettings(features="mean_std"))
    emg, _ = coded_streams()
    with pytest.raises(InputError, match="thumbs_up"):
        dec.feed(emg)
