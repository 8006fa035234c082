"""Issue 8, third pass: sub-window ("name@S") features against a dense per-window numpy formula
(offline and streamed, bit for bit), the feature-scale candidates of ``features="auto"`` on the
same frames, the near-change split of the accuracy against brute force, the log-score tie-break,
and that a fold's model never sees that fold (its training is unchanged when the held-out EMG
is replaced)."""

import numpy as np
import pytest

from hsiopt.errors import InputError
from hsiopt.myo import gesture_evaluation as ge
from hsiopt.myo import gesture_selection as sel
from hsiopt.myo.features import (
    FeatureSettings,
    FeatureStream,
    emg_features,
    feature_columns,
    feature_names,
    parse_feature_set,
)
from hsiopt.myo.gestures import GESTURES, GestureHMM, load_model
from hsiopt.myo.synthetic import (
    calibration_schedule,
    random_schedule,
    random_session,
    synthesize_emg,
)


@pytest.fixture(scope="module")
def emg():
    rng = np.random.default_rng(8)
    scale = rng.uniform(2, 40, size=8)
    return np.clip(np.rint(rng.standard_normal((1400, 8)) * scale), -128, 127).astype(np.int8)


def _dense(x, W, S, w, base):
    """One base feature over the last ``w`` samples of every window, by a loop with numpy."""
    rows = []
    for a in range(0, x.shape[0] - W + 1, S):
        v = x[a + W - w:a + W].astype(float)
        d = np.diff(v, axis=0)
        rows.append({
            "mean": v.mean(axis=0), "std": v.std(axis=0), "var": v.var(axis=0),
            "logvar": np.log(v.var(axis=0) + 1 / 12), "mav": np.abs(v).mean(axis=0),
            "rms": np.sqrt((v ** 2).mean(axis=0)), "wl": np.abs(d).sum(axis=0) / (w - 1),
            "zc": (v[:-1] * v[1:] < 0).sum(axis=0) / (w - 1),
            "ssc": ((d[:-1] * -d[1:]) > 0).sum(axis=0) / (w - 2),
        }[base])
    return np.array(rows)


@pytest.mark.parametrize("base", ["mean", "std", "var", "logvar", "mav", "rms", "wl", "zc", "ssc"])
def test_sub_window_feature_is_the_feature_of_the_windows_last_samples(emg, base):
    t, X = emg_features(emg, features=f"{base}@0.2", window_s=0.5, shift_s=0.1)
    np.testing.assert_allclose(X, _dense(emg, 100, 20, 40, base), rtol=1e-10, atol=1e-10)
    # the same frames as the whole-window feature: frame k ends at sample 20 k + 100
    t_whole, X_whole = emg_features(emg, features=base, window_s=0.5, shift_s=0.1)
    np.testing.assert_array_equal(t, t_whole)
    np.testing.assert_allclose(X_whole, _dense(emg, 100, 20, 100, base), rtol=1e-10, atol=1e-10)


def test_multi_scale_set_is_both_scales_side_by_side(emg):
    _, X = emg_features(emg, features="logvar+logvar@0.25+wl@0.1", window_s=0.5, shift_s=0.1)
    np.testing.assert_allclose(X[:, :8], _dense(emg, 100, 20, 100, "logvar"), atol=1e-10)
    np.testing.assert_allclose(X[:, 8:16], _dense(emg, 100, 20, 50, "logvar"), atol=1e-10)
    np.testing.assert_allclose(X[:, 16:], _dense(emg, 100, 20, 20, "wl"), atol=1e-10)
    assert feature_names("logvar+logvar@0.25")[8] == "logvar@0.25_0"
    # a sub-window as long as the window is the whole-window feature
    _, Y = emg_features(emg, features="logvar@0.5", window_s=0.5, shift_s=0.1)
    np.testing.assert_array_equal(Y, X[:, :8])


@pytest.mark.parametrize("name", ["logvar@0.2", "logvar+logvar@0.2", "mav+wl+zc+ssc+logvar@0.3+ssc@0.1",
                                  "logcov@0.25"])
def test_sub_window_stream_equals_offline_bit_for_bit(emg, name):
    _, X_off = emg_features(emg, features=name, window_s=0.5, shift_s=0.1)
    stream = FeatureStream(features=name, window_s=0.5, shift_s=0.1)
    got, pos = [], 0
    for size in [2, 5, 113, 1, 40, 77] * 30:
        got.extend(x for _, x in stream.push(emg[pos:pos + size]))
        pos += size
    assert np.array_equal(np.array(got), X_off)


