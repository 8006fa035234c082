"""Gesture HMM: protocol labels, emission densities, forward recursion vs hmmlearn and brute force,
order-free transitions, the Baum-Welch state check, accuracy on held-out data, JSON files."""

import itertools
import json
import warnings

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from hsiopt.errors import FileFormatError, InputError
from hsiopt.myo import gesture_selection as sel
from hsiopt.myo.features import FeatureSettings
from hsiopt.myo.gesture_decoder import forward_filter
from hsiopt.myo.gesture_selection import FEATURE_CANDIDATES
from hsiopt.myo.gestures import (
    GestureDecoder,
    GestureHMM,
    accuracy,
    confusion_matrix,
    load_model,
    protocol_frame_labels,
    window_labels,
)
from hsiopt.myo.samples import GESTURES, EmgBlock
from hsiopt.myo.synthetic import (
    SyntheticArmband,
    calibration_schedule,
    random_schedule,
    random_session,
    synthesize_emg,
)


@pytest.fixture(scope="module")
def session():
    return random_session(100)


@pytest.fixture(scope="module")
def calibration(session):
    _, emg, _ = synthesize_emg(calibration_schedule(), seed=101, session=session)
    return emg


@pytest.fixture(scope="module")
def model(calibration):
    return GestureHMM().fit_calibration(calibration)


@pytest.fixture(scope="module")
def diag_model(calibration):
    return GestureHMM(features="mean_std", covariance_type="diag", window_s=1.0,
                      shift_s=0.2).fit_calibration(calibration)


def brute_force_labels(frame_t, window, order, seconds, start, guard):
    out = []
    for end in frame_t:
        begin = end - window
        # sample the window densely: which cue segment is each instant in?
        seg = {int(np.floor((u - start) / seconds)) for u in np.linspace(begin - guard, end - 1e-6, 400)}
        if begin < start - 1e-9 or len(seg) != 1:
            out.append(-1)
        else:
            out.append(GESTURES.index(order[seg.pop() % len(order)]))
    return np.array(out)


@pytest.mark.parametrize("start,guard", [(0.0, 0.0), (0.0, 0.25), (1.3, 0.25)])
def test_protocol_labels_match_brute_force(start, guard):
    order = ["rest", "wave_down", "fist", "spread", "wave_up"]
    t = 1.0 + 0.2 * np.arange(300)
    got = protocol_frame_labels(t, 1.0, order, 3.0, start, guard)
    assert np.array_equal(got, brute_force_labels(t, 1.0, order, 3.0, start, guard))
    labelled = got[got >= 0]
    assert set(labelled.tolist()) == set(range(5))


def test_window_labels_majority_and_purity():
    s = FeatureSettings(window_s=1.0, shift_s=0.2)
    y = np.repeat([0, 3, 4], [300, 130, 500])
    labels, pure = window_labels(y, s)
    for k in range(len(labels)):
        w = y[40 * k:40 * k + 200]
        counts = np.bincount(w, minlength=5)
        assert counts[labels[k]] == counts.max()
        assert pure[k] == (counts.max() == 200)


def test_transition_matrix_is_order_free(model):
    A = model.transmat_
    p = model.self_transition
    np.testing.assert_allclose(A.sum(axis=1), 1.0)
    np.testing.assert_allclose(np.diag(A), p)
    off = A[~np.eye(5, dtype=bool)]
    np.testing.assert_allclose(off, (1 - p) / 4)
    np.testing.assert_allclose(model.startprob_, 0.2)


def test_log_emission_matches_scipy(model, diag_model, calibration):
    _, X = model.features(calibration[:2000])
    ref = np.column_stack([multivariate_normal(model.means_[k], model.covars_[k]).logpdf(X)
                           for k in range(5)])
    np.testing.assert_allclose(model.log_emission(X), ref, rtol=1e-9, atol=1e-8)
    _, Xd = diag_model.features(calibration[:2000])
    ref = np.column_stack([multivariate_normal(diag_model.means_[k], np.diag(diag_model.covars_[k]))
                           .logpdf(Xd) for k in range(5)])
    np.testing.assert_allclose(diag_model.log_emission(Xd), ref, rtol=1e-9, atol=1e-8)


