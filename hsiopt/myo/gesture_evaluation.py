"""Cross-validation of the gesture decoder on labelled recordings, beside an LDA baseline.

:func:`cross_validate` is what ``hsiopt gestures evaluate`` runs: the recordings' per-sample
labels (a label column, or the calibration protocol's cues) define the repetitions of each
gesture; each fold holds some of them out, the decoder is trained on the rest (with its own
held-out model selection *inside* the training part: nested) and decodes the held-out stretches
as a live stream (forward recursion from a uniform start, every frame). Beside it, on the same
folds:

* the *per-window classifier*: the same trained Gaussians, argmax per frame, no smoothing;
* the *LDA baseline*: scikit-learn's ``LinearDiscriminantAnalysis`` on per-window log-variance
  (0.5 s windows, 0.1 s shift, the same labelled rule) -- the baseline issue 8 names.

Beside frame accuracy, every decoder's *spurious onsets per minute* of held-out data are counted
(:func:`hsiopt.myo.gesture_selection.event_errors` on each held-out stretch): decoded gesture
runs that are not the first detection of a real gesture, the flicker a pointer interface turns
into clicks.

Accuracy is also reported separately for frames within :data:`NEAR_CHANGE_S` of a change of
the frame truth (a cue change, where a participant's reaction time separates the EMG from the
labels) and for the frames away from changes.

Folds are defined on samples, so decoders with other windows are scored on the same held-out
time: a frame belongs to the fold of its window's centre sample, and trains a fold only if no
sample of its window is held out. Accuracy counts every held-out frame whose window's majority
label is a gesture (transitions included); balanced accuracy is the mean per-gesture recall.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from hsiopt.errors import InputError
from hsiopt.myo import gesture_selection as sel
from hsiopt.myo.features import FeatureSettings, emg_features, feature_columns
from hsiopt.myo.gestures import (
    GestureHMM,
    balanced_accuracy,
    confusion_matrix,
    sample_frame_labels,
)
from hsiopt.myo.samples import GESTURES

N_STATES = len(GESTURES)
LDA_SETTINGS = FeatureSettings(features="logvar", window_s=0.5, shift_s=0.1)


def protocol_sample_labels(n: int, rate: float, order: Sequence[int], gesture_seconds: float,
                           start_s: float = 0.0) -> np.ndarray:
    """Per-sample cue of the calibration protocol (GESTURES index; -1 before the first cue)."""
    t = np.arange(n) / rate - start_s
    seg = np.floor(t / gesture_seconds + 1e-9).astype(int)
    codes = np.asarray(order, dtype=int)
    return np.where(t >= 0, codes[np.mod(seg, codes.size)], -1)


def sample_folds(labels: Sequence[np.ndarray], scheme: str = "auto",
                 max_folds: int = 6) -> tuple[list[np.ndarray], str]:
    """Fold index of every sample of every recording (-1: in no fold) and a description.

    ``scheme``: ``"file"`` (one fold per recording), ``"repetition"`` (fold k = the k-th run of
    every gesture, see :func:`hsiopt.myo.gesture_selection.heldout_folds`) or ``"auto"`` (file
    with several recordings in which every labelled gesture occurs in at least two of them, else
    repetition: a dataset of one file per gesture cannot leave a file out).
    """
    if scheme not in ("auto", "file", "repetition"):
        raise InputError(f"folds must be auto, file or repetition, got {scheme!r}")
    if scheme == "auto":
        files_with = np.zeros(N_STATES, dtype=int)
        for y in labels:
            here = np.unique(np.asarray(y))
            files_with[here[(here >= 0) & (here < N_STATES)]] += 1
        seen = files_with > 0
        scheme = "file" if len(labels) > 1 and np.all(files_with[seen] >= 2) else "repetition"
    if scheme == "file":
        if len(labels) < 2:
            raise InputError("folds='file' needs at least 2 recordings (one fold per file)",
                             parameter="folds")
        return ([np.full(y.size, i, dtype=int) for i, y in enumerate(labels)],
                f"leave one file out ({len(labels)} folds)")
    y = np.concatenate(labels)
    seq = np.repeat(np.arange(len(labels)), [v.size for v in labels])
    folds, description = sel.heldout_folds(y, seq, max_folds=max_folds)
    bounds = np.cumsum([0] + [v.size for v in labels])
    return [folds[a:b] for a, b in zip(bounds[:-1], bounds[1:])], description


#: Frames this close to a change of the frame truth (s) count as "near a change".
NEAR_CHANGE_S = 0.5


def paired_difference(a: Sequence[float], b: Sequence[float], tol: float = 1e-12) -> dict:
    """Fold-by-fold difference ``a - b`` of two decoders scored on the same folds.

    Parameters
    ----------
    a, b : sequence of float, shape (n_folds,)
        Held-out accuracies of two decoders, fold by fold.
    tol : float
        Differences within ``tol`` count as level.

    Returns
    -------
    dict
        ``{"mean", "se", "above", "level", "below"}``: the mean difference, one standard error
        of that mean (``std(ddof=1) / sqrt(n_folds)``; None for one fold; it treats folds as
        independent) and how many folds ``a`` is above, level with and below ``b``.
    """
    diff = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if diff.size == 0:
        raise InputError("no folds to compare")
    se = float(np.std(diff, ddof=1) / np.sqrt(diff.size)) if diff.size > 1 else None
    return {"mean": float(diff.mean()), "se": se,
            "above": int(np.sum(diff > tol)), "level": int(np.sum(np.abs(diff) <= tol)),
            "below": int(np.sum(diff < -tol))}


def near_change(truth: np.ndarray, radius: int) -> np.ndarray:
    """Frames within ``radius`` frames of a change of ``truth`` (one contiguous stretch), shape
    (k,) bool: frame ``i`` is near a change if ``truth[j] != truth[j + 1]`` for some ``j`` with
    ``i - radius <= j + 1 <= i + radius`` (its own label or one at most ``radius`` frames away
    differs)."""
    truth = np.asarray(truth)
    after = np.flatnonzero(np.diff(truth) != 0) + 1  # first frame of each new label
    mask = np.zeros(truth.size, dtype=bool)
    if after.size:
        idx = np.arange(truth.size)
        pos = np.searchsorted(after, idx)
        left = np.abs(idx - after[np.maximum(pos - 1, 0)])
        right = np.abs(after[np.minimum(pos, after.size - 1)] - idx)
        mask = np.minimum(left, right) <= radius
    return mask


def _frame_folds(fold_samples: np.ndarray, settings: FeatureSettings, n_frames: int):
    """(fold of each frame's centre sample, list of folds each frame's window touches)."""
    W, S = settings.window_samples, settings.shift_samples
    starts = np.arange(n_frames) * S
    centre = fold_samples[starts + W // 2]
    touched = [np.unique(fold_samples[a:a + W]) for a in starts]
    return centre, touched


def _prepare(emgs, labels, settings, guard_s, fold_samples):
    out = []
    for emg, y, fs in zip(emgs, labels, fold_samples):
        _, X = emg_features(emg, settings)
        clean, truth = sample_frame_labels(y, settings, guard_s)
        centre, touched = _frame_folds(fs, settings, X.shape[0])
        out.append((X, clean, truth, centre, touched))
    return out


def cross_validate(emgs: Sequence[np.ndarray], labels: Sequence[np.ndarray],
                   make_model: Callable[[], GestureHMM] = GestureHMM, folds: str = "auto",
                   baseline: bool = True) -> dict:
    """Cross-validate a decoder on labelled recordings.

    Parameters
    ----------
    emgs : sequence of ndarray, shape (n_i, 8)
        EMG of each recording.
    labels : sequence of ndarray, shape (n_i,), int
        Gesture index per sample (GESTURES order), -1 where no gesture is labelled.
    make_model : callable
        Returns an untrained :class:`GestureHMM` (e.g. ``GestureHMM`` or ``GestureHMM.paper``).
    folds : {"auto", "file", "repetition"}
    baseline : bool
        Also score the LDA baseline.

    Returns
    -------
    dict
        ``{"gestures", "scheme", "folds": [{"fold", "n_frames", "accuracy",
        "balanced_accuracy", "lda_accuracy", "per_window_accuracy", ...}], "mean": {...},
        "confusion": 5x5 counts (rows: true gesture)}``.

    Raises
    ------
    InputError
        A fold whose training part has fewer than 3 clean frames of some gesture (named).
    """
    if len(emgs) != len(labels) or not emgs:
        raise InputError("need one label array per recording")
    fold_samples, scheme = sample_folds(labels, folds)
    n_folds = int(max(f.max() for f in fold_samples)) + 1
    if n_folds < 2:
        raise InputError("cannot form 2 folds: every gesture needs a repetition to hold out")
    probe = make_model()
    data = _prepare(emgs, labels, probe.training_settings, probe.guard_s, fold_samples)
    lda_data = _prepare(emgs, labels, LDA_SETTINGS, probe.guard_s, fold_samples) \
        if baseline else None
    confusion = np.zeros((N_STATES, N_STATES), dtype=int)
    rows = []
    for f in range(n_folds):
        parts = _training_parts(data, f)
        counts = np.bincount(np.concatenate([c for _, c, _ in parts])[
            np.concatenate([c for _, c, _ in parts]) >= 0], minlength=N_STATES)
        if counts.min() < 3:
            k = int(np.argmin(counts))
            raise InputError(f"fold {f + 1}: gesture {GESTURES[k]!r} has {counts[k]} clean "
                             "frames to train on, need at least 3 (more repetitions, or longer "
                             "ones, are needed)")
        model = make_model()
        X = np.vstack([x for x, _, _ in parts])
        model.fit_frames(X, np.concatenate([c for _, c, _ in parts]),
                         np.concatenate([t for _, _, t in parts]),
                         lengths=[len(x) for x, _, _ in parts])
        columns = feature_columns(model.settings.features, probe.training_settings.features)
        decoded, windowed, truth, events, near = _decode_heldout(model, data, f, columns)
        known = truth >= 0
        if not known.any():
            continue
        minutes = decoded.size * model.settings.shift_s / 60.0
        row = {"fold": f + 1, "n_frames": int(known.sum()),
               "accuracy": float(np.mean(decoded[known] == truth[known])),
               "balanced_accuracy": balanced_accuracy(decoded[known], truth[known]),
               "per_window_accuracy": float(np.mean(windowed[known] == truth[known])),
               "lda_accuracy": None,
               "minutes": minutes,
               "spurious_onsets_per_min": events[0] / minutes,
               "per_window_spurious_onsets_per_min": events[1] / minutes,
               "lda_spurious_onsets_per_min": None,
               "missed_gestures": events[2],
               "near_change_frames": int((near & known).sum()),
               "near_change_accuracy": _masked_accuracy(decoded, truth, near & known),
               "away_accuracy": _masked_accuracy(decoded, truth, ~near & known),
               "per_window_near_change_accuracy": _masked_accuracy(windowed, truth,
                                                                   near & known),
               "lda_near_change_accuracy": None, "lda_away_accuracy": None,
               "chosen": model.training_.get("selection", {}).get("chosen")}
        confusion += confusion_matrix(decoded[known], truth[known])
        if baseline:
            lda_acc, lda_spurious, lda_frames, lda_near = _lda_fold(lda_data, f)
            row["lda_accuracy"] = lda_acc
            row["lda_near_change_accuracy"], row["lda_away_accuracy"] = lda_near
            if lda_frames:
                row["lda_spurious_onsets_per_min"] = lda_spurious / (
                    lda_frames * LDA_SETTINGS.shift_s / 60.0)
        rows.append(row)
    if not rows:
        raise InputError("no held-out frame carries a gesture label")
    keys = ("accuracy", "balanced_accuracy", "lda_accuracy", "per_window_accuracy",
            "spurious_onsets_per_min", "per_window_spurious_onsets_per_min",
            "lda_spurious_onsets_per_min")
    mean = {}
    for k in keys:
        values = [r[k] for r in rows if r[k] is not None]
        mean[k] = float(np.mean(values)) if values else None
    return {"gestures": list(GESTURES), "scheme": scheme, "folds": rows, "mean": mean,
            "confusion": confusion.tolist()}


def _training_parts(data, fold):
    """Contiguous stretches of frames whose windows touch no sample of ``fold``."""
    parts = []
    for X, clean, truth, _, touched in data:
        ok = np.array([fold not in t for t in touched])
        for a, b in sel.segments(ok, np.zeros(ok.size, dtype=int)):
            parts.append((X[a:b], clean[a:b], truth[a:b]))
    return parts


def _decode_heldout(model, data, fold, columns):
    """Decoded, per-window and true states of the held-out frames (the model reads ``columns``
    of the prepared frames), event counts ``(decoded spurious onsets, per-window spurious
    onsets, decoded missed gestures)`` and which frames are near a change of the truth."""
    decoded, windowed, truth, near = [], [], [], []
    radius = int(round(NEAR_CHANGE_S / model.settings.shift_s))
    spurious = spurious_window = missed = 0
    for X, _, tr, centre, _ in data:
        near_all = near_change(tr, radius)  # the whole recording: a stretch's ends count too
        for a, b in sel.segments(centre == fold, np.zeros(centre.size, dtype=int)):
            frames = X[a:b][:, columns]
            log_b = model.log_emission(frames)
            decoded.append(model.filter(frames).argmax(axis=1))
            windowed.append(log_b.argmax(axis=1))
            truth.append(tr[a:b])
            near.append(near_all[a:b])
            s_dec, m_dec = sel.event_errors(decoded[-1], truth[-1])
            spurious += s_dec
            missed += m_dec
            spurious_window += sel.event_errors(windowed[-1], truth[-1])[0]
    if not decoded:
        return (np.zeros(0, int), np.zeros(0, int), np.zeros(0, int), (0, 0, 0),
                np.zeros(0, bool))
    return (np.concatenate(decoded), np.concatenate(windowed), np.concatenate(truth),
            (spurious, spurious_window, missed), np.concatenate(near))


def _masked_accuracy(decoded, truth, mask) -> float | None:
    return float(np.mean(decoded[mask] == truth[mask])) if mask.any() else None


def _lda_fold(lda_data, fold) -> tuple[float | None, int, int, tuple]:
    """LDA baseline on one fold: (accuracy, spurious onsets, held-out frames, (accuracy near a
    change of the truth, away from changes))."""
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

    parts = _training_parts(lda_data, fold)
    X = np.vstack([x for x, _, _ in parts])
    y = np.concatenate([c for _, c, _ in parts])
    if np.unique(y[y >= 0]).size < N_STATES:
        return None, 0, 0, (None, None)
    lda = LinearDiscriminantAnalysis().fit(X[y >= 0], y[y >= 0])
    radius = int(round(NEAR_CHANGE_S / LDA_SETTINGS.shift_s))
    correct = total = spurious = frames = 0
    predicted_all, truth_all, near_all = [], [], []
    for X, _, tr, centre, _ in lda_data:
        near = near_change(tr, radius)
        for a, b in sel.segments(centre == fold, np.zeros(centre.size, dtype=int)):
            predicted = lda.predict(X[a:b])
            known = tr[a:b] >= 0
            correct += int((predicted[known] == tr[a:b][known]).sum())
            total += int(known.sum())
            spurious += sel.event_errors(predicted, tr[a:b])[0]
            frames += b - a
            predicted_all.append(predicted)
            truth_all.append(tr[a:b])
            near_all.append(near[a:b])
    if not predicted_all:
        return None, 0, 0, (None, None)
    p, t, n = map(np.concatenate, (predicted_all, truth_all, near_all))
    known = t >= 0
    return ((correct / total if total else None), spurious, frames,
            (_masked_accuracy(p, t, n & known), _masked_accuracy(p, t, ~n & known)))
