"""Held-out model selection, labelled-recording training, cross-validation and model-file
validation of the gesture decoder (issue 8; issue 9 item 3), checked against independent
definitions: the decoder's own step-by-step recursion, scikit-learn's estimators and LDA,
brute-force window labels, and a real public Myo recording (tests/fixtures/real)."""

import json
from pathlib import Path

import numpy as np
import pytest
from sklearn.covariance import ledoit_wolf

from hsiopt.errors import FileFormatError, InputError
from hsiopt.myo import gesture_selection as sel
from hsiopt.myo.features import FeatureSettings, emg_features
from hsiopt.myo.gesture_evaluation import cross_validate, protocol_sample_labels
from hsiopt.myo.gestures import (
    GestureDecoder,
    GestureHMM,
    load_model,
    map_labels,
    parse_label_map,
    protocol_frame_labels,
    sample_frame_labels,
)
from hsiopt.myo.recording import read_labels, read_recording
from hsiopt.myo.synthetic import calibration_schedule, random_session, synthesize_emg

REAL = Path(__file__).parent / "fixtures" / "real" / "myo_readings_60186-1"
REAL_MAP = "7=fist,3=spread,2=wave_up,1=wave_down,0=rest"


@pytest.fixture(scope="module")
def calibration():
    _, emg, _ = synthesize_emg(calibration_schedule(), seed=11, session=random_session(10))
    return emg


@pytest.fixture(scope="module")
def real():
    emg, labels = [], []
    mapping = parse_label_map(REAL_MAP)
    for name in ("7", "1", "2", "3"):
        rec = read_recording(REAL / f"{name}.txt")
        values, column = read_labels(rec.paths["emg"], None, len(rec.emg))
        assert column == "column 9"
        emg.append(rec.emg.emg)
        labels.append(map_labels(values, mapping))
    return np.vstack(emg), np.concatenate(labels)


def test_batched_forward_equals_the_decoder_step_by_step(calibration):
    m = GestureHMM(covariance_type="tied", self_transition=0.9,
                   emission_weight=0.5).fit_calibration(calibration)
    _, X = m.features(calibration[:3000])
    log_b = m.log_emission(X)
    pairs = [(0.2, 1.0), (0.9, 0.5), (0.98, 0.1)]
    batched = sel.batched_forward(log_b, [p for p, _ in pairs], [w for _, w in pairs])
    for (p, w), post in zip(pairs, batched):
        other = GestureHMM.from_dict({**m.to_dict(), "self_transition": p, "emission_weight": w,
                                      "transmat": GestureHMM.prior_transmat(p).tolist()})
        decoder = GestureDecoder(other)
        np.testing.assert_allclose(post, [decoder.step(x) for x in X], atol=1e-10)
    # p = 1/5 is the per-window classifier, whatever the weight
    np.testing.assert_array_equal(batched[0].argmax(axis=1), m.classify_windows(X))


def test_tied_covariance_is_ledoit_wolf_of_the_pooled_centred_frames(calibration):
    m = GestureHMM(covariance_type="tied", shrinkage="ledoit_wolf", self_transition=0.8,
                   emission_weight=1.0, baum_welch=False).fit_calibration(calibration)
    t, X = m.features(calibration)
    labels = protocol_frame_labels(t, 0.5, guard_s=0.25)
    keep = labels >= 0
    centred = X[keep] - m.means_[labels[keep]]
    expected, _ = ledoit_wolf(centred, assume_centered=True)
    expected = expected + np.diag(sel.variance_floor(X[t - 0.5 >= -1e-9]))
    for k in range(5):
        np.testing.assert_allclose(m.covars_[k], expected, rtol=1e-9, atol=1e-12)