@pytest.mark.parametrize("which", ["full", "diag"])
def test_forward_equals_hmmlearn_filtering_at_the_last_frame(which, model, diag_model, session):
    m = model if which == "full" else diag_model
    plain = GestureHMM.from_dict({**m.to_dict(), "emission_weight": 1.0})
    _, live, _ = synthesize_emg(random_schedule(12.0, 5), seed=6, session=session)
    _, X = plain.features(live)
    filtered = plain.filter(X)
    reference = plain.to_hmmlearn()
    for T in (1, 2, 7, 20, len(X)):
        smoothed = reference.predict_proba(X[:T])
        np.testing.assert_allclose(filtered[T - 1], smoothed[-1], atol=1e-8)


def test_tempered_forward_equals_sum_over_all_paths(model, session):
    """p(s_T | x_1..T) with the weighted emission, by enumerating all 5^T state paths."""
    _, live, _ = synthesize_emg([("spread", 1.6), ("wave_up", 1.0)], seed=7, session=session)
    _, X = model.features(live)
    X = X[:5]
    w = model.emission_weight
    logB = w * model.log_emission(X)
    logA, logpi = np.log(model.transmat_), np.log(model.startprob_)
    totals = np.full(5, -np.inf)
    for path in itertools.product(range(5), repeat=len(X)):
        score = logpi[path[0]] + logB[0, path[0]]
        for t in range(1, len(X)):
            score += logA[path[t - 1], path[t]] + logB[t, path[t]]
        totals[path[-1]] = np.logaddexp(totals[path[-1]], score)
    expected = np.exp(totals - np.logaddexp.reduce(totals))
    np.testing.assert_allclose(model.filter(X)[-1], expected, rtol=1e-9, atol=1e-12)
    decoder = GestureDecoder(model)
    online = [decoder.step(x) for x in X]
    np.testing.assert_allclose(online, model.filter(X), rtol=1e-12, atol=1e-15)


def dense_filter(log_b, transmat, startprob):
    """The forward recursion in probability space, normalised every frame (no hmmlearn)."""
    out, alpha = [], None
    for row in log_b:
        b = np.exp(row - row.max()) if np.isfinite(row).any() else np.ones(row.size)
        prior = startprob if alpha is None else alpha @ transmat
        alpha = prior * b / (prior * b).sum()
        out.append(alpha)
    return np.array(out)


