"""EMG window features against a per-window loop with numpy's own reductions; stream == offline."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsiopt.errors import InputError
from hsiopt.myo.features import (
    FeatureSettings,
    FeatureStream,
    emg_features,
    feature_names,
    parse_feature_set,
)
from hsiopt.myo.samples import EmgBlock


def reference(x, W, S, name):
    """Features by looping over windows with numpy's definitions."""
    rows = []
    for a in range(0, x.shape[0] - W + 1, S):
        w = x[a:a + W].astype(float)
        per = {
            "mean": w.mean(axis=0),
            "std": w.std(axis=0),
            "var": w.var(axis=0),
            "mav": np.abs(w).mean(axis=0),
            "rms": np.sqrt((w ** 2).mean(axis=0)),
            "wl": np.abs(np.diff(w, axis=0)).sum(axis=0) / (W - 1),
            "logvar": np.log(w.var(axis=0) + 1 / 12),
        }
        rows.append(np.concatenate([per[p] for p in parse_feature_set(name)]))
    return np.array(rows)


@pytest.fixture(scope="module")
def emg():
    rng = np.random.default_rng(0)
    scale = rng.uniform(1, 40, size=8)
    return np.clip(np.rint(rng.standard_normal((1234, 8)) * scale), -128, 127).astype(np.int8)


@pytest.mark.parametrize("name", ["mean_std", "mav", "rms", "wl", "logvar", "var+mav+wl+rms"])
def test_offline_matches_window_loop(emg, name):
    t, X = emg_features(emg, features=name)
    ref = reference(emg, 200, 40, name)
    assert X.shape == ref.shape
    np.testing.assert_allclose(X, ref, rtol=1e-10, atol=1e-10)
    # frame k ends at sample 40 k + 200: 1.0 s, 1.2 s, ... (5 frames per second)
    np.testing.assert_allclose(t, (np.arange(len(t)) * 40 + 200) / 200.0)
    assert len(t) == (1234 - 200) // 40 + 1


def test_paper_feature_layout_is_means_then_stds(emg):
    _, X = emg_features(emg, features="mean_std")
    assert X.shape[1] == 16
    np.testing.assert_allclose(X[0, :8], emg[:200].mean(axis=0))
    np.testing.assert_allclose(X[0, 8:], emg[:200].astype(float).std(axis=0))
    assert feature_names("mean_std")[:2] == ["mean_0", "mean_1"]
    assert feature_names("mean_std")[8] == "std_0"


def test_window_and_shift_are_configurable(emg):
    t, X = emg_features(emg, features="rms", window_s=0.5, shift_s=0.1)
    np.testing.assert_allclose(X, reference(emg, 100, 20, "rms"), rtol=1e-10)
    assert t[0] == pytest.approx(0.5)
    s = FeatureSettings(window_s=0.25, shift_s=0.05, rate=1000.0)
    assert (s.window_samples, s.shift_samples) == (250, 50)


def test_silent_channel_logvar_is_finite():
    x = np.zeros((400, 8), dtype=np.int8)
    _, X = emg_features(x, features="logvar")
    np.testing.assert_allclose(X, np.log(1 / 12))


@settings(max_examples=25, deadline=None)
@given(
    sizes=st.lists(st.integers(1, 97), min_size=1, max_size=40),
    name=st.sampled_from(["mean_std", "mav+wl", "logvar", "rms"]),
    seed=st.integers(0, 2**16),
)
def test_stream_equals_offline_bit_for_bit(sizes, name, seed):
    rng = np.random.default_rng(seed)
    n = sum(sizes) + 300
    x = np.clip(np.rint(rng.standard_normal((n, 8)) * 30), -128, 127).astype(np.int8)
    t_off, X_off = emg_features(x, features=name, window_s=0.5, shift_s=0.15)
    stream = FeatureStream(features=name, window_s=0.5, shift_s=0.15)
    got, pos = [], 0
    for size in [*sizes, 300]:
        got.extend(stream.push(EmgBlock(t=np.zeros(size), emg=x[pos:pos + size])))
        pos += size
    assert len(got) == len(t_off)
    assert np.array_equal(np.array([g[0] for g in got]), t_off)
    assert np.array_equal(np.array([g[1] for g in got]), X_off)


def test_stream_long_run_has_bounded_memory():
    stream = FeatureStream()
    rng = np.random.default_rng(1)
    capacity = stream._buffer.shape[0]
    frames = 0
    for _ in range(3000):
        frames += len(stream.push(rng.integers(-50, 50, size=(2, 8), dtype=np.int8)))
    assert stream._buffer.shape[0] == capacity
    assert frames == (6000 - 200) // 40 + 1


def test_bad_input():
    with pytest.raises(InputError, match="too short"):
        emg_features(np.zeros((199, 8), dtype=np.int8))
    with pytest.raises(InputError, match="shape"):
        emg_features(np.zeros((300, 7)))
    bad = np.zeros((300, 8))
    bad[10, 3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        emg_features(bad)
    with pytest.raises(InputError, match="unknown feature"):
        emg_features(np.zeros((300, 8)), features="zero_crossings")
    with pytest.raises(InputError, match="window_s"):
        FeatureSettings(window_s=0.0)
    with pytest.raises(InputError, match="NaN"):
        FeatureStream().push(bad)