def test_folds_are_repetitions_and_training_never_touches_heldout_windows():
    truth = np.array([0] * 5 + [1] * 5 + [-1] * 2 + [0] * 5 + [1] * 5 + [0] * 4 + [1] * 4)
    truth = np.concatenate([truth, np.repeat([2, 3, 4], 4), np.repeat([2, 3, 4], 4)])
    folds, scheme = sel.heldout_folds(truth)
    assert "repetition" in scheme
    # the k-th run of each gesture is fold k mod 2 (gestures 2..4 have 2 runs: 2 folds)
    assert set(folds[truth == -1]) == {-1}
    assert folds[0] == 0 and folds[12] == 1 and folds[22] == 0
    seq = np.zeros(truth.size, dtype=int)
    mask = sel.training_mask(folds, 0, seq, overlap=2)
    held = np.flatnonzero(folds == 0)
    for i in np.flatnonzero(mask):
        assert np.min(np.abs(held - i)) > 2
    # a gesture with one repetition: contiguous halves
    folds, scheme = sel.heldout_folds(np.array([0] * 10 + [1] * 6 + [2] * 6 + [3] * 6 + [4] * 6))
    assert "halves" in scheme and folds[:5].tolist() == [0] * 5 and folds[5:10].tolist() == [1] * 5


def test_selection_score_is_the_heldout_accuracy_of_the_chosen_candidate(calibration):
    """Recompute the chosen candidate's held-out score with the decoder itself."""
    m = GestureHMM(baum_welch=False).fit_calibration(calibration)
    chosen = m.training_["selection"]["chosen"]
    t, X = m.features(calibration)
    labels = protocol_frame_labels(t, 0.5, guard_s=0.25)
    truth = protocol_frame_labels(t - 0.25, 1e-9, guard_s=0.0)
    folds, _ = sel.heldout_folds(truth)
    seq = np.zeros(truth.size, dtype=int)
    hits = n = spurious = 0
    log_score = 0.0
    for f in range(folds.max() + 1):
        train = sel.training_mask(folds, f, seq, overlap=4) & (labels >= 0)
        means, covars, _ = sel.fit_gaussians(X, np.where(train, labels, -1),
                                             chosen["covariance_type"], chosen["shrinkage"],
                                             sel.variance_floor(X))
        # the rest gate's ceiling comes from the fold's training frames too
        ceiling = (None if chosen["rest_gate"] is None else sel.rest_ceiling(
            X, np.where(train, labels, -1), chosen["rest_gate"]).tolist())
        fold_model = GestureHMM.from_dict({**m.to_dict(), "means": means.tolist(),
                                           "covars": covars.tolist(), "rest_ceiling": ceiling})
        for a, b in sel.segments(folds == f, seq):
            decoder = GestureDecoder(fold_model)
            posts = np.array([decoder.step(x) for x in X[a:b]])
            states = posts.argmax(axis=1)
            known = truth[a:b] >= 0
            log_score += np.log(np.maximum(posts[known, truth[a:b][known]], 1e-300)).sum()
            hits += int((states[known] == truth[a:b][known]).sum())
            n += int(known.sum())
            spurious += sel.event_errors(states, truth[a:b])[0]
    selection = m.training_["selection"]
    assert selection["heldout_accuracy"] == pytest.approx(hits / n)
    assert selection["heldout_spurious_onsets"] == spurious
    record = next(c for c in selection["candidates"]
                  if all(c[k] == v for k, v in chosen.items()))
    assert record["heldout_log_score"] == pytest.approx(log_score / n, rel=1e-9)
    # the one-standard-error rule, by hand: within one binomial SE of the best accuracy, the
    # fewest spurious onsets, then the highest accuracy
    cands = selection["candidates"]
    best = max(c["heldout_accuracy"] for c in cands)
    se = (best * (1 - best) / n) ** 0.5
    eligible = [c for c in cands if c["heldout_accuracy"] >= best - se - 1e-12]
    fewest = min(c["heldout_spurious_onsets"] for c in eligible)
    assert selection["heldout_spurious_onsets"] == fewest
    assert selection["heldout_accuracy"] == max(c["heldout_accuracy"] for c in eligible
                                                if c["heldout_spurious_onsets"] == fewest)
    plain = GestureHMM(baum_welch=False, selection_rule="max_accuracy").fit_calibration(
        calibration)
    assert plain.training_["selection"]["heldout_accuracy"] == best


