"""Issue 8, second pass: the time-domain and covariance features against per-window brute force
and scipy, the event metric (spurious onsets) and the one-standard-error choice against cases
worked by hand, and the second real participant (tests/fixtures/real/myo_readings_10000-1.npz)."""

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from hsiopt.errors import InputError
from hsiopt.myo import gesture_selection as sel
from hsiopt.myo.features import (
    FeatureSettings,
    FeatureStream,
    emg_features,
    feature_names,
    log_covariance,
)
from hsiopt.myo.gesture_evaluation import cross_validate
from hsiopt.myo.gestures import GESTURES, GestureHMM

REAL_NPZ = Path(__file__).parent / "fixtures" / "real" / "myo_readings_10000-1.npz"
#: the dataset's gesture codes -> hsiopt's gestures (the paper's gestures stand-ins, as for 60186)
CODE_TO_GESTURE = {7: "fist", 3: "spread", 2: "wave_up", 1: "wave_down", 0: "rest"}
R, F = GESTURES.index("rest"), GESTURES.index("fist")
S = GESTURES.index("spread")


@pytest.fixture(scope="module")
def emg():
    rng = np.random.default_rng(3)
    return np.clip(np.rint(rng.standard_normal((1500, 8)) * 25), -128, 127).astype(np.int8)


def _windows(x, settings):
    W, step = settings.window_samples, settings.shift_samples
    return [x[a:a + W].astype(float) for a in range(0, x.shape[0] - W + 1, step)]


def test_zero_crossings_and_slope_changes_match_a_window_loop(emg):
    settings = FeatureSettings(features="zc+ssc", window_s=0.5, shift_s=0.1)
    _, X = emg_features(emg, settings)
    wins = _windows(emg, settings)
    assert X.shape == (len(wins), 16)
    for k, w in enumerate(wins):
        W = w.shape[0]
        zc = [sum(w[i, c] * w[i + 1, c] < 0 for i in range(W - 1)) / (W - 1) for c in range(8)]
        ssc = [sum((w[i, c] - w[i - 1, c]) * (w[i, c] - w[i + 1, c]) > 0
                   for i in range(1, W - 1)) / (W - 2) for c in range(8)]
        np.testing.assert_allclose(X[k], zc + ssc, rtol=0, atol=1e-12)


@pytest.mark.filterwarnings("ignore:logm result may be inaccurate")
def test_log_covariance_is_scipy_logm_of_the_regularised_window_covariance(emg):
    settings = FeatureSettings(features="logcov", window_s=0.5, shift_s=0.25)
    _, X = emg_features(emg, settings)
    assert X.shape[1] == 36 == len(feature_names("logcov"))
    iu = np.triu_indices(8)
    for k, w in enumerate(_windows(emg, settings)):
        C = np.cov(w, rowvar=False, bias=True) + np.eye(8) / 12.0
        L = scipy.linalg.logm(C).real
        scale = np.where(iu[0] == iu[1], 1.0, np.sqrt(2.0))
        np.testing.assert_allclose(X[k], L[iu] * scale, atol=1e-8)
        # the scaling makes the vector norm the Frobenius norm of logm (log-Euclidean distance)
        assert np.linalg.norm(X[k]) == pytest.approx(np.linalg.norm(L), rel=1e-9)
    # a constant window (all variances zero) is logm(I/12), finite
    flat = log_covariance(np.zeros((1, 8, 8)))
    np.testing.assert_allclose(flat[0][iu[0] == iu[1]], np.log(1 / 12.0))


@pytest.mark.parametrize("name", ["td", "logvar_td", "logcov", "logvar+logcov"])
def test_new_features_stream_equals_offline_bit_for_bit(emg, name):
    t_off, X_off = emg_features(emg, features=name, window_s=0.5, shift_s=0.15)
    stream = FeatureStream(features=name, window_s=0.5, shift_s=0.15)
    got, pos = [], 0
    for size in [1, 7, 97, 3, 200, 61] * 20:
        if pos >= emg.shape[0]:
            break
        got.extend(stream.push(emg[pos:pos + size]))
        pos += size
    assert len(got) == len(t_off)
    assert np.array_equal(np.array([g[1] for g in got]), X_off)


def _frames(*spans):
    """Frame labels from (gesture, length) spans."""
    return np.concatenate([np.full(n, g) for g, n in spans])