@pytest.mark.parametrize("which", ["full", "diag"])
def test_forward_filter_equals_a_dense_recursion_across_chunks_and_streams(which, model, diag_model,
                                                                           session):
    """hmmlearn's forward pass as wrapped by forward_filter: long runs (several 64-frame calls),
    continued streams and evidence-free frames, against the dense recursion to 1e-12."""
    m = model if which == "full" else diag_model
    _, live, _ = synthesize_emg(random_schedule(40.0, 9), seed=8, session=session)
    _, X = m.features(live)
    assert len(X) > 3 * 64
    log_b = m.emission_weight * m.log_emission(X)
    log_b[[10, 11, 150]] = -np.inf  # no state can emit these
    log_b[70, 2] = np.nan  # one state's density unknown: read as impossible
    expected = dense_filter(np.where(np.isnan(log_b), -np.inf, log_b), m.transmat_, m.startprob_)
    log_post, uninformative = forward_filter(log_b, m.transmat_, m.startprob_)
    np.testing.assert_allclose(np.exp(log_post), expected, rtol=0, atol=1e-12)
    assert np.flatnonzero(uninformative).tolist() == [10, 11, 150]
    # continuing from the posterior of frame 99 gives the same frames 100..
    rest, _ = forward_filter(log_b[100:], m.transmat_, posterior=np.exp(log_post[99]))
    np.testing.assert_allclose(np.exp(rest), expected[100:], rtol=0, atol=1e-12)
    # the online decoder (one call per frame) and the batch filter agree to 1e-12
    decoder = GestureDecoder(m)
    online = np.array([decoder.step(x) for x in X])
    np.testing.assert_allclose(online, m.filter(X), rtol=0, atol=1e-12)
    clean = m.emission_weight * m.log_emission(X)
    np.testing.assert_allclose(m.filter(X), dense_filter(clean, m.transmat_, m.startprob_),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("covariance_type", ["full", "tied", "diag"])
def test_emission_density_equals_hmmlearn(covariance_type, calibration):
    """The one emission density (cached factors) against hmmlearn's, which refactors per call."""
    from hmmlearn.stats import log_multivariate_normal_density

    m = GestureHMM(covariance_type=covariance_type, self_transition=0.9, emission_weight=1.0,
                   baum_welch=False, rest_gate=None).fit_calibration(calibration)
    _, X = m.features(calibration[:4000])
    covars = m.covars_[0] if covariance_type == "tied" else m.covars_
    reference = log_multivariate_normal_density(X, m.means_, covars, covariance_type)
    ours = m.log_emission(X)
    # with the rest gate: hmmlearn's density, gestures at -inf on the quiet frames only
    gated = GestureHMM(covariance_type=covariance_type, self_transition=0.9,
                       emission_weight=1.0, baum_welch=False).fit_calibration(calibration)
    quiet = np.all(X < gated.rest_ceiling_, axis=1)
    plain = log_multivariate_normal_density(X, gated.means_, gated.covars_[0] if
                                            covariance_type == "tied" else gated.covars_,
                                            covariance_type)
    assert 0 < quiet.sum() < quiet.size
    np.testing.assert_allclose(gated.log_emission(X)[~quiet], plain[~quiet], rtol=1e-12)
    assert np.isneginf(gated.log_emission(X)[quiet][:, :4]).all()
    np.testing.assert_allclose(gated.log_emission(X)[quiet][:, 4], plain[quiet][:, 4],
                               rtol=1e-12)
    np.testing.assert_allclose(ours, reference, rtol=1e-12, atol=0)
    np.testing.assert_allclose([m.log_emission(x) for x in X[:20]], reference[:20], rtol=1e-12)
    np.testing.assert_allclose(sel.log_gaussian(X, m.means_, m.covars_), ours, rtol=1e-12)


def test_heldout_accuracy_hmm_at_least_90_percent(model, diag_model, session):
    """New noise seed and a new random live schedule (any order), same sitting."""
    results = {}
    for name, m in (("logvar/full", model), ("mean_std/diag", diag_model)):
        hmm_hits, window_hits, n = 0, 0, 0
        for seed in (201, 202):
            _, live, labels = synthesize_emg(random_schedule(150.0, seed), seed=seed + 50,
                                             session=session)
            result = m.decode(live)
            truth, _ = window_labels(labels, m.settings)
            _, X = m.features(live)
            hmm_hits += int((result.states == truth).sum())
            window_hits += int((m.classify_windows(X) == truth).sum())
            n += truth.size
        results[name] = (hmm_hits / n, window_hits / n)
    print("held-out accuracy (HMM, per-window):", results)
    assert results["logvar/full"][0] >= 0.9
    assert results["mean_std/diag"][0] >= 0.75
    for hmm_acc, window_acc in results.values():
        assert hmm_acc >= window_acc - 0.02


def test_live_order_reverse_of_calibration_is_decoded(model, session):
    reverse = [(g, 4.0) for g in reversed(GESTURES)] * 2
    _, live, labels = synthesize_emg(reverse, seed=300, session=session)
    result = model.decode(live)
    truth, pure = window_labels(labels, model.settings)
    assert accuracy(result.states[pure], truth[pure]) >= 0.95
    # the decoded runs (of at least 5 frames = 0.5 s) follow the reverse order: transitions that never
    # occur in the calibration (rest -> wave_down, wave_down -> wave_up, ...) are taken
    runs = [k for k, g in itertools.groupby(result.states) if len(list(g)) >= 5]
    runs = [k for i, k in enumerate(runs) if i == 0 or k != runs[i - 1]]
    assert runs == [GESTURES.index(g) for g, _ in reverse]


def test_baum_welch_learned_transitions_would_encode_the_order(calibration):
    """Why the transition matrix is re-imposed: free Baum-Welch learns the calibration cycle."""
    from hmmlearn import hmm

    m = GestureHMM(n_iter=0, covariance_type="full", self_transition=0.8,
                   emission_weight=0.2).fit_calibration(calibration)
    free = hmm.GaussianHMM(5, "full", init_params="", params="t", n_iter=10)
    free.n_features = m.means_.shape[1]
    free.startprob_, free.transmat_ = m.startprob_, m.transmat_.copy()
    free.means_, free.covars_ = m.means_, m.covars_
    _, X = m.features(calibration)
    free.fit(X)
    learned = free.transmat_
    # fist -> spread is learned, spread -> fist (absent from the protocol) is driven to ~0
    assert learned[0, 1] > 0.01 and learned[1, 0] < 1e-3 and learned[0, 1] > 100 * learned[1, 0]


def test_swapped_states_fall_back_to_supervised(monkeypatch, calibration):
    from hmmlearn import hmm

    def swapping_fit(self, X, lengths=None):
        self.means_ = self.means_[[1, 0, 2, 3, 4]]
        self.monitor_.iter = 1
        return self

    monkeypatch.setattr(hmm.GaussianHMM, "fit", swapping_fit)
    fixed = dict(covariance_type="full", shrinkage="ledoit_wolf", self_transition=0.8,
                 emission_weight=0.2)
    supervised = GestureHMM(baum_welch=False, **fixed).fit_calibration(calibration)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = GestureHMM(n_iter=5, baum_welch=True, **fixed).fit_calibration(calibration)
    assert not m.training_["baum_welch_used"]
    assert any("swapped or merged" in w for w in m.training_["warnings"])
    assert any("swapped" in str(c.message) for c in caught)
    np.testing.assert_array_equal(m.means_, supervised.means_)


def test_training_runs_blas_single_threaded_and_unchanged(monkeypatch, calibration, model):
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from hmmlearn import hmm

    def blas_threads():
        return [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]

    before = blas_threads()
    seen = []
    original_fit = hmm.GaussianHMM.fit

    def spying_fit(self, X, lengths=None):
        seen.append(blas_threads())
        return original_fit(self, X, lengths)

    monkeypatch.setattr(hmm.GaussianHMM, "fit", spying_fit)
    GestureHMM().fit_calibration(calibration)
    assert seen and all(n == 1 for threads in seen for n in threads)
    assert blas_threads() == before  # the limit is lifted afterwards
    # the same model as training without the limit (the undecorated method)
    plain = GestureHMM.fit_calibration.__wrapped__(GestureHMM(), calibration)
    np.testing.assert_allclose(plain.means_, model.means_, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(plain.covars_, model.covars_, rtol=1e-10, atol=1e-12)


def test_baum_welch_kept_exactly_when_it_helps_the_heldout_folds():
    """Baum-Welch is a candidate scored on held-out repetitions like any other: it is used iff
    its held-out accuracy beats the chosen supervised candidate, fitted with the same settings
    (here on calibrations that follow the cues and that lag them by 0.7 s)."""
    session = random_session(0)
    for lag in (0.0, 0.7):
        schedule = ([("rest", lag)] if lag else []) + calibration_schedule()
        _, emg, _ = synthesize_emg(schedule, seed=1, session=session)
        m = GestureHMM().fit_calibration(emg)
        candidates = m.training_["selection"]["candidates"]
        bw_candidate = [c for c in candidates if c["baum_welch"]]
        assert len(bw_candidate) == 1
        keys = ("features", "covariance_type", "shrinkage", "self_transition",
                "emission_weight")
        supervised = next(c["heldout_accuracy"] for c in candidates if not c["baum_welch"]
                          and all(c[k] == bw_candidate[0][k] for k in keys))
        bw = [bw_candidate[0]["heldout_accuracy"]]
        assert m.training_["baum_welch_used"] == (bw[0] > supervised)
        assert m.training_["selection"]["heldout_accuracy"] == max(supervised, bw[0])


@pytest.mark.parametrize("lead", [0.0, 1.3, 4.0, -1.0])
def test_auto_start_finds_the_protocol(lead):
    """A lead-in of rest before the first cue (or a recording that began 1 s after it)."""
    session = random_session(0)
    schedule = ([("rest", lead)] if lead > 0 else []) + calibration_schedule()
    _, emg, _ = synthesize_emg(schedule, seed=5, session=session)
    if lead < 0:
        emg = emg[int(-lead * 200):]
    model = GestureHMM()
    estimate = model.estimate_start(emg)
    assert abs(estimate - lead) <= 0.15
    model.fit_calibration(emg, start_s="auto")
    assert model.training_["start_s"] == estimate
    _, live, labels = synthesize_emg(random_schedule(60.0, 7), seed=9, session=session)
    truth, _ = window_labels(labels, model.settings)
    assert accuracy(model.decode(live).states, truth) >= 0.9
    with pytest.raises(InputError, match="auto"):
        model.fit_calibration(emg, start_s="soon")


def test_threshold_returns_rest_and_confusion(model):
    decoder = GestureDecoder(model, threshold=0.99)
    assert decoder.decide(np.array([0.5, 0.3, 0.1, 0.05, 0.05])) == GESTURES.index("rest")
    assert decoder.decide(np.array([0.995, 0.005, 0, 0, 0])) == 0
    C = confusion_matrix(np.array([0, 1, 1, 4]), np.array([0, 1, 2, 4]))
    assert C.sum() == 4 and C[2, 1] == 1 and np.trace(C) == 3
    with pytest.raises(InputError):
        GestureDecoder(model, threshold=1.5)


def test_online_blocks_equal_offline_decode(model):
    band = SyntheticArmband(seed=9, seconds=8.0, session=random_session(100))
    decoder = GestureDecoder(model)
    online = decoder.run(band.blocks())
    emg = np.concatenate([b for b in band.labels])  # labels only to get the length
    assert len(online) == model.settings.n_frames(emg.size)
    from hsiopt.myo.samples import split_blocks

    emg_block, _ = split_blocks(SyntheticArmband(seed=9, seconds=8.0,
                                                 session=random_session(100)).blocks())
    offline = model.decode(emg_block.emg)
    np.testing.assert_allclose([o[0] for o in online], offline.t)
    np.testing.assert_allclose(np.array([o[2] for o in online]), offline.posterior, atol=1e-12)
    assert [o[1] for o in online] == offline.states.tolist()
    assert isinstance(EmgBlock(t=np.zeros(0), emg=np.zeros((0, 8))), EmgBlock)


def test_save_load_roundtrip(model, tmp_path, session):
    path = tmp_path / "model.json"
    model.save(path)
    data = json.loads(path.read_text())
    assert data["format_version"] == 3 and data["gestures"] == list(GESTURES)
    # features="auto" (the default) stores the chosen candidate, not "auto"
    assert model.settings.features in FEATURE_CANDIDATES
    assert data["feature_settings"] == {"features": model.settings.features, "window_s": 0.5,
                                        "shift_s": 0.1, "rate": 200.0}
    loaded = load_model(path)
    _, live, _ = synthesize_emg(random_schedule(10.0, 1), seed=2, session=session)
    a, b = model.decode(live), loaded.decode(live)
    np.testing.assert_array_equal(a.posterior, b.posterior)


def _negative_variance(covars):
    """First variance -100 in every state, so a tied covariance stays tied: covars[k][0][0]
    (full/tied) or covars[k][0] (diagonal)."""
    for state in covars:
        row = state[0] if isinstance(state[0], list) else state
        row[0] = -100.0


@pytest.mark.parametrize("damage,message", [
    (lambda d: d.update(format="something-else"), "format"),
    (lambda d: d.update(format_version=99), "format_version"),
    (lambda d: d.update(means=d["means"][:4]), "shape"),
    (lambda d: d["means"][0].__setitem__(0, float("nan")), "non-finite"),
    (lambda d: d["transmat"][0].__setitem__(0, 5.0), "sum to 1"),
    (lambda d: d.update(gestures=["a", "b", "c", "d", "e"]), "gestures"),
    (lambda d: d.pop("covars"), "covars"),
    (lambda d: _negative_variance(d["covars"]), "positive definite|variances must be > 0"),
])
def test_damaged_model_files(model, tmp_path, damage, message):
    data = model.to_dict()
    data = json.loads(json.dumps(data))
    damage(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(FileFormatError, match=message):
        load_model(path)


def test_foreign_and_truncated_files(model, tmp_path):
    good = tmp_path / "m.json"
    model.save(good)
    cut = tmp_path / "cut.json"
    cut.write_text(good.read_text()[:500])
    with pytest.raises(FileFormatError, match="invalid JSON"):
        load_model(cut)
    binary = tmp_path / "x.pkl"
    binary.write_bytes(b"\x80\x04\x95\xff\x00\x00")
    with pytest.raises(FileFormatError):
        load_model(binary)
    with pytest.raises(FileFormatError, match="cannot read"):
        load_model(tmp_path / "missing.json")
    listing = tmp_path / "list.json"
    listing.write_text("[1, 2, 3]")
    with pytest.raises(FileFormatError, match="format"):
        load_model(listing)


def test_calibration_errors(calibration):
    with pytest.raises(InputError, match="unknown gesture"):
        GestureHMM().fit_calibration(calibration, order="fist,spread,punch,wave_down,rest")
    with pytest.raises(InputError, match="missing"):
        GestureHMM().fit_calibration(calibration, order="fist,spread,wave_up,wave_down")
    with pytest.raises(InputError, match="too short"):
        GestureHMM().fit_calibration(calibration[:1600])
    with pytest.raises(InputError):
        GestureHMM(covariance_type="spherical")
    with pytest.raises(InputError, match="not trained"):
        GestureHMM().log_emission(np.zeros(8))
    assert accuracy(np.array([1, 2]), np.array([1, 3])) == 0.5


# ---------------------------------------------------------------------------------- rest gate
def test_rest_ceiling_is_the_rest_frames_quantile_and_the_gate_holds_only_quiet_frames():
    X = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0], [4.0, 40.0], [5.0, 50.0], [9.0, 9.0]])
    labels = np.array([4, 4, 4, 4, 4, 0])
    # linear interpolation at 0.9 of 5 sorted values: 4 + 0.6 * (5 - 4)
    np.testing.assert_allclose(sel.rest_ceiling(X, labels, 0.9), [4.6, 46.0])
    assert sel.rest_ceiling(X[:2], labels[:2], 0.9) is None  # fewer than 3 rest frames
    log_b = np.log(np.full((3, 5), 0.2))
    frames = np.array([[4.0, 45.0],    # below on both: quiet
                       [4.0, 47.0],    # one feature above: not quiet
                       [4.6, 10.0]])   # at the ceiling is not below it
    out = sel.gate_rest(log_b, frames, np.array([4.6, 46.0]))
    assert np.all(np.isneginf(out[0, :4])) and out[0, 4] == log_b[0, 4]
    np.testing.assert_array_equal(out[1:], log_b[1:])
    np.testing.assert_array_equal(log_b, np.log(np.full((3, 5), 0.2)))  # input untouched
    single = sel.gate_rest(log_b[0], frames[0], np.array([4.6, 46.0]))
    assert single.shape == (5,) and np.isneginf(single[:4]).all()
    assert sel.gate_rest(log_b, frames, None) is log_b
    assert sel.gate_applies("logvar+logvar@0.2") and sel.gate_applies("mav+wl")
    assert not sel.gate_applies("mean_std") and not sel.gate_applies("logcov")