def test_auto_covariance_chooses_between_tied_and_diag_only(calibration):
    """The held-out choice of ``covariance_type="auto"`` never fits one covariance per state
    (eighth pass); an explicit "full" is still fitted and scored."""
    m = GestureHMM(baum_welch=False, features="logvar").fit_calibration(calibration)
    cands = m.training_["selection"]["candidates"]
    assert {c["covariance_type"] for c in cands} == {"tied", "diag"}
    assert {(c["covariance_type"], c["shrinkage"]) for c in cands} == {
        ("tied", "ledoit_wolf"), ("tied", "oas"), ("diag", 0.0)}
    assert m.covariance_type in ("tied", "diag")
    full = GestureHMM(baum_welch=False, features="logvar", covariance_type="full",
                      shrinkage="oas").fit_calibration(calibration)
    assert {c["covariance_type"] for c in full.training_["selection"]["candidates"]} == {"full"}
    assert full.covars_.shape == (5, 8, 8) and not np.allclose(full.covars_[0], full.covars_[1])


def test_sample_frame_labels_match_brute_force():
    rng = np.random.default_rng(3)
    y = np.repeat(rng.integers(-1, 5, 12), rng.integers(30, 300, 12))
    settings = FeatureSettings(features="logvar", window_s=0.5, shift_s=0.1)
    clean, truth = sample_frame_labels(y, settings, guard_s=0.25)
    W, S = 100, 20
    for k in range(clean.size):
        window = y[k * S:k * S + W]
        values, counts = np.unique(window, return_counts=True)
        top = values[counts == counts.max()]
        major = top[0] if top.size == 1 else window[-1]
        assert truth[k] == (major if major >= 0 else -1)
        run_start = k * S
        while run_start > 0 and y[run_start - 1] == y[k * S]:
            run_start -= 1
        ok = np.all(window == window[0]) and window[0] >= 0 and k * S - run_start >= 50
        assert clean[k] == (window[0] if ok else -1)


def test_label_map_errors():
    assert parse_label_map(REAL_MAP, present=[0, 1, 2, 3, 7, 9]) == {7: 0, 3: 1, 2: 2, 1: 3, 0: 4}
    with pytest.raises(InputError, match="unknown gesture 'punch'"):
        parse_label_map("7=punch")
    with pytest.raises(InputError, match="label 5, which does not occur"):
        parse_label_map("5=fist", present=[0, 7])
    with pytest.raises(InputError, match="twice"):
        parse_label_map("1=fist,1=rest")
    np.testing.assert_array_equal(map_labels(np.array([7, 9, 0]), {7: 0, 0: 4}), [0, -1, 4])


def test_real_recording_trains_from_its_labels_and_cross_validates(real):
    emg, states = real
    model = GestureHMM().fit_labelled(emg, states)
    assert model.training_["labels_from"] == "label column"
    assert model.training_["selection"]["folds"] == 2
    result = cross_validate([emg], [states])
    print("real excerpt (60186-1):", result["mean"], [r["accuracy"] for r in result["folds"]])
    assert [r["fold"] for r in result["folds"]] == [1, 2]
    C = np.array(result["confusion"])
    assert C.sum() == sum(r["n_frames"] for r in result["folds"])
    assert np.trace(C) / C.sum() == pytest.approx(
        sum(r["accuracy"] * r["n_frames"] for r in result["folds"]) / C.sum())
    # the five classes of this participant separate well: every decoder is far above chance
    for key in ("accuracy", "lda_accuracy", "per_window_accuracy"):
        assert result["mean"][key] > 0.8


def test_lda_baseline_is_sklearn_lda_on_the_same_folds(real):
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

    emg, states = real
    result = cross_validate([emg], [states])
    settings = FeatureSettings(features="logvar", window_s=0.5, shift_s=0.1)
    _, X = emg_features(emg, settings)
    clean, truth = sample_frame_labels(states, settings, 0.25)
    folds = sel.heldout_folds(states)[0]
    starts = np.arange(X.shape[0]) * 20
    for row in result["folds"]:
        f = row["fold"] - 1
        touches = np.array([np.any(folds[a:a + 100] == f) for a in starts])
        train = ~touches & (clean >= 0)
        held = (folds[starts + 50] == f) & (truth >= 0)
        lda = LinearDiscriminantAnalysis().fit(X[train], clean[train])
        assert row["lda_accuracy"] == pytest.approx(np.mean(lda.predict(X[held]) == truth[held]))


