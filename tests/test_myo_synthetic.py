"""Synthetic armband: schedules, signal statistics against the generative model, the source API."""

import numpy as np
import pytest

from hsiopt.errors import InputError
from hsiopt.myo.samples import GESTURES, ArmbandSource, EmgBlock, ImuBlock, split_blocks
from hsiopt.myo.synthetic import (
    SyntheticArmband,
    calibration_schedule,
    random_schedule,
    random_session,
    schedule_labels,
    synthesize_emg,
)


def test_calibration_schedule_is_the_papers_protocol():
    schedule = calibration_schedule()
    assert len(schedule) == 20
    assert [g for g, _ in schedule] == list(GESTURES) * 4
    assert all(d == 3.0 for _, d in schedule)
    per_gesture = {g: sum(d for h, d in schedule if h == g) for g in GESTURES}
    assert per_gesture == {g: 12.0 for g in GESTURES}
    # a custom order and a total that is not a multiple: the last one is cut
    short = calibration_schedule(["rest", "fist", "spread", "wave_down", "wave_up"], 2.0, 7.0)
    assert short == [("rest", 2.0), ("fist", 2.0), ("spread", 2.0), ("wave_down", 1.0)]
    with pytest.raises(InputError, match="unknown gesture"):
        calibration_schedule(["fist", "punch"])


def test_random_schedule_any_order_no_repeats_exact_length():
    schedule = random_schedule(300.0, seed=4)
    names = [g for g, _ in schedule]
    assert abs(sum(d for _, d in schedule) - 300.0) < 1e-9
    assert all(a != b for a, b in zip(names, names[1:]))
    assert all(2.0 - 1e-12 <= d <= 6.0 for _, d in schedule[:-1])
    # every ordered pair of distinct gestures shows up: live order is not the calibration order
    pairs = set(zip(names, names[1:]))
    assert len(pairs) >= 15
    assert schedule == random_schedule(300.0, seed=4)


def test_schedule_labels_lookup():
    schedule = [("fist", 1.0), ("rest", 0.5), ("spread", 2.0)]
    t = np.array([0.0, 0.99, 1.0, 1.49, 1.5, 3.49, 3.5])
    expected = [0, 0, 4, 4, 1, 1, -1]
    assert schedule_labels(schedule, t).tolist() == expected


def test_emg_shapes_dtype_and_labels_follow_schedule():
    schedule = [("fist", 2.0), ("rest", 2.0), ("wave_up", 2.0)]
    t, emg, labels = synthesize_emg(schedule, seed=1, onset_jitter=0.1)
    assert emg.dtype == np.int8 and emg.shape == (1200, 8)
    np.testing.assert_allclose(t, np.arange(1200) / 200.0)
    nominal = schedule_labels(schedule, t)
    # the true labels differ from the nominal ones only within the jitter of each change
    differ = np.flatnonzero(labels != nominal)
    assert all(min(abs(t[i] - 2.0), abs(t[i] - 4.0)) <= 0.1 + 1e-9 for i in differ)
    t2, emg2, labels2 = synthesize_emg(schedule, seed=1, onset_jitter=0.1)
    assert np.array_equal(emg, emg2) and np.array_equal(labels, labels2)


def test_channel_std_matches_the_session_pattern():
    """Steady-state std per channel = sqrt(pattern^2 E[m^2] E[e^2] + baseline^2), m the
    log-normal modulation (E[m^2] = exp(depth^2) with the mean-one normalisation), e the effort."""
    session = random_session(3)
    depth, effort = 0.25, 0.15
    for k, name in enumerate(GESTURES):
        _, emg, _ = synthesize_emg([(name, 120.0)], seed=10 + k, session=session,
                                   modulation_depth=depth, effort_sigma=effort,
                                   artifact_rate=0.0)
        x = emg[200:].astype(float)
        measured = x.std(axis=0)
        expected = np.sqrt(session.patterns[k] ** 2 * np.exp(depth ** 2) * np.exp(2 * effort ** 2)
                           + session.baseline_std ** 2)
        if name == "rest":  # rounding adds 1/12 and the effort of one segment is one draw
            np.testing.assert_allclose(measured, np.sqrt(expected ** 2 + 1 / 12), rtol=0.35)
        else:
            # one segment = one effort draw (sigma 0.15): compare the spatial shape exactly-ish
            # and the overall level loosely
            ratio = measured / expected
            assert np.std(np.log(ratio)) < 0.1
            assert 0.6 < np.exp(np.mean(np.log(ratio))) < 1.6
        np.testing.assert_allclose(x.mean(axis=0), session.dc_offset, atol=0.6)


def test_spectrum_is_band_limited_20_90_hz():
    _, emg, _ = synthesize_emg([("fist", 60.0)], seed=2, effort_sigma=0.0, artifact_rate=0.0)
    x = emg.astype(float) - emg.mean(axis=0)
    power = np.abs(np.fft.rfft(x, axis=0)) ** 2
    freq = np.fft.rfftfreq(x.shape[0], d=1 / 200.0)
    in_band = power[(freq >= 18) & (freq <= 92)].sum() / power.sum()
    assert in_band > 0.9
    assert power[freq < 10].sum() / power.sum() < 0.02