def test_feature_columns_pick_a_candidate_out_of_the_union(emg):
    union = sel.feature_union(sel.FEATURE_CANDIDATES)
    assert parse_feature_set(union) == ("logvar", "logvar@0.4", "logvar@0.3", "logvar@0.2")
    _, U = emg_features(emg, features=union, window_s=0.5, shift_s=0.1)
    for features in sel.FEATURE_CANDIDATES:
        _, X = emg_features(emg, features=features, window_s=0.5, shift_s=0.1)
        assert np.array_equal(U[:, feature_columns(features, union)], X)
    with pytest.raises(InputError, match="no column"):
        feature_columns("logvar@0.1", union)


@pytest.mark.parametrize("bad,match", [
    ("logvar@0", "seconds > 0"), ("logvar@x", "seconds > 0"), ("foo@0.2", "unknown feature"),
    ("logvar@0.2+logvar@0.20", "repeats"),
])
def test_bad_sub_window_features_are_refused(bad, match):
    with pytest.raises(InputError, match=match):
        parse_feature_set(bad)


def test_sub_window_longer_than_the_window_is_refused():
    with pytest.raises(InputError, match="sub-window holds 200 samples"):
        FeatureSettings(features="logvar@1", window_s=0.5)
    with pytest.raises(InputError, match="sub-window holds 1 samples"):
        FeatureSettings(features="logvar@0.005", window_s=0.5)


def test_near_change_matches_brute_force():
    rng = np.random.default_rng(2)
    for _ in range(200):
        truth = np.repeat(rng.integers(-1, 5, size=6), rng.integers(1, 9, size=6))
        radius = int(rng.integers(0, 6))
        brute = np.array([any(truth[j] != truth[j + 1] for j in range(truth.size - 1)
                              if i - radius <= j + 1 <= i + radius) for i in range(truth.size)])
        assert np.array_equal(ge.near_change(truth, radius), brute)


def test_log_score_breaks_ties_before_the_candidate_order():
    # equal accuracy and spurious onsets: the higher held-out log score wins
    assert sel.choose_candidate([0.9, 0.9, 0.9], [2, 2, 2], 400, [-0.5, -0.2, -0.3]) == 1
    # it never overrides fewer spurious onsets or higher accuracy among the eligible
    assert sel.choose_candidate([0.9, 0.9], [3, 2], 400, [-0.1, -0.9]) == 1
    assert sel.choose_candidate([1.0, 0.999], [0, 0], 1000, [-0.9, -0.1]) == 0
    # without log scores: the earlier candidate
    assert sel.choose_candidate([0.9, 0.9], [2, 2], 400) == 0


@pytest.fixture(scope="module")
def calibration():
    session = random_session(21)
    _, cal, _ = synthesize_emg(calibration_schedule(), seed=22, session=session)
    _, live, labels = synthesize_emg(random_schedule(30.0, 23), seed=24, session=session)
    return cal, live, labels


def test_auto_features_choose_a_scale_on_heldout_frames(calibration, tmp_path):
    cal, live, _ = calibration
    m = GestureHMM().fit_calibration(cal)
    selection = m.training_["selection"]
    chosen = selection["chosen"]["features"]
    assert chosen in sel.FEATURE_CANDIDATES and m.settings.features == chosen
    assert m.training_settings.features == sel.feature_union(sel.FEATURE_CANDIDATES)
    assert m.means_.shape[1] == m.settings.n_features
    # every candidate scale was scored on the held-out folds, with the whole grid each
    per_scale = {f: [c for c in selection["candidates"]
                     if c["features"] == f and not c["baum_welch"]]
                 for f in sel.FEATURE_CANDIDATES}
    assert len({len(v) for v in per_scale.values()}) == 1 and per_scale["logvar"]
    # the chosen scale is the rule's choice over all of them
    cands = [c for c in selection["candidates"] if not c["baum_welch"]]
    index = sel.choose_candidate([c["heldout_accuracy"] for c in cands],
                                 [c["heldout_spurious_onsets"] for c in cands],
                                 selection["heldout_frames"],
                                 [c["heldout_log_score"] for c in cands])
    assert cands[index]["features"] == chosen
    # a fixed feature set is not a choice
    fixed = GestureHMM(features="logvar@0.3").fit_calibration(cal)
    assert {c["features"] for c in fixed.training_["selection"]["candidates"]} == {"logvar@0.3"}
    # saved with the chosen set; the loaded model decodes identically, and online
    path = tmp_path / "m.json"
    m.save(path)
    loaded = load_model(path)
    assert loaded.settings.features == chosen
    np.testing.assert_array_equal(loaded.decode(live).posterior, m.decode(live).posterior)