def test_protocol_sample_labels_agree_with_protocol_frame_labels(calibration):
    y = protocol_sample_labels(calibration.shape[0], 200.0, [0, 1, 2, 3, 4], 3.0)
    settings = FeatureSettings(features="logvar", window_s=0.5, shift_s=0.1)
    clean, _ = sample_frame_labels(y, settings, 0.25)
    t, _ = emg_features(calibration, settings)
    np.testing.assert_array_equal(clean, protocol_frame_labels(t, 0.5, guard_s=0.25))


def test_paper_decoder_is_what_the_paper_says(calibration):
    m = GestureHMM.paper().fit_calibration(calibration)
    assert m.settings.features == "mean_std" and m.covariance_type == "diag"
    assert (m.settings.window_s, m.settings.shift_s) == (1.0, 0.2)
    assert m.emission_weight == 1.0 and m.training_["baum_welch_used"]
    assert m.training_["selection"]["candidates"] == []


@pytest.mark.parametrize("damage,message", [
    (lambda d: d["means"][0].__setitem__(0, d["means"][0][0] + 1e200), "within"),
    (lambda d: d.update(covars=(np.asarray(d["covars"]) * 1e300).tolist()), "eigenvalues"),
    (lambda d: d["covars"][0][0].__setitem__(0, d["covars"][0][0][0] * 1e13), "ill-conditioned|tied"),
    (lambda d: d["means"][0].__setitem__(0, True), "numbers only"),
    (lambda d: d["means"][0].__setitem__(0, "1.5"), "numbers only"),
    (lambda d: d.update(self_transition="0.8"), "number"),
])
def test_numerically_invalid_models_are_refused(calibration, tmp_path, damage, message):
    model = GestureHMM(covariance_type="tied", self_transition=0.8, emission_weight=0.5,
                       baum_welch=False).fit_calibration(calibration)
    data = json.loads(json.dumps(model.to_dict()))
    damage(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(FileFormatError, match=message):
        load_model(path)


def test_format_version_1_models_still_load(calibration, tmp_path):
    m = GestureHMM(covariance_type="full", shrinkage=0.2, self_transition=0.8,
                   emission_weight=0.2, baum_welch=False).fit_calibration(calibration)
    v1 = {k: v for k, v in m.to_dict().items() if k not in ("baum_welch",)}
    v1.update(format_version=1, require_improvement=True, shrinkage=0.2)
    path = tmp_path / "v1.json"
    path.write_text(json.dumps(v1))
    loaded = load_model(path)
    np.testing.assert_array_equal(loaded.decode(calibration[:2000]).states,
                                  m.decode(calibration[:2000]).states)


def test_impossible_frames_never_give_a_null_posterior(calibration):
    m = GestureHMM(covariance_type="diag", self_transition=0.8, emission_weight=1.0,
                   baum_welch=False).fit_calibration(calibration)
    decoder = GestureDecoder(m)
    decoder.step(m.means_[0])
    post = decoder.step(np.full(m.means_.shape[1], 1e160))
    assert np.all(np.isfinite(post)) and post.sum() == pytest.approx(1.0)
    assert decoder.n_uninformative == 1


def test_read_labels_errors(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("t,emg1,emg2,emg3,emg4,emg5,emg6,emg7,emg8,label\n"
                    + "".join(f"{i / 200:.3f},1,2,3,4,5,6,7,8,{'a' if i == 5 else 0}\n"
                              for i in range(10)))
    with pytest.raises(FileFormatError, match="line 7: label column 'label' is not integer"):
        read_labels(path, None, 10)
    with pytest.raises(FileFormatError, match="no column named 'cls'"):
        read_labels(path, "cls", 10)
    with pytest.raises(FileFormatError, match="no column 12"):
        read_labels(path, 12, 10)
