"""Five-gesture Gaussian HMM: training with held-out model selection, decoding, JSON files.

This module is over 600 lines on purpose: it is the model, its training procedure and its file
format, which must stay in step; the selection machinery lives in
:mod:`hsiopt.myo.gesture_selection` and cross-validation in :mod:`hsiopt.myo.gesture_evaluation`.

States are the gestures in :data:`hsiopt.myo.samples.GESTURES` order (state ``k`` is
``GESTURES[k]``); observations are EMG feature frames (:mod:`hsiopt.myo.features`), each state
emitting a multivariate Gaussian.

Training (:meth:`GestureHMM.fit_calibration`, :meth:`GestureHMM.fit_labelled`)
    1. Frame labels: from the paper's protocol (the gestures in ``order``, ``gesture_seconds``
       each, cycling from ``start_s``) or from a recording's own label column. A frame is
       labelled when its whole window lies in one gesture and starts at least ``guard_s`` after
       that gesture began (reaction time); the *frame truth* used for scoring is the gesture at
       the window centre (protocol) or the window's majority label (labelled recordings).
    2. Model selection on held-out folds (:mod:`hsiopt.myo.gesture_selection`): fold ``k`` is the
       ``k``-th repetition of every gesture (leave one repetition of the protocol out). Every
       choice left ``"auto"`` -- the feature time scale (log-variance over the whole window or
       its last part, on the same frames), covariance type (tied / full / diagonal), shrinkage
       (Ledoit-Wolf / OAS), self-transition probability, emission weight, Baum-Welch or not --
       is chosen from the held-out frame accuracy, spurious onsets and log score of the forward
       recursion (the one-standard-error rule, :func:`~hsiopt.myo.gesture_selection.choose_candidate`).
       The per-window classifier is one of the candidates (self-transition 1/5), so the temporal
       model is kept only where it pays on held-out frames.
    3. The chosen Gaussians are refitted on all labelled frames; if Baum-Welch was chosen,
       ``hmmlearn.hmm.GaussianHMM`` refines means and covariances (``params="mc"``, at most
       ``n_iter`` iterations) on all frames. The transition matrix stays order-free (``p`` on the
       diagonal, ``(1-p)/4`` elsewhere): re-estimated, it would learn the calibration cycle.

Decoding
    :class:`~hsiopt.myo.gesture_decoder.GestureDecoder` (re-exported here) runs the forward
    recursion in log space, one step per frame,
    ``log alpha_t = w log b(x_t) + logsumexp_i(log alpha_{t-1}(i) + log A[i, :])``, normalised
    (hmmlearn's forward pass, :mod:`hsiopt.myo.gesture_decoder`).

:meth:`GestureHMM.paper` is the paper's decoder as the paper describes it (mean/std features,
diagonal Gaussians, 1 s / 0.2 s windows, Baum-Welch always, untempered forward recursion).
Models are saved as JSON (:meth:`GestureHMM.save`, :func:`load_model`), never pickled.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from hsiopt.errors import FileFormatError, InputError
from hsiopt.myo import gesture_selection as sel
from hsiopt.myo.features import FeatureSettings, emg_features, feature_columns
from hsiopt.myo.gesture_decoder import GestureDecoder, forward_filter
from hsiopt.myo.samples import EMG_RATE_HZ, GESTURES


def _single_thread_blas(func):
    """Run ``func`` with single-threaded BLAS (threadpoolctl, if installed).

    Training works on tiny matrices; multi-threaded OpenBLAS only adds synchronisation there, and
    on a loaded 2-core machine it made a 1-minute calibration 5-8x slower.
    """

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            return func(*args, **kwargs)
        with threadpool_limits(limits=1, user_api="blas"):
            return func(*args, **kwargs)

    return wrapper


__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "DecodeResult",
    "GestureDecoder",
    "GestureHMM",
    "accuracy",
    "balanced_accuracy",
    "confusion_matrix",
    "load_model",
    "parse_gesture_order",
    "parse_label_map",
    "protocol_frame_labels",
    "sample_frame_labels",
    "window_labels",
]

FORMAT = "hsiopt-gesture-hmm"
FORMAT_VERSION = 3  # 3: the rest gate (rest_gate, rest_ceiling)
READABLE_VERSIONS = (1, 2, 3)
N_STATES = len(GESTURES)
REST = GESTURES.index("rest")
#: Numerical limits a loaded model must respect (features are at most ~1e4 in magnitude: the
#: variance of int8 samples is below 128^2).
MAX_ABS_MEAN = 1e6
MAX_VARIANCE = 1e8
MIN_VARIANCE = 1e-12
MAX_CONDITION = 1e12


def parse_gesture_order(order: Sequence[str] | str) -> list[int]:
    """Gesture indices of a protocol order (names or ``"a,b,..."``); every gesture must appear."""
    if isinstance(order, str):
        order = [p.strip() for p in order.split(",") if p.strip()]
    order = list(order)
    if not order:
        raise InputError("the gesture order is empty")
    codes = []
    for name in order:
        if name not in GESTURES:
            raise InputError(f"unknown gesture {name!r} in order; choose from {', '.join(GESTURES)}")
        codes.append(GESTURES.index(name))
    missing = [GESTURES[k] for k in range(N_STATES) if k not in codes]
    if missing:
        raise InputError(f"the calibration order must contain every gesture; missing {missing[0]!r}")
    return codes


def protocol_frame_labels(
    frame_t: np.ndarray,
    window_s: float,
    order: Sequence[str] | str = GESTURES,
    gesture_seconds: float = 3.0,
    start_s: float = 0.0,
    guard_s: float = 0.25,
) -> np.ndarray:
    """Labels of feature frames from the calibration protocol.

    Parameters
    ----------
    frame_t : ndarray, shape (k,)
        Frame times (end of window), s from the first sample.
    window_s : float
        Window length, s.
    order : sequence of str or comma-separated str
        Gesture order of the protocol (each gesture at least once).
    gesture_seconds : float
        Time per gesture, s.
    start_s : float
        When the first gesture starts, s from the first sample.
    guard_s : float
        A window must start at least this long after its cue (reaction time), s.

    Returns
    -------
    labels : ndarray, shape (k,), int
        Gesture index (GESTURES order), or -1 for frames left unlabelled.
    """
    codes = np.array(parse_gesture_order(order))
    if not (gesture_seconds > 0 and window_s > 0 and guard_s >= 0):
        raise InputError("gesture_seconds and window_s must be > 0 and guard_s >= 0")
    end = np.asarray(frame_t, dtype=float) - start_s
    begin = end - window_s
    eps = 1e-9
    seg_begin = np.floor((begin - guard_s + eps) / gesture_seconds)
    seg_end = np.floor((end - eps) / gesture_seconds)
    ok = (begin >= -eps) & (seg_begin == seg_end)
    labels = np.full(end.shape, -1, dtype=int)
    labels[ok] = codes[seg_end[ok].astype(int) % len(codes)]
    return labels


def window_labels(sample_labels: np.ndarray, settings: FeatureSettings) -> tuple[np.ndarray, np.ndarray]:
    """Ground truth for feature frames from per-sample labels.

    Returns
    -------
    labels : ndarray, shape (k,), int
        Majority label of each window (ties: the later gesture).
    pure : ndarray, shape (k,), bool
        True where the whole window has one label.
    """
    y = np.asarray(sample_labels, dtype=int)
    W, S = settings.window_samples, settings.shift_samples
    k = settings.n_frames(y.shape[0])
    counts = np.zeros((y.shape[0] + 1, N_STATES))
    np.cumsum(np.eye(N_STATES)[y], axis=0, out=counts[1:])
    starts = np.arange(k) * S
    per_window = counts[starts + W] - counts[starts]
    # ties go to the later gesture: the last sample's label breaks them
    per_window[np.arange(k), y[starts + W - 1]] += 0.5
    return np.argmax(per_window, axis=1), per_window.max(axis=1) >= W


def accuracy(predicted: np.ndarray, truth: np.ndarray) -> float:
    """Fraction of frames where ``predicted == truth``."""
    predicted, truth = np.asarray(predicted), np.asarray(truth)
    if predicted.shape != truth.shape or predicted.size == 0:
        raise InputError("predicted and truth must be non-empty and of the same shape")
    return float(np.mean(predicted == truth))


def confusion_matrix(predicted: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Counts ``C[i, j]`` of frames of true gesture i decoded as j, shape (5, 5)."""
    out = np.zeros((N_STATES, N_STATES), dtype=int)
    np.add.at(out, (np.asarray(truth, dtype=int), np.asarray(predicted, dtype=int)), 1)
    return out