def test_a_folds_model_never_sees_that_fold():
    """Replacing fold 1's held-out EMG by noise leaves fold 1's trained model
    (every candidate's held-out score, the choice, the parameters) exactly as it was."""
    session = random_session(31)
    _, emg, labels = synthesize_emg(calibration_schedule(), seed=32, session=session)
    y = ge.protocol_sample_labels(emg.shape[0], 200.0, range(len(GESTURES)), 3.0)
    fold_samples, _ = ge.sample_folds([y])
    held = fold_samples[0] == 0  # fold 1: the first repetition of every gesture
    scrambled = emg.copy()
    scrambled[held] = np.random.default_rng(0).integers(-100, 100, size=(held.sum(), 8))

    def fold_one_model(recording):
        models = []

        class Recording(GestureHMM):
            def fit_frames(self, *args, **kwargs):
                models.append(self)
                return super().fit_frames(*args, **kwargs)

        ge.cross_validate([recording], [y], Recording, folds="repetition")
        return models[0]

    a, b = fold_one_model(emg), fold_one_model(scrambled)
    assert held.sum() > 2000
    assert a.training_["selection"]["candidates"] == b.training_["selection"]["candidates"]
    assert a.settings == b.settings
    np.testing.assert_array_equal(a.means_, b.means_)
    np.testing.assert_array_equal(a.covars_, b.covars_)
    # ... while the scrambled fold itself decodes differently (the test can fail)
    assert not np.array_equal(a.decode(emg[held]).states, a.decode(scrambled[held]).states)


def test_every_candidate_has_the_lda_baselines_frames_and_labels(calibration):
    """The default decoder and the LDA baseline are scored on the same frames: same times (a
    frame's features end at its time) and the same truth (the 0.5 s window's majority label)."""
    _, live, labels = calibration
    model = GestureHMM()
    t_lda, _ = emg_features(live, ge.LDA_SETTINGS)
    truth_lda = ge.sample_frame_labels(labels, ge.LDA_SETTINGS)[1]
    for features in sel.FEATURE_CANDIDATES:
        settings = FeatureSettings(features=features, window_s=model.training_settings.window_s,
                                   shift_s=model.training_settings.shift_s)
        t, _ = emg_features(live, settings)
        assert np.array_equal(t, t_lda)
        assert np.array_equal(ge.sample_frame_labels(labels, settings)[1], truth_lda)


def test_auto_features_keep_the_scales_that_fit_the_window():
    assert GestureHMM().feature_candidates == sel.FEATURE_CANDIDATES
    assert GestureHMM(window_s=0.3).feature_candidates == ("logvar", "logvar@0.2",
                                                           "logvar+logvar@0.2")
    assert GestureHMM(window_s=0.2).feature_candidates == ("logvar",)
    assert GestureHMM(window_s=1.0, shift_s=0.2).feature_candidates == sel.FEATURE_CANDIDATES


def test_fit_frames_of_the_whole_window_set_alone_still_trains(calibration):
    """fit_frames with 8 whole-window log-variance columns (the frames callers passed before
    the third pass) trains without choosing a scale, and equals features="logvar"."""
    cal, _, _ = calibration
    model = GestureHMM()
    _, X = emg_features(cal, FeatureSettings(features="logvar", window_s=0.5, shift_s=0.1))
    labels = ge.sample_frame_labels(
        ge.protocol_sample_labels(cal.shape[0], 200.0, range(5), 3.0), model.training_settings)[0]
    a = GestureHMM().fit_frames(X, labels)
    b = GestureHMM(features="logvar").fit_frames(X, labels)
    assert a.settings.features == "logvar"
    assert a.training_["selection"]["candidates"] == b.training_["selection"]["candidates"]
    np.testing.assert_array_equal(a.means_, b.means_)
    with pytest.raises(InputError, match="feature frames have 16 values; training reads 32"):
        GestureHMM().fit_frames(np.hstack([X, X]), labels)