def test_trained_gate_is_the_calibrations_rest_quantile_and_silence_decodes_rest(calibration):
    m = GestureHMM(rest_gate=0.9).fit_calibration(calibration)
    t, X = m.features(calibration)
    labels = protocol_frame_labels(t, 0.5, guard_s=0.25)  # the labels training used
    rest = X[labels == GESTURES.index("rest")]
    expected = np.sort(rest, axis=0)
    # the 0.9 quantile by hand (numpy's default linear interpolation between order statistics)
    pos = 0.9 * (rest.shape[0] - 1)
    lo, frac = int(np.floor(pos)), pos - np.floor(pos)
    by_hand = expected[lo] + frac * (expected[min(lo + 1, rest.shape[0] - 1)] - expected[lo])
    np.testing.assert_allclose(m.rest_ceiling_, by_hand, rtol=1e-12)
    assert m.training_["selection"]["chosen"]["rest_gate"] == 0.9
    # a silent band (all-zero EMG: log-variance at its floor on every channel) is rest, frame by
    # frame and through the forward recursion, whatever the Gaussians would say
    silent = m.decode(np.zeros((2000, 8)))
    assert set(silent.states.tolist()) == {GESTURES.index("rest")}
    np.testing.assert_allclose(silent.posterior[:, GESTURES.index("rest")], 1.0)
    # without the gate the emission is the plain Gaussian density
    off = GestureHMM(rest_gate=None).fit_calibration(calibration)
    assert off.rest_ceiling_ is None and off.rest_gate is None
    np.testing.assert_allclose(off.log_emission(X[:50]),
                               sel.log_gaussian(X[:50], off.means_, off.covars_), atol=1e-9)
    # the paper's decoder has no gate (mean/std features cannot carry one)
    assert GestureHMM.paper().rest_gate is None