@pytest.mark.parametrize("truth,decoded,expected", [
    # exact decoding: no spurious onset, nothing missed
    ([(R, 5), (F, 5), (R, 5)], [(R, 5), (F, 5), (R, 5)], (0, 0)),
    # late and short, but one onset: detected
    ([(R, 5), (F, 5), (R, 5)], [(R, 8), (F, 1), (R, 6)], (0, 0)),
    # an insertion during rest
    ([(R, 5), (F, 5), (R, 5)], [(R, 1), (S, 2), (R, 2), (F, 5), (R, 5)], (1, 0)),
    # the gesture broken into two pieces: the second onset is spurious
    ([(R, 5), (F, 5), (R, 5)], [(R, 5), (F, 2), (R, 1), (F, 2), (R, 5)], (1, 0)),
    # the wrong gesture: spurious and missed
    ([(R, 5), (F, 5), (R, 5)], [(R, 5), (S, 5), (R, 5)], (1, 1)),
    # nothing decoded: missed only
    ([(R, 5), (F, 5), (R, 5)], [(R, 15)], (0, 1)),
    # two true fists bridged by one decoded fist: both detected, never a negative count
    ([(F, 4), (R, 2), (F, 4)], [(F, 10)], (0, 0)),
    # unlabelled frames (-1) inside a gesture neither split it nor make a run of their own
    ([(R, 3), (F, 3), (-1, 2), (F, 3), (R, 3)], [(R, 3), (F, 8), (R, 3)], (0, 0)),
    ([(-1, 3), (R, 3), (F, 3), (R, 3)], [(R, 6), (F, 3), (R, 3)], (0, 0)),
])
def test_event_errors_on_cases_worked_by_hand(truth, decoded, expected):
    assert sel.event_errors(_frames(*decoded), _frames(*truth)) == expected


def test_event_errors_brute_force_on_random_sequences():
    rng = np.random.default_rng(0)
    for _ in range(200):
        truth = np.repeat(rng.integers(0, 5, 6), rng.integers(1, 6, 6))
        decoded = np.where(rng.random(truth.size) < 0.2, rng.integers(0, 5, truth.size), truth)
        dec_runs = [(a, b, g) for a, b, g in sel.runs(decoded) if g != R]
        true_runs = [(a, b, g) for a, b, g in sel.runs(truth) if g != R]
        first_hits = set()
        missed = 0
        for a, b, g in true_runs:
            hits = [i for i, (c, d, h) in enumerate(dec_runs)
                    if h == g and set(range(a, b)) & set(range(c, d))]
            missed += not hits
            first_hits.update(hits[:1])
        assert sel.event_errors(decoded, truth) == (len(dec_runs) - len(first_hits), missed)


def test_one_standard_error_rule():
    # best 0.90 over 400 frames: SE = 0.015, so 0.886 is within it and 0.88 is not
    assert sel.choose_candidate([0.90, 0.886, 0.88], [9, 2, 0], 400) == 1
    # ties in spurious onsets go to the higher accuracy, then to the earlier candidate
    assert sel.choose_candidate([0.89, 0.90, 0.90], [3, 3, 3], 400) == 1
    # a perfect best has SE 0: only perfect candidates are eligible
    assert sel.choose_candidate([1.0, 0.999, 1.0], [5, 0, 4], 1000) == 2
    with pytest.raises(InputError, match="selection_rule"):
        GestureHMM(selection_rule="fewest_errors")


@pytest.fixture(scope="module")
def real_10000():
    data = np.load(REAL_NPZ)
    assert str(data["format"]) == "hsiopt-labelled-emg" and int(data["format_version"]) == 1
    assert float(data["rate_hz"]) == 200.0
    emg, labels = [], []
    for code, name in CODE_TO_GESTURE.items():
        if code == 0:
            continue
        x, y = data[f"emg_{code}"], data[f"label_{code}"]
        assert x.dtype == np.int8 and x.shape == (y.size, 8) and y.size > 3000
        assert set(np.unique(y)) == {0, code}
        # rest, the gesture, rest, the gesture again: two repetitions per file
        assert [int(v) for v, _ in _run_values(y)] == [0, code, 0, code]
        emg.append(x)
        labels.append(np.where(y == 0, GESTURES.index("rest"), GESTURES.index(name)))
    return [np.vstack(emg)], [np.concatenate(labels)]


def _run_values(y):
    change = np.flatnonzero(np.diff(y)) + 1
    return [(y[a], a) for a in np.concatenate([[0], change])]


def test_second_real_participant_cross_validates_with_event_counts(real_10000):
    emg, labels = real_10000
    result = cross_validate(emg, labels, folds="repetition")
    print("real 10000-1:", result["mean"])
    assert "repetition" in result["scheme"] and len(result["folds"]) == 2
    for row in result["folds"]:
        assert row["minutes"] > 0.4
        for key in ("spurious_onsets_per_min", "per_window_spurious_onsets_per_min",
                    "lda_spurious_onsets_per_min"):
            assert row[key] is not None and row[key] >= 0
        assert 0 <= row["missed_gestures"] <= 4
    # the classes of this participant separate well; whether the HMM beats LDA is the study's
    # question, not this test's
    for key in ("accuracy", "lda_accuracy", "per_window_accuracy"):
        assert result["mean"][key] > 0.85