def balanced_accuracy(predicted: np.ndarray, truth: np.ndarray) -> float:
    """Mean over the gestures present in ``truth`` of the fraction of their frames decoded right."""
    predicted, truth = np.asarray(predicted), np.asarray(truth)
    if predicted.shape != truth.shape or predicted.size == 0:
        raise InputError("predicted and truth must be non-empty and of the same shape")
    recalls = [np.mean(predicted[truth == k] == k) for k in np.unique(truth)]
    return float(np.mean(recalls))


def sample_frame_labels(sample_labels: np.ndarray, settings: FeatureSettings,
                        guard_s: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Frame labels from per-sample labels (a recording's label column, -1 = not a gesture).

    Returns
    -------
    clean : ndarray, shape (k,), int
        The gesture of frames whose whole window holds one gesture and starts at least
        ``guard_s`` after that gesture's run began; -1 elsewhere (for training).
    truth : ndarray, shape (k,), int
        The majority label of each window (ties: the later one), -1 where the majority is not a
        gesture (for scoring).
    """
    y = np.asarray(sample_labels, dtype=int)
    W, S = settings.window_samples, settings.shift_samples
    k = settings.n_frames(y.shape[0])
    starts = np.arange(k) * S
    onehot = np.zeros((y.shape[0], N_STATES + 1))
    onehot[np.arange(y.shape[0]), np.where(y >= 0, y, N_STATES)] = 1.0
    counts = np.zeros((y.shape[0] + 1, N_STATES + 1))
    np.cumsum(onehot, axis=0, out=counts[1:])
    per_window = counts[starts + W] - counts[starts]
    last = np.where(y[starts + W - 1] >= 0, y[starts + W - 1], N_STATES)
    per_window[np.arange(k), last] += 0.5
    major = np.argmax(per_window, axis=1)
    truth = np.where(major < N_STATES, major, -1)
    pure = per_window[np.arange(k), major] >= W
    # run starts: samples since the label last changed
    change = np.concatenate([[0], np.flatnonzero(np.diff(y)) + 1])
    run_start = change[np.searchsorted(change, starts, side="right") - 1]
    guard = int(round(guard_s * settings.rate))
    clean = np.where(pure & (truth >= 0) & (starts - run_start >= guard), truth, -1)
    return clean, truth


def parse_label_map(text: str | dict | None, present: Iterable[int] | None = None) -> dict[int, int]:
    """``"7=fist,3=spread,..."`` -> {file label: state}; unmapped labels are left out.

    ``present``: the labels found in the file; a mapped label absent from it is an error, as is an
    unknown gesture name or a label mapped twice. ``None`` maps labels 0..4 to GESTURES order.
    """
    if text is None:
        mapping = {k: k for k in range(N_STATES)}
    elif isinstance(text, dict):
        mapping = {int(k): (GESTURES.index(v) if isinstance(v, str) else int(v))
                   for k, v in text.items()}
    else:
        mapping = {}
        for part in (p.strip() for p in str(text).split(",")):
            if not part:
                continue
            key, sep, name = part.partition("=")
            key, name = key.strip(), name.strip()
            if not sep:
                raise InputError(f"label map entry {part!r} is not LABEL=GESTURE")
            try:
                label = int(key)
            except ValueError:
                raise InputError(f"label map entry {part!r}: {key!r} is not an integer label") \
                    from None
            if name not in GESTURES:
                raise InputError(f"label map entry {part!r}: unknown gesture {name!r}; choose "
                                 f"from {', '.join(GESTURES)}")
            if label in mapping:
                raise InputError(f"label map maps label {label} twice")
            mapping[label] = GESTURES.index(name)
        if not mapping:
            raise InputError("the label map is empty")
    if present is not None:
        present = {int(v) for v in present}
        missing = sorted(set(mapping) - present)
        if missing and text is not None:
            raise InputError(f"label map names label {missing[0]}, which does not occur in the "
                             f"labels read (labels there: {', '.join(map(str, sorted(present)))})")
    return mapping


def map_labels(sample_labels: np.ndarray, mapping: dict[int, int]) -> np.ndarray:
    """Per-sample states from file labels through ``mapping`` (unmapped: -1)."""
    y = np.asarray(sample_labels)
    out = np.full(y.shape, -1, dtype=int)
    for label, state in mapping.items():
        out[y == label] = state
    return out


@dataclass
class DecodeResult:
    """Decoded frames.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Frame times (end of window), s from the first sample.
    states : ndarray, shape (k,), int
        Decoded gesture index per frame (GESTURES order).
    posterior : ndarray, shape (k, 5)
        Filtering posterior p(state | frames up to now).
    """

    t: np.ndarray
    states: np.ndarray
    posterior: np.ndarray

    @property
    def gestures(self) -> list[str]:
        """Decoded gesture names."""
        return [GESTURES[k] for k in self.states]


def _auto_or(value, check, name):
    if isinstance(value, str) and value == "auto":
        return "auto"
    return check(value, name)


def _probability(value, name, low=0.0, high=1.0, open_low=True):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number or 'auto', got {value!r}") from None
    if not (math.isfinite(v) and (v > low if open_low else v >= low) and v <= high):
        raise InputError(f"{name} must be in {'(' if open_low else '['}{low:g}, {high:g}], "
                         f"got {value!r}")
    return v


class GestureHMM:
    """Five-state Gaussian HMM over EMG feature frames, trained with held-out model selection.

    Parameters
    ----------
    features : str
        Feature set (:mod:`hsiopt.myo.features`), or ``"auto"`` (default): chosen on held-out
        folds among :data:`hsiopt.myo.gesture_selection.FEATURE_CANDIDATES`, per-channel
        log-variance over the whole window or its last 0.4 / 0.3 / 0.2 s, or the window and its
        last 0.2 s side by side (our choices, see docs/gestures.md; every candidate has the same
        frames, frame times and labels). The paper's is ``"mean_std"``.
    window_s, shift_s : float
        Window length and shift, s. Default 0.5 s and 0.1 s (ours; the paper's 1 s / 0.2 s
        straddle a gesture change in twice as many frames).
    rate : float
        EMG rate, Hz.
    covariance_type : {"auto", "tied", "full", "diag"}
        Emission covariance; ``"auto"`` chooses between ``"tied"`` and ``"diag"`` on held-out
        folds (:data:`~hsiopt.myo.gesture_selection.AUTO_COVARIANCE_TYPES`; ``"full"``, one
        covariance per state, overfits one repetition and is used only when asked for).
        ``"tied"`` is one shared covariance (the Gaussian classifier is then LDA).
    shrinkage : {"auto", "ledoit_wolf", "oas"} or float in [0, 1]
        Shrinkage of full/tied covariances toward a scaled identity: scikit-learn's estimators
        (intensity from the data) or a fixed weight; ``"auto"`` chooses between the two
        estimators on held-out folds.
    self_transition : "auto" or float in [0.2, 1)
        Probability of keeping the gesture from one frame to the next; the other four share the
        rest. 0.2 is the uniform matrix (the per-window classifier).
    emission_weight : "auto" or float in (0, 1]
        Exponent on the emission likelihood in the forward recursion (1: the textbook HMM).
    baum_welch : "auto", bool
        Refine means and covariances with Baum-Welch after the supervised fit: always, never, or
        where it improves the held-out folds.
    rest_gate : float in (0, 1), "auto" or None
        The rest gate (:func:`hsiopt.myo.gesture_selection.gate_rest`, ours): a frame whose every
        feature is below this quantile of the calibration's rest frames is decoded as rest.
        Default :data:`~hsiopt.myo.gesture_selection.REST_GATE_QUANTILE` (0.9, a design
        constant like the window, fixed in the sixth pass: see docs/gestures.md); ``"auto"``
        chooses on held-out folds between no gate and that quantile; None: no gate. Only for
        activity features (:func:`~hsiopt.myo.gesture_selection.gate_applies`); otherwise off.
    n_iter : int
        Maximum Baum-Welch iterations.
    guard_s : float
        A labelled window must start at least this long after its gesture began, s.
    selection_rule : {"one_se", "max_accuracy"}
        How the held-out scores choose: ``"one_se"`` (default) the fewest held-out spurious
        onsets among the candidates within one standard error of the best held-out accuracy
        (:func:`hsiopt.myo.gesture_selection.choose_candidate`); ``"max_accuracy"`` the best
        held-out frame accuracy (ties to the simpler candidate), the rule of the first pass.
    """

    def __init__(
        self,
        features: str = "auto",
        window_s: float = 0.5,
        shift_s: float = 0.1,
        rate: float = EMG_RATE_HZ,
        covariance_type: str = "auto",
        shrinkage: str | float = "auto",
        self_transition: str | float = "auto",
        emission_weight: str | float | None = "auto",
        baum_welch: str | bool = "auto",
        n_iter: int = 10,
        guard_s: float = 0.25,
        selection_rule: str = "one_se",
        rest_gate: str | float | None = sel.REST_GATE_QUANTILE,
    ):
        if not isinstance(features, str):
            raise InputError(f"features must be a feature-set name or 'auto', got {features!r}")
        self.feature_set = features.strip().lower()
        self.feature_candidates = (sel.feature_candidates(window_s) if self.feature_set == "auto"
                                   else (features,))
        #: The frames training reads (with ``features="auto"``: every candidate's columns).
        self.training_settings = FeatureSettings(
            features=sel.feature_union(self.feature_candidates), window_s=window_s,
            shift_s=shift_s, rate=rate)
        #: The frames the model reads: ``training_settings`` until trained, then the chosen set.
        self.settings = self.training_settings
        if covariance_type not in ("auto",) + sel.COVARIANCE_TYPES:
            raise InputError(f"covariance_type must be 'auto', 'tied', 'full' or 'diag', got "
                             f"{covariance_type!r}")
        if not (isinstance(shrinkage, str) and shrinkage in ("auto",) + sel.SHRINKAGE_METHODS):
            shrinkage = _probability(shrinkage, "shrinkage", open_low=False)
        if emission_weight is None:  # format version 1: shift / window
            emission_weight = min(1.0, shift_s / window_s)
        self.self_transition = _auto_or(self_transition, lambda v, n: _probability(
            v, n, low=1.0 / N_STATES, open_low=False, high=1.0 - 1e-9), "self_transition")
        self.emission_weight = _auto_or(emission_weight, _probability, "emission_weight")
        if baum_welch not in ("auto", True, False):
            raise InputError(f"baum_welch must be 'auto', True or False, got {baum_welch!r}")
        if isinstance(n_iter, bool) or int(n_iter) != n_iter or int(n_iter) < 0:
            raise InputError("n_iter must be an integer >= 0")
        if not (math.isfinite(guard_s) and guard_s >= 0):
            raise InputError("guard_s must be >= 0")
        if selection_rule not in ("one_se", "max_accuracy"):
            raise InputError(f"selection_rule must be 'one_se' or 'max_accuracy', got "
                             f"{selection_rule!r}")
        self.selection_rule = selection_rule
        if rest_gate is not None and rest_gate != "auto":
            rest_gate = _probability(rest_gate, "rest_gate")
            if rest_gate >= 1.0:
                raise InputError(f"rest_gate must be 'auto', None or a quantile in (0, 1), got "
                                 f"{rest_gate!r}")
        self.rest_gate = rest_gate
        #: Per-feature ceiling of the rest gate, shape (d,), or None (no gate); set by training.
        self.rest_ceiling_: np.ndarray | None = None
        self.covariance_type = covariance_type
        self.shrinkage = shrinkage
        self.baum_welch = baum_welch
        self.n_iter = int(n_iter)
        self.guard_s = float(guard_s)
        self.means_: np.ndarray | None = None
        self.covars_: np.ndarray | None = None
        self.transmat_: np.ndarray | None = None
        self.startprob_ = np.full(N_STATES, 1.0 / N_STATES)
        self.training_: dict = {}

    @classmethod
    def paper(cls, rate: float = EMG_RATE_HZ) -> GestureHMM:
        """The decoder as the paper describes it: mean/std of each channel over 1 s windows with
        0.2 s shift, diagonal Gaussians, Baum-Welch always, untempered forward recursion. The
        paper gives no transition matrix: the order-free 0.8 (ours) is used."""
        return cls(features="mean_std", window_s=1.0, shift_s=0.2, rate=rate,
                   covariance_type="diag", shrinkage=0.0, self_transition=0.8,
                   emission_weight=1.0, baum_welch=True, rest_gate=None)

    def __repr__(self) -> str:
        state = "fitted" if self.is_fitted else "unfitted"
        return (f"GestureHMM({self.settings.features!r}, {self.settings.window_s:g} s / "
                f"{self.settings.shift_s:g} s, covariance={self.covariance_type!r}, "
                f"self_transition={self.self_transition!r}, "
                f"emission_weight={self.emission_weight!r}, {state})")

    # ------------------------------------------------------------------ model pieces
    @staticmethod
    def prior_transmat(self_transition: float) -> np.ndarray:
        """``p`` on the diagonal, ``(1-p)/4`` elsewhere, shape (5, 5)."""
        off = (1.0 - self_transition) / (N_STATES - 1)
        return np.full((N_STATES, N_STATES), off) + np.eye(N_STATES) * (self_transition - off)

    @property
    def is_fitted(self) -> bool:
        return self.means_ is not None

    def _require_fitted(self):
        if not self.is_fitted:
            raise InputError("the gesture model is not trained: call fit_calibration first")

    def _prepare(self):
        """Factor the covariances once (called after the parameters change)."""
        self._factors = sel.gaussian_factors(self.covars_)

    def log_emission(self, X: np.ndarray) -> np.ndarray:
        """Log-density of each frame under each state's Gaussian.

        Parameters
        ----------
        X : ndarray, shape (k, d) or (d,)

        Returns
        -------
        logB : ndarray, shape (k, 5) (or (5,) for one frame)
            ``-inf`` where a density underflows (never NaN), and for every gesture but rest on
        the frames the rest gate holds (:attr:`rest_ceiling_`).
        """
        self._require_fitted()
        X = np.asarray(X, dtype=float)
        single = X.ndim == 1
        X2 = np.atleast_2d(X)
        if X2.shape[1] != self.means_.shape[1]:
            raise InputError(f"feature frames have {X2.shape[1]} values, the model expects "
                             f"{self.means_.shape[1]}")
        out = sel.gate_rest(sel.log_gaussian(X2, self.means_, factors=self._factors), X2,
                            self.rest_ceiling_)
        return out[0] if single else out

    # ------------------------------------------------------------------ training
    @_single_thread_blas
    def fit_calibration(
        self,
        emg: np.ndarray,
        order: Sequence[str] | str = GESTURES,
        gesture_seconds: float = 3.0,
        start_s: float | str = 0.0,
    ) -> GestureHMM:
        """Train from a calibration recording made with the paper's protocol.

        Parameters
        ----------
        emg : ndarray, shape (n, 8)
            EMG samples from the first sample of the recording.
        order : sequence of str or comma-separated str
            The order in which the recording presents the gestures (cycling).
        gesture_seconds : float
            Seconds per gesture (paper: 3).
        start_s : float or "auto"
            When the first gesture starts, s after the first sample (negative: before the
            recording began). ``"auto"``: estimated with :meth:`estimate_start`.

        Returns
        -------
        self
        """
        t, X = emg_features(emg, self.training_settings)
        if isinstance(start_s, str):
            if start_s != "auto":
                raise InputError(f"start must be a number of seconds or 'auto', got {start_s!r}")
            start_s = self.estimate_start(emg, order, gesture_seconds)
        elif not np.isfinite(start_s):
            raise InputError(f"start must be finite, got {start_s!r}")
        labels = protocol_frame_labels(t, self.settings.window_s, order, gesture_seconds,
                                       start_s, self.guard_s)
        centre = protocol_frame_labels(t - 0.5 * self.settings.window_s, 1e-9, order,
                                       gesture_seconds, start_s, 0.0)
        first = int(np.searchsorted(t - self.settings.window_s, start_s - 1e-9))
        self._fit(X[first:], labels[first:], centre[first:])
        self.training_["start_s"] = float(start_s)
        self.training_["labels_from"] = "protocol"
        return self

    @_single_thread_blas
    def fit_labelled(self, emg: np.ndarray, sample_labels: np.ndarray) -> GestureHMM:
        """Train from a recording with a label per sample (GESTURES index, -1 = left out).

        Frames whose window holds one gesture (and starts ``guard_s`` after it began) train the
        Gaussians; every frame is decoded in the held-out folds and scored against its majority
        label.
        """
        emg = np.asarray(emg)
        y = np.asarray(sample_labels)
        if y.shape != (emg.shape[0],):
            raise InputError(f"{y.shape[0] if y.ndim else 0} labels for {emg.shape[0]} samples")
        _, X = emg_features(emg, self.training_settings)
        clean, truth = sample_frame_labels(y, self.training_settings, self.guard_s)
        self._fit(X, clean, truth)
        self.training_["labels_from"] = "label column"
        return self

    @_single_thread_blas
    def fit_frames(self, X: np.ndarray, labels: np.ndarray,
                   frame_truth: np.ndarray | None = None,
                   lengths: Sequence[int] | None = None) -> GestureHMM:
        """Train from feature frames with (partial) labels (-1 = unlabelled).

        Parameters
        ----------
        X : ndarray, shape (k, d)
            Feature frames with :attr:`training_settings` (``emg_features(emg,
            model.training_settings)``; with ``features="auto"`` every candidate's columns): one
            sequence, or several concatenated (``lengths``, as in hmmlearn). With
            ``features="auto"``, frames of the first candidate alone (the whole-window
            log-variance, 8 columns, as before the third pass) are accepted too; the time scale
            is then not chosen.
        labels : ndarray, shape (k,), int
            Gesture index per clean frame, -1 where unknown. Every gesture needs at least 3
            labelled frames. These fit the Gaussians.
        frame_truth : ndarray, shape (k,), int, optional
            Best-guess gesture of *every* frame (-1 unknown); defines the repetitions (folds) and
            scores the candidates. Default: ``labels``.
        lengths : sequence of int, optional
            Lengths of the concatenated sequences.
        """
        return self._fit(X, labels, frame_truth, lengths)

    def _fit(self, X, labels, frame_truth=None, lengths=None) -> GestureHMM:
        X = np.asarray(X, dtype=float)
        labels = np.asarray(labels, dtype=int)
        if X.ndim != 2 or labels.shape != (X.shape[0],):
            raise InputError("X must be (k, d) and labels (k,)")
        candidates, union = self.feature_candidates, self.training_settings
        first = dataclasses.replace(union, features=candidates[0])
        if X.shape[1] != union.n_features and X.shape[1] == first.n_features:
            # frames of the whole-window set only (fit_frames as before the third pass): the
            # time scale cannot be chosen from them
            candidates, union = (candidates[0],), first
        elif X.shape[1] != union.n_features:
            raise InputError(f"feature frames have {X.shape[1]} values; training reads "
                             f"{union.n_features} ({union.features!r})")
        if not np.all(np.isfinite(X)):
            raise InputError("feature frames contain NaN or infinite values")
        if X.shape[0] and np.all(np.ptp(X, axis=0) == 0):
            raise InputError("the calibration carries no signal: every feature is constant "
                             "(a flat or all-zero EMG recording)")
        counts = np.bincount(labels[labels >= 0], minlength=N_STATES)[:N_STATES]
        if counts.min() < 3:
            k = int(np.argmin(counts))
            raise InputError(
                f"calibration too short or misaligned: gesture {GESTURES[k]!r} has {counts[k]} "
                "clean feature frames, need at least 3 (check gesture_seconds, order, the "
                "labels and the recording length)", parameter=("gesture_seconds", "order"))
        truth = labels if frame_truth is None else np.asarray(frame_truth, dtype=int)
        if truth.shape != labels.shape:
            raise InputError("frame_truth must have one entry per frame")
        seq = sel.sequence_ids(X.shape[0], lengths)
        floor = sel.variance_floor(X)
        info = {"n_frames": int(X.shape[0]), "n_labelled": int(counts.sum()),
                "labelled_per_gesture": dict(zip(GESTURES, counts.tolist())),
                "warnings": []}
        choice = self._select(X, labels, truth, seq, floor, info, candidates, union.features)
        columns = feature_columns(choice["features"], union.features)
        X, floor = X[:, columns], floor[columns]
        self.settings = dataclasses.replace(union, features=choice["features"])
        means, covars, intensity = sel.fit_gaussians(X, labels, choice["covariance_type"],
                                                     choice["shrinkage"], floor)
        self.covariance_type = choice["covariance_type"]
        self.shrinkage = choice["shrinkage"]
        self.self_transition = choice["self_transition"]
        self.emission_weight = choice["emission_weight"]
        self.rest_gate = choice["rest_gate"]
        self.rest_ceiling_ = (None if self.rest_gate is None
                              else sel.rest_ceiling(X, labels, self.rest_gate))
        if self.rest_ceiling_ is None:
            self.rest_gate = None
        self.transmat_ = self.prior_transmat(self.self_transition)
        self.startprob_ = np.full(N_STATES, 1.0 / N_STATES)
        self.means_, self.covars_ = means, covars
        self._prepare()
        info["shrinkage_intensity"] = intensity
        info["init_window_accuracy"] = accuracy(self.classify_windows(X[labels >= 0]),
                                                labels[labels >= 0])
        info["baum_welch_used"] = False
        info["baum_welch_iterations"] = 0
        if choice["baum_welch"] and self.n_iter > 0:
            refined = _baum_welch(X, seq, means, covars, self.covariance_type, floor,
                                  self.transmat_, self.n_iter)
            if refined is None:
                info["warnings"].append("Baum-Welch failed numerically; kept the supervised model")
            else:
                new_means, new_covars, iterations = refined
                drift = _drifted_states(new_means, means, covars)
                if drift:
                    info["warnings"].append(
                        "Baum-Welch swapped or merged states (" + "; ".join(drift)
                        + "); kept the supervised model")
                else:
                    self.means_, self.covars_ = new_means, new_covars
                    self._prepare()
                    info["baum_welch_used"] = True
                    info["baum_welch_iterations"] = iterations
        self.training_ = info
        for message in info["warnings"]:
            warnings.warn(message, stacklevel=3)
        return self

    def _candidates(self):
        covs = (sel.AUTO_COVARIANCE_TYPES if self.covariance_type == "auto"
                else (self.covariance_type,))
        shrinks = sel.SHRINKAGE_METHODS if self.shrinkage == "auto" else (self.shrinkage,)
        out = []
        for cov in covs:
            for shrink in (shrinks if cov != "diag" else (0.0,)):
                out.append((cov, shrink))
        return out

    def _gate_options(self, features: str) -> tuple:
        """The rest-gate quantiles to try for ``features`` (None: no gate), simplest first."""
        if self.rest_gate is None or not sel.gate_applies(features):
            return (None,)
        return (None, sel.REST_GATE_QUANTILE) if self.rest_gate == "auto" else (self.rest_gate,)

    def _select(self, X, labels, truth, seq, floor, info, feature_sets, union) -> dict:
        """Choose every 'auto' setting on held-out folds (``X``: frames of feature set ``union``;
        ``feature_sets``: the candidates among them); record the candidates' scores."""
        emissions = self._candidates()
        grid = sel.temporal_grid(self.self_transition, self.emission_weight)
        bw_options = [False, True] if self.baum_welch == "auto" else [bool(self.baum_welch)]
        if self.n_iter == 0:
            bw_options = [False]
        gates = {f: self._gate_options(f) for f in feature_sets}
        default = {"features": feature_sets[0],
                   "covariance_type": emissions[0][0], "shrinkage": emissions[0][1],
                   "self_transition": grid[0][0] if len(grid) == 1 else 0.8,
                   "emission_weight": grid[0][1] if len(grid) == 1 else 0.5,
                   "rest_gate": gates[feature_sets[0]][0],
                   "baum_welch": bw_options[-1] if len(bw_options) == 1 else False}
        undecided = (len(emissions) > 1 or len(grid) > 1 or len(bw_options) > 1
                     or len(feature_sets) > 1 or len(gates[feature_sets[0]]) > 1)
        if not undecided:
            info["selection"] = {"folds": 0, "scheme": "nothing to choose", "candidates": []}
            return default
        folds, scheme = sel.heldout_folds(truth, seq)
        overlap = max(self.settings.window_samples // self.settings.shift_samples - 1, 0)
        plan = []  # per fold: (train mask, held-out segments)
        for f in range(folds.max() + 1):
            train = sel.training_mask(folds, f, seq, overlap) & (labels >= 0)
            have = np.bincount(labels[train], minlength=N_STATES)
            held = sel.segments(folds == f, seq)
            if have.min() < 1 or not held:
                continue
            plan.append((train, held))
        if not plan:
            info["selection"] = {"folds": len(plan), "scheme": scheme, "candidates": [],
                                 "note": "too few repetitions to hold any out: defaults used"}
            info["warnings"].append("model selection skipped: the calibration has too few "
                                    "repetitions of some gesture to hold one out")
            return default
        results = []
        spurious_all: list[int] = []
        n_heldout = 0
        columns = {f: feature_columns(f, union) for f in feature_sets}
        for features, (cov, shrink) in ((f, e) for f in feature_sets for e in emissions):
            Xf, floor_f = X[:, columns[features]], floor[columns[features]]
            gate_options = gates[features]
            shape = (len(gate_options), len(grid))
            correct = np.zeros(shape)
            log_score = np.zeros(shape)
            spurious = np.zeros(shape, dtype=int)
            total = 0
            for train, held in plan:
                try:
                    fold_labels = np.where(train, labels, -1)
                    means, covars, _ = sel.fit_gaussians(Xf, fold_labels, cov, shrink, floor_f)
                    ceilings = [None if q is None else sel.rest_ceiling(Xf, fold_labels, q)
                                for q in gate_options]
                    for a, b in held:
                        known = truth[a:b] >= 0
                        if not known.any():
                            continue
                        plain = sel.log_gaussian(Xf[a:b], means, covars)
                        for g, ceiling in enumerate(ceilings):
                            post = sel.batched_forward(sel.gate_rest(plain, Xf[a:b], ceiling),
                                                       [t[0] for t in grid],
                                                       [t[1] for t in grid])
                            states = post.argmax(axis=2)
                            correct[g] += (states[:, known] == truth[a:b][known]).sum(axis=1)
                            true_post = post[:, np.flatnonzero(known), truth[a:b][known]]
                            log_score[g] += np.log(np.maximum(true_post, 1e-300)).sum(axis=1)
                            spurious[g] += [sel.event_errors(st, truth[a:b])[0] for st in states]
                        total += int(known.sum())
                except np.linalg.LinAlgError:
                    correct[:] = -1
                    break
            n_heldout = max(n_heldout, total)
            scores = correct / max(total, 1)
            log_score /= max(total, 1)
            for g, q in enumerate(gate_options):
                for (p, w), sc, sp, ls in zip(grid, scores[g], spurious[g], log_score[g]):
                    results.append({"features": features, "covariance_type": cov,
                                    "shrinkage": shrink,
                                    "self_transition": p, "emission_weight": w,
                                    "rest_gate": q,
                                    "baum_welch": False, "heldout_accuracy": float(sc),
                                    "heldout_spurious_onsets": int(sp),
                                    "heldout_log_score": float(ls)})
                    spurious_all.append(int(sp))
        accuracies = [r["heldout_accuracy"] for r in results]
        chosen = (sel.choose_candidate(accuracies, spurious_all, n_heldout,
                                       [r["heldout_log_score"] for r in results])
                  if self.selection_rule == "one_se"
                  else int(np.flatnonzero(np.asarray(accuracies) >= max(accuracies) - 1e-12)[0]))
        best = results[chosen]
        best = dict(best)
        if True in bw_options:
            cols = columns[best["features"]]
            bw_score = self._heldout_baum_welch(X[:, cols], labels, truth, seq, floor[cols],
                                                plan, best)
            results.append({**best, "baum_welch": True, "heldout_accuracy": bw_score,
                            "heldout_spurious_onsets": None, "heldout_log_score": None})
            if False not in bw_options or bw_score > best["heldout_accuracy"] + 1e-12:
                best = dict(results[-1])
        info["selection"] = {
            "folds": len(plan), "scheme": scheme,
            "chosen": {k: best[k] for k in ("features", "covariance_type", "shrinkage",
                                            "self_transition", "emission_weight", "rest_gate",
                                            "baum_welch")},
            "heldout_accuracy": best["heldout_accuracy"],
            "heldout_spurious_onsets": best["heldout_spurious_onsets"],
            "rule": self.selection_rule,
            "heldout_frames": n_heldout,
            "per_window_heldout_accuracy": max(
                (r["heldout_accuracy"] for r in results
                 if abs(r["self_transition"] - 1.0 / N_STATES) < 1e-12
                 and r["features"] == best["features"]
                 and r["covariance_type"] == best["covariance_type"]
                 and r["shrinkage"] == best["shrinkage"]
                 and r["rest_gate"] == best["rest_gate"]), default=None),
            "candidates": results,
        }
        return best

    def _heldout_baum_welch(self, X, labels, truth, seq, floor, plan, best) -> float:
        correct = total = 0
        for train, held in plan:
            means, covars, _ = sel.fit_gaussians(X, np.where(train, labels, -1),
                                                 best["covariance_type"], best["shrinkage"],
                                                 floor)
            ceiling = (None if best["rest_gate"] is None
                       else sel.rest_ceiling(X, np.where(train, labels, -1), best["rest_gate"]))
            transmat = self.prior_transmat(best["self_transition"])
            train_frames = np.ones(X.shape[0], dtype=bool)
            for a, b in held:
                train_frames[a:b] = False
            refined = _baum_welch(X[train_frames], seq[train_frames], means, covars,
                                  best["covariance_type"], floor, transmat, self.n_iter)
            if refined is not None and not _drifted_states(refined[0], means, covars):
                means, covars = refined[0], refined[1]
            for a, b in held:
                known = truth[a:b] >= 0
                if not known.any():
                    continue
                log_b = sel.gate_rest(sel.log_gaussian(X[a:b], means, covars), X[a:b], ceiling)
                post = sel.batched_forward(log_b, [best["self_transition"]],
                                           [best["emission_weight"]])
                correct += int((post[0].argmax(axis=1)[known] == truth[a:b][known]).sum())
                total += int(known.sum())
        return correct / max(total, 1)

    def estimate_start(self, emg: np.ndarray, order: Sequence[str] | str = GESTURES,
                       gesture_seconds: float = 3.0) -> float:
        """Estimate when the calibration protocol starts (lead-in and reaction time), s.

        1. Phase: try every start in ``[0, gesture_seconds)`` on the frame grid and keep the one
           whose protocol segments are purest: the smallest mean log-variance of the EMG power
           per channel within each labelled gesture (windows must lie wholly inside a segment).
        2. Cycle: the phase fixes the segment boundaries but not which segment is which gesture.
           Among the starts ``phase + j * gesture_seconds``, ``j = -1 .. len(order) - 2`` (one
           cycle of distinct labellings), keep the one whose ``rest`` segments have the lowest
           EMG power, as rest is the quietest gesture. So the lead-in before the first cue must
           be shorter than ``(len(order) - 1) * gesture_seconds`` (12 s with the defaults), and
           the recording may begin at most one gesture period after the first cue.

        Parameters
        ----------
        emg : ndarray, shape (n, 8)
            The calibration EMG from its first sample.
        order, gesture_seconds
            The protocol (see :meth:`fit_calibration`).

        Returns
        -------
        start_s : float
            May be negative (the recording began after the first cue).
        """
        if not gesture_seconds > 0:
            raise InputError("gesture_seconds must be > 0")
        codes = parse_gesture_order(order)
        power_settings = FeatureSettings(features="logvar", window_s=self.settings.window_s,
                                         shift_s=self.settings.shift_s, rate=self.settings.rate)
        t, P = emg_features(emg, power_settings)
        window = power_settings.window_s

        def segment_labels(start):
            return protocol_frame_labels(t, window, [GESTURES[c] for c in codes],
                                         gesture_seconds, start, 0.0)

        best_phase, best_score = None, np.inf
        for phase in np.arange(0.0, gesture_seconds - 1e-9, power_settings.shift_s):
            labels = segment_labels(float(phase))
            counts = np.bincount(labels[labels >= 0], minlength=N_STATES)
            if counts.min() < 3:
                continue
            score = sum(counts[k] * P[labels == k].var(axis=0).sum()
                        for k in range(N_STATES)) / counts.sum()
            if score < best_score - 1e-12:
                best_phase, best_score = float(phase), score
        if best_phase is None:
            raise InputError("calibration too short to estimate its start: no start gives every "
                             "gesture 3 clean frames")
        rest = GESTURES.index("rest")
        best, quietest = best_phase, np.inf
        for j in range(-1, len(codes) - 1):  # one cycle of distinct label assignments
            start = best_phase + j * gesture_seconds
            labels = segment_labels(start)
            if (labels == rest).sum() < 3:
                continue
            loudness = P[labels == rest].mean()
            if loudness < quietest:
                best, quietest = start, loudness
        return float(best)

    # ------------------------------------------------------------------ decoding
    def features(self, emg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Feature frames of EMG with the model's settings: ``(t, X)``."""
        return emg_features(emg, self.settings)

    def classify_windows(self, X: np.ndarray) -> np.ndarray:
        """Per-window classifier: argmax of the emission density (no temporal smoothing)."""
        return np.argmax(self.log_emission(np.atleast_2d(X)), axis=1)

    def filter(self, X: np.ndarray) -> np.ndarray:
        """Filtering posteriors p(state_t | x_1..x_t) of a frame sequence, shape (k, 5).

        The recursion of :class:`GestureDecoder` (:func:`~hsiopt.myo.gesture_decoder.forward_filter`)
        over all frames at once.
        """
        log_b = self.emission_weight * self.log_emission(np.atleast_2d(X))
        return np.exp(forward_filter(log_b, self.transmat_, self.startprob_)[0])

    def decode(self, emg: np.ndarray, threshold: float | None = None) -> DecodeResult:
        """Decode an EMG recording: features, then the forward recursion (as :class:`GestureDecoder`)."""
        t, X = self.features(emg)
        decoder = GestureDecoder(self, threshold=threshold)
        posterior = self.filter(X).reshape(-1, N_STATES)
        states = np.array([decoder.decide(p) for p in posterior], dtype=int)
        return DecodeResult(t=t, states=states, posterior=posterior)

    def to_hmmlearn(self):
        """The same model as an ``hmmlearn.hmm.GaussianHMM`` (for cross-checks), without the rest
        gate (hmmlearn has none): it agrees with :meth:`filter` where no frame is gated."""
        from hmmlearn import hmm

        self._require_fitted()
        cov = "full" if self.covariance_type == "tied" else self.covariance_type
        model = hmm.GaussianHMM(n_components=N_STATES, covariance_type=cov,
                                init_params="", params="")
        model.n_features = self.means_.shape[1]
        model.startprob_ = self.startprob_.copy()
        model.transmat_ = self.transmat_.copy()
        model.means_ = self.means_.copy()
        model.covars_ = self.covars_.copy()
        return model

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict:
        """JSON-able description (format, version, gestures, settings, parameters)."""
        self._require_fitted()
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "gestures": list(GESTURES),
            "feature_settings": self.settings.to_dict(),
            "covariance_type": self.covariance_type,
            "shrinkage": self.shrinkage,
            "self_transition": self.self_transition,
            "emission_weight": self.emission_weight,
            "baum_welch": self.baum_welch,
            "rest_gate": self.rest_gate,
            "rest_ceiling": None if self.rest_ceiling_ is None else self.rest_ceiling_.tolist(),
            "n_iter": self.n_iter,
            "guard_s": self.guard_s,
            "startprob": self.startprob_.tolist(),
            "transmat": self.transmat_.tolist(),
            "means": self.means_.tolist(),
            "covars": self.covars_.tolist(),
            "training": self.training_,
        }

    def save(self, path: str | os.PathLike) -> None:
        """Write the model as JSON (atomically: a failed write leaves an old file as it was)."""
        from hsiopt.io import write_json_atomic

        write_json_atomic(path, self.to_dict())

    @classmethod
    def from_dict(cls, data: dict, source: str = "model") -> GestureHMM:
        """Rebuild a model from :meth:`to_dict` output (format versions 1 to 3; before 3, no rest
        gate).

        Raises :class:`FileFormatError` if it is not one, or if its numbers cannot give a valid
        decoder: non-finite or huge means, covariances that are not positive definite, are
        ill-conditioned (condition number > 1e12) or have variances outside [1e-12, 1e8], a
        non-stochastic transition matrix, or a non-finite log-likelihood at a probe frame.
        """
        def bad(why: str):
            return FileFormatError(f"{source}: not a valid hsiopt gesture model: {why}")

        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise bad(f"'format' is not {FORMAT!r}")
        version = data.get("format_version")
        if isinstance(version, bool) or version not in READABLE_VERSIONS:
            raise FileFormatError(f"{source}: unsupported gesture-model format_version "
                                  f"{version!r} (this hsiopt reads "
                                  f"{', '.join(map(str, READABLE_VERSIONS))})")
        if data.get("gestures") != list(GESTURES):
            raise bad(f"gestures must be {list(GESTURES)}")
        try:
            fs = data["feature_settings"]
            for key in ("window_s", "shift_s", "rate"):
                if isinstance(fs[key], bool) or not isinstance(fs[key], (int, float)):
                    raise TypeError(f"feature_settings.{key} must be a number")
            for key in ("self_transition", "emission_weight"):
                value = data.get(key)
                if value is not None and (isinstance(value, bool)
                                          or not isinstance(value, (int, float))):
                    raise TypeError(f"{key} must be a number")
            model = cls(features=fs["features"], window_s=fs["window_s"], shift_s=fs["shift_s"],
                        rate=fs["rate"], covariance_type=data["covariance_type"],
                        shrinkage=data.get("shrinkage", 0.2),
                        self_transition=data["self_transition"],
                        emission_weight=data.get("emission_weight"),
                        baum_welch=data.get("baum_welch", "auto"),
                        n_iter=data.get("n_iter", 10), guard_s=data.get("guard_s", 0.25),
                        rest_gate=data.get("rest_gate"))
            if model.rest_gate == "auto":
                raise ValueError("a trained model names its rest gate, not 'auto'")
            if "auto" in (model.covariance_type, model.self_transition, model.emission_weight):
                raise ValueError("a trained model names its chosen settings, not 'auto'")
            arrays = {}
            for name in ("means", "covars", "transmat", "startprob"):
                arrays[name] = _number_array(data[name], name)
        except (KeyError, TypeError, ValueError, InputError) as exc:
            raise bad(f"{type(exc).__name__}: {exc}") from None
        means, covars = arrays["means"], arrays["covars"]
        transmat, startprob = arrays["transmat"], arrays["startprob"]
        d = model.settings.n_features
        want_cov = (N_STATES, d) if model.covariance_type == "diag" else (N_STATES, d, d)
        if means.shape != (N_STATES, d) or covars.shape != want_cov:
            raise bad(f"means/covars shapes {means.shape}/{covars.shape} do not match "
                      f"{N_STATES} states x {d} features")
        if transmat.shape != (N_STATES, N_STATES) or startprob.shape != (N_STATES,):
            raise bad("transmat must be 5x5 and startprob 5")
        for name, arr in arrays.items():
            if not np.all(np.isfinite(arr)):
                raise bad(f"{name} contains non-finite values")
        if np.any(np.abs(means) > MAX_ABS_MEAN):
            raise bad(f"means must be within +-{MAX_ABS_MEAN:g} (EMG features are far smaller)")
        if (np.any(transmat <= 0) or np.any(startprob <= 0)
                or not np.allclose(transmat.sum(axis=1), 1, atol=1e-8)
                or not np.isclose(startprob.sum(), 1, atol=1e-8)):
            raise bad("transmat rows and startprob must be positive and sum to 1")
        if model.covariance_type == "diag":
            eig = covars
            if np.any(covars <= 0):
                raise bad("variances must be > 0")
        else:
            if not np.allclose(covars, np.swapaxes(covars, 1, 2), rtol=1e-9, atol=1e-12):
                raise bad("covariances must be symmetric")
            if model.covariance_type == "tied" and not np.allclose(covars, covars[:1]):
                raise bad("a tied covariance must be the same for every state")
            eig = np.linalg.eigvalsh(covars)
            if np.any(eig <= 0):
                raise bad("covariances must be positive definite")
        if np.any(eig < MIN_VARIANCE) or np.any(eig > MAX_VARIANCE):
            raise bad(f"covariance eigenvalues must be within [{MIN_VARIANCE:g}, "
                      f"{MAX_VARIANCE:g}]")
        condition = eig.max(axis=-1) / eig.min(axis=-1)
        if np.any(condition > MAX_CONDITION):
            raise bad(f"a covariance is ill-conditioned (condition number "
                      f"{condition.max():.3g} > {MAX_CONDITION:g})")
        model.means_, model.covars_ = means, covars
        model.transmat_, model.startprob_ = transmat, startprob
        ceiling = data.get("rest_ceiling")
        if (ceiling is None) != (model.rest_gate is None):
            raise bad("rest_gate and rest_ceiling must both be given or both be null")
        if ceiling is not None:
            try:
                ceiling = _number_array(ceiling, "rest_ceiling")
            except TypeError as exc:
                raise bad(str(exc)) from None
            if ceiling.shape != (d,) or not np.all(np.isfinite(ceiling)):
                raise bad(f"rest_ceiling must be {d} finite numbers")
            if not sel.gate_applies(model.settings.features):
                raise bad(f"a rest gate needs activity features, not "
                          f"{model.settings.features!r}")
            model.rest_ceiling_ = ceiling
        training = data.get("training")
        model.training_ = training if isinstance(training, dict) else {}
        model._prepare()
        probe = np.vstack([means, means.mean(axis=0, keepdims=True)])
        if not np.all(np.isfinite(sel.log_gaussian(probe, means, factors=model._factors))):
            raise bad("the log-likelihood of a probe frame (the state means) is not finite")
        return model


def _number_array(value, name: str) -> np.ndarray:
    """A nested list of JSON numbers as a float array; booleans and strings are refused."""
    def walk(v):
        if isinstance(v, list):
            for item in v:
                walk(item)
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            raise TypeError(f"{name} must hold numbers only, found {type(v).__name__} {v!r}"[:120])

    walk(value)
    try:
        arr = np.asarray(value, dtype=float)
    except (ValueError, OverflowError) as exc:
        raise ValueError(f"{name}: {exc}") from None
    if arr.dtype == object:
        raise ValueError(f"{name} is ragged")
    return arr


def _baum_welch(X, seq, means, covars, covariance_type, floor, transmat, n_iter):
    """hmmlearn Baum-Welch on means and covariances (transitions fixed, order-free), from the
    supervised Gaussians; returns (means, covars, iterations) in our layout, or None."""
    import logging

    from hmmlearn import hmm

    lengths = np.diff(np.flatnonzero(np.concatenate([[True], np.diff(seq) != 0, [True]])))
    if X.shape[0] < 2 * N_STATES:
        return None
    model = hmm.GaussianHMM(n_components=N_STATES, covariance_type=covariance_type,
                            n_iter=n_iter, tol=1e-3, init_params="", params="mc",
                            min_covar=float(floor.min()), implementation="log")
    model.n_features = X.shape[1]
    model.startprob_ = np.full(N_STATES, 1.0 / N_STATES)
    model.transmat_ = transmat.copy()
    model.means_ = means.copy()
    model.covars_ = covars[0].copy() if covariance_type == "tied" else covars.copy()
    logger = logging.getLogger("hmmlearn")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model.fit(X, lengths=lengths.tolist())
    except (ValueError, np.linalg.LinAlgError):
        return None
    finally:
        logger.setLevel(level)
    new_means = np.asarray(model.means_)
    full = np.asarray(model.covars_)
    if covariance_type == "diag":
        new_covars = np.maximum(np.diagonal(full, axis1=1, axis2=2), floor)
    else:
        new_covars = full + 0.0
    if not (np.all(np.isfinite(new_means)) and np.all(np.isfinite(new_covars))):
        return None
    try:
        np.linalg.cholesky(new_covars) if new_covars.ndim == 3 else None
    except np.linalg.LinAlgError:
        return None
    return new_means, new_covars, int(model.monitor_.iter)


def _drifted_states(new_means, means, covars) -> list[str]:
    """States whose refined mean is nearest (in pooled-std units) to another gesture's mean."""
    pooled = np.sqrt(np.mean([c if c.ndim == 1 else np.diag(c) for c in covars], axis=0))
    dist = np.linalg.norm((new_means[:, None, :] - means[None, :, :]) / pooled, axis=2)
    nearest = np.argmin(dist, axis=1)
    return [f"state {k} ({GESTURES[k]}) drifted to {GESTURES[j]}"
            for k, j in enumerate(nearest) if j != k]


def load_model(path: str | os.PathLike) -> GestureHMM:
    """Load a model saved by :meth:`GestureHMM.save` (format versions 1 and 2).

    Raises
    ------
    FileFormatError
        The file is missing, not JSON, or not a (supported, numerically valid) gesture model.
    """
    from hsiopt.io import load_json

    data = load_json(path, name="gesture model")
    return GestureHMM.from_dict(data, source=str(path))