def test_rest_gate_in_model_files(calibration, tmp_path):
    m = GestureHMM(rest_gate=0.9).fit_calibration(calibration)
    path = tmp_path / "gated.json"
    m.save(path)
    data = json.loads(path.read_text())
    assert data["rest_gate"] == 0.9 and len(data["rest_ceiling"]) == m.means_.shape[1]
    loaded = load_model(path)
    np.testing.assert_array_equal(loaded.rest_ceiling_, m.rest_ceiling_)
    for bad, match in (({"rest_ceiling": data["rest_ceiling"][:-1]}, "rest_ceiling"),
                       ({"rest_ceiling": None}, "both"),
                       ({"rest_gate": None}, "both"),
                       ({"rest_gate": "auto"}, "rest gate"),
                       ({"rest_ceiling": ["x"] * len(data["rest_ceiling"])}, "numbers")):
        with pytest.raises(FileFormatError, match=match):
            GestureHMM.from_dict({**data, **bad})
    # a version-2 file (no gate) still loads, ungated
    old = {k: v for k, v in data.items() if k not in ("rest_gate", "rest_ceiling")}
    assert GestureHMM.from_dict({**old, "format_version": 2}).rest_ceiling_ is None
    with pytest.raises(InputError, match="rest_gate"):
        GestureHMM(rest_gate=1.0)