def test_motion_artifacts_are_short_jolts():
    clean_t, clean, _ = synthesize_emg([("rest", 30.0)], seed=4, artifact_rate=0.0)
    _, jolted, _ = synthesize_emg([("rest", 30.0)], seed=4, artifact_rate=1.0)
    assert np.abs(clean.astype(int)).max() < 15
    big = np.abs(jolted.astype(int)) >= 20
    assert big.any()
    # few and short: a jolt lasts <= 100 ms, about 30 of them in 30 s
    assert 0.001 < big.any(axis=1).mean() < 0.1


def test_int8_clipping_at_extreme_gain():
    from dataclasses import replace

    session = random_session(0)
    loud = replace(session, patterns=session.patterns * 20)
    _, emg, _ = synthesize_emg([("fist", 5.0)], seed=0, session=loud)
    assert emg.min() == -128 and emg.max() == 127


def test_rotation_rolls_the_electrode_pattern():
    a = random_session(7, rotation=0)
    b = random_session(7, rotation=2)
    # same draws: b's muscle pattern is a's rolled by two electrodes, seen through the same
    # per-electrode contact gains, so the ratio differs per electrode but not per gesture
    ratio = b.patterns / np.roll(a.patterns, 2, axis=1)
    np.testing.assert_allclose(ratio, np.broadcast_to(ratio[0], ratio.shape), rtol=1e-12)
    assert not np.allclose(ratio, 1.0)
    with_gain_one = random_session(7, rotation=2, variability=0.0)
    np.testing.assert_allclose(with_gain_one.patterns,
                               np.roll(random_session(7, variability=0.0).patterns, 2, axis=1))
    assert b.rotation == 2
    assert random_session(7, rotation=True).rotation in (-1, 0, 1)


def test_gestures_differ_where_the_muscles_are():
    session = random_session(0, variability=0.0)
    p = session.patterns
    fist, spread, up, down, rest = p
    assert rest.max() < 0.2 * min(fist.max(), spread.max(), up.max(), down.max())
    assert np.argmax(spread) in (2, 3, 4) and np.argmax(up) in (3, 4, 5)
    assert np.argmax(down) in (7, 0, 1)
    # wave up and spread share muscles (overlap) more than wave up and wave down
    cos = lambda u, v: u @ v / np.linalg.norm(u) / np.linalg.norm(v)  # noqa: E731
    assert cos(up, spread) > cos(up, down) + 0.2


def test_bad_schedules_raise():
    with pytest.raises(InputError, match="unknown gesture"):
        synthesize_emg([("jump", 1.0)], seed=0)
    with pytest.raises(InputError, match="duration"):
        synthesize_emg([("fist", -1.0)], seed=0)
    with pytest.raises(InputError, match="empty"):
        synthesize_emg([], seed=0)


def test_armband_source_blocks():
    band = SyntheticArmband(seed=5, seconds=4.0)
    assert isinstance(band, ArmbandSource)
    blocks = list(band.blocks())
    emg_blocks = [b for b in blocks if isinstance(b, EmgBlock)]
    imu_blocks = [b for b in blocks if isinstance(b, ImuBlock)]
    assert all(len(b) == 2 for b in emg_blocks) and all(len(b) == 1 for b in imu_blocks)
    emg, imu = split_blocks(blocks)
    assert len(emg) == 800 and len(imu) == 200
    np.testing.assert_allclose(np.diff(emg.t), 1 / 200.0)
    np.testing.assert_allclose(np.diff(imu.t), 1 / 50.0)
    times = [b.t[0] for b in blocks]
    assert all(a <= b + 1e-12 for a, b in zip(times, times[1:]))
    np.testing.assert_allclose(np.linalg.norm(imu.quaternion, axis=1), 1.0, atol=1e-9)
    assert np.abs(imu.gyro).max() > 0.1  # the default arm traces a pentagon
    np.testing.assert_allclose(np.linalg.norm(imu.accel, axis=1), 1.0, atol=1e-6)
    assert np.concatenate(band.labels).shape == (800,)
    # reproducible
    again, _ = split_blocks(SyntheticArmband(seed=5, seconds=4.0).blocks())
    assert np.array_equal(again.emg, emg.emg)


def test_still_arm_and_endless_stream():
    band = SyntheticArmband(seed=1, seconds=None, arm_path=False, chunk_seconds=3.0)
    count, last_t, imu = 0, -1.0, []
    for block in band.blocks():
        if isinstance(block, EmgBlock):
            assert block.t[0] > last_t
            last_t = block.t[-1]
            count += len(block)
        else:
            imu.append(block)
        if count >= 200 * 10:
            break
    assert count == 2000 and last_t == pytest.approx(1999 / 200.0)
    assert all(np.array_equal(b.gyro, np.zeros((1, 3))) for b in imu)
    labels = np.concatenate(band.labels)
    assert len(set(labels.tolist())) >= 3
