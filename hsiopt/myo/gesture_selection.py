"""Held-out model selection for the gesture HMM: folds, shrunk Gaussians, the emission density.

Every training choice of :class:`hsiopt.myo.gestures.GestureHMM` (covariance type and shrinkage,
stickiness of the transitions, emission tempering, the rest gate, Baum-Welch or not) is decided here on frames
the candidate was *not* fitted to:

* **Folds** (:func:`heldout_folds`): the runs of each gesture in the frame truth are its
  repetitions (the calibration protocol's 3 s segments, or the label runs of a labelled recording);
  fold ``k`` holds the ``k``-th repetition of every gesture (leave one repetition of the protocol
  out). With fewer than 2 repetitions of some gesture (short calibrations), every run is cut into
  two contiguous halves instead (2 folds). Training frames whose window overlaps a held-out
  window are dropped, so no EMG sample is on both sides.
* **Gaussians** (:func:`fit_gaussians`): per-state means; covariance ``"tied"`` (one pooled
  within-class covariance, as LDA) or ``"diag"`` (:data:`AUTO_COVARIANCE_TYPES`; ``"full"``, one
  per state, only when asked for); full and tied ones
  shrunk by scikit-learn's Ledoit-Wolf or OAS estimator (the shrinkage intensity is estimated from
  the data, toward a scaled identity), plus a variance floor.
* **Features** (``features="auto"``, :data:`FEATURE_CANDIDATES`): the time scale of the
  per-channel log-variance -- the whole window or its last part -- on the same frames; every
  candidate's columns come from one pass (:func:`feature_union`).
* **Rest gate** (:func:`gate_rest`): frames whose every activity feature is below the
  :data:`REST_GATE_QUANTILE` of the training part's rest frames are decoded as rest; on or off.
* **Forward filter** (:func:`batched_forward`): the HMM's filtering recursion
  (:func:`hsiopt.myo.gesture_decoder.forward_filter`, hmmlearn's forward pass) for many
  ``(self_transition, emission_weight)`` pairs, with the order-free transition matrix (``p`` on
  the diagonal, ``(1 - p) / 4`` elsewhere). ``p = 0.2`` is the uniform matrix: the filter is then
  exactly the per-window classifier, which is therefore always one of the candidates.

The score of a candidate is its pooled frame accuracy over the held-out folds against the frame
truth (the protocol's gesture at the window centre, transitions included; or the majority label).
Beside it every candidate's held-out *spurious onsets* are counted (:func:`event_errors`: decoded
gesture runs that match no true run of that gesture, the flicker a pointer interface suffers).
The choice (:func:`choose_candidate`) follows the one-standard-error rule of model selection
(Breiman et al. 1984; Hastie, Tibshirani & Friedman, *Elements of Statistical Learning* 7.10):
among the candidates whose held-out accuracy is within one binomial standard error of the best,
the one with the fewest held-out spurious onsets; ties go to the higher accuracy, then to the
simpler candidate (listed first).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hsiopt.errors import InputError
from hsiopt.myo.samples import GESTURES

N_STATES = len(GESTURES)
COVARIANCE_TYPES = ("tied", "full", "diag")
#: The covariance candidates of ``covariance_type="auto"`` (eighth pass, ours): one covariance
#: per state (``"full"``) is left out of the held-out choice. With one repetition of each
#: gesture to fit on, its 36 (8 features) to 136 (16) parameters per state overfit, and the
#: half-repetition folds of a short calibration do not see it (issue 8; docs/gestures.md,
#: "Eighth pass"). It is still available as an explicit ``covariance_type``.
AUTO_COVARIANCE_TYPES = ("tied", "diag")
SHRINKAGE_METHODS = ("ledoit_wolf", "oas")
#: Self-transition candidates; 1/5 is the uniform matrix = the per-window classifier.
SELF_TRANSITIONS = (0.2, 0.5, 0.8, 0.9, 0.95, 0.98)
#: Emission-weight (tempering) candidates; 1 is the textbook HMM.
EMISSION_WEIGHTS = (1.0, 0.5, 0.2, 0.1)
#: Feature-set candidates of ``features="auto"`` (simplest first): per-channel log-variance over
#: the whole window, or over its last 0.4 / 0.3 / 0.2 s (the same frames, times and labels: a
#: shorter scale reacts sooner to a gesture change, and the forward recursion absorbs its noise),
#: or the whole window and its last 0.2 s side by side (multi-scale). A regular grid of ours.
FEATURE_CANDIDATES = ("logvar", "logvar@0.4", "logvar@0.3", "logvar@0.2", "logvar+logvar@0.2")


def feature_candidates(window_s: float) -> tuple[str, ...]:
    """The :data:`FEATURE_CANDIDATES` that fit a ``window_s`` window: those whose sub-windows
    are shorter than the window (a sub-window as long as the window is the whole-window set)."""
    from hsiopt.myo.features import parse_feature_set, split_token

    return tuple(f for f in FEATURE_CANDIDATES
                 if all((split_token(t)[1] or 0.0) < window_s - 1e-9
                        for t in parse_feature_set(f)))


def feature_union(candidates: Sequence[str]) -> str:
    """One feature set holding every feature of ``candidates`` (first-seen order), so that one
    pass over the EMG gives every candidate's columns
    (:func:`hsiopt.myo.features.feature_columns`)."""
    from hsiopt.myo.features import parse_feature_set

    tokens: list[str] = []
    for features in candidates:
        tokens += [t for t in parse_feature_set(features) if t not in tokens]
    return "+".join(tokens)
_LOG_2PI = math.log(2.0 * math.pi)


# ---------------------------------------------------------------------------------- Gaussians
def variance_floor(X: np.ndarray) -> np.ndarray:
    """Per-feature variance floor, shape (d,): 1e-3 of the feature's overall variance + 1e-6."""
    return 1e-3 * np.var(X, axis=0) + 1e-6


def _shrunk_covariance(Z: np.ndarray, method: str | float) -> tuple[np.ndarray, float]:
    """Covariance of centred rows ``Z`` (n, d) with shrinkage; returns (S, intensity)."""
    if isinstance(method, str):
        from sklearn.covariance import ledoit_wolf, oas

        estimator = {"ledoit_wolf": ledoit_wolf, "oas": oas}[method]
        if Z.shape[0] < 2:
            S = np.atleast_2d(np.mean(Z * Z))  # one frame: isotropic
            return np.eye(Z.shape[1]) * float(S[0, 0]), 1.0
        S, intensity = estimator(Z, assume_centered=True)
        return np.asarray(S, dtype=float), float(intensity)
    w = float(method)
    S = Z.T @ Z / max(Z.shape[0], 1)
    mu = np.trace(S) / S.shape[0]
    return (1.0 - w) * S + w * mu * np.eye(S.shape[0]), w


def fit_gaussians(X: np.ndarray, labels: np.ndarray, covariance_type: str,
                  shrinkage: str | float | None = "ledoit_wolf",
                  floor: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Per-state Gaussians from labelled frames.

    Parameters
    ----------
    X : ndarray, shape (k, d)
        Feature frames.
    labels : ndarray, shape (k,), int
        State per frame (GESTURES order), -1 = not used. Every state needs >= 1 frame.
    covariance_type : {"tied", "full", "diag"}
    shrinkage : {"ledoit_wolf", "oas"} or float in [0, 1] or None
        Full/tied covariances: the scikit-learn estimator, or a fixed weight of the scaled
        identity. Ignored for ``"diag"``.
    floor : ndarray, shape (d,), optional
        Added to every variance (default :func:`variance_floor` of ``X``).

    Returns
    -------
    means : ndarray, shape (5, d)
    covars : ndarray, shape (5, d, d) (tied: the same matrix 5 times) or (5, d) for diag
    intensity : float
        The shrinkage intensity used (mean over states for "full"; 0 for "diag").
    """
    X = np.asarray(X, dtype=float)
    labels = np.asarray(labels, dtype=int)
    if floor is None:
        floor = variance_floor(X)
    d = X.shape[1]
    means = np.empty((N_STATES, d))
    for k in range(N_STATES):
        rows = X[labels == k]
        if rows.shape[0] == 0:
            raise InputError(f"no labelled frame of gesture {GESTURES[k]!r}")
        means[k] = rows.mean(axis=0)
    used = labels >= 0
    centred = X[used] - means[labels[used]]
    if covariance_type == "diag":
        covars = np.array([np.mean((X[labels == k] - means[k]) ** 2, axis=0)
                           for k in range(N_STATES)]) + floor
        return means, covars, 0.0
    method = "ledoit_wolf" if shrinkage is None else shrinkage
    if covariance_type == "tied":
        S, intensity = _shrunk_covariance(centred, method)
        S = S + np.diag(floor)
        return means, np.repeat(S[None], N_STATES, axis=0), intensity
    if covariance_type == "full":
        covars = np.empty((N_STATES, d, d))
        intensities = []
        for k in range(N_STATES):
            S, intensity = _shrunk_covariance(X[labels == k] - means[k], method)
            covars[k] = S + np.diag(floor)
            intensities.append(intensity)
        return means, covars, float(np.mean(intensities))
    raise InputError(f"covariance_type must be one of {COVARIANCE_TYPES}, got {covariance_type!r}")


def gaussian_factors(covars: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`log_gaussian` needs of the covariances, computed once per model.

    Parameters
    ----------
    covars : ndarray, shape (5, d) (diagonal) or (5, d, d) (full; tied ones repeated)

    Returns
    -------
    whitening : ndarray, shape (5, d) or (5, d, d)
        ``1 / variance`` (diagonal) or the inverse Cholesky factors ``L^-1`` (``covars = L Lᵀ``).
    log_norm : ndarray, shape (5,)
        ``-(d log 2 pi + log det covars) / 2``.

    Raises ``numpy.linalg.LinAlgError`` if a covariance is not positive definite.
    """
    covars = np.asarray(covars, dtype=float)
    d = covars.shape[1]
    if covars.ndim == 2:
        return 1.0 / covars, -0.5 * (d * _LOG_2PI + np.log(covars).sum(axis=1))
    chol = np.linalg.cholesky(covars)
    log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
    return np.linalg.inv(chol), -0.5 * (d * _LOG_2PI + log_det)


def log_gaussian(X: np.ndarray, means: np.ndarray, covars: np.ndarray | None = None,
                 factors: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Log-density of frames under each state's Gaussian, shape (k, 5).

    The one emission density of :mod:`hsiopt.myo` (the model's
    :meth:`~hsiopt.myo.gestures.GestureHMM.log_emission` calls it with cached ``factors``). It
    equals hmmlearn's ``stats.log_multivariate_normal_density`` to 1e-12 (tested); that function
    re-factorises the covariances at every call, 80x slower per frame with full covariances.

    Parameters
    ----------
    X : ndarray, shape (k, d) or (d,)
    means : ndarray, shape (5, d)
    covars : ndarray, shape (5, d) or (5, d, d), optional
        Diagonal or full covariances (needed unless ``factors`` is given).
    factors : tuple, optional
        :func:`gaussian_factors` of ``covars``.

    Raises ``numpy.linalg.LinAlgError`` if a covariance is not positive definite. A frame so far
    out that its density underflows gets ``-inf``, never NaN.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    whitening, log_norm = gaussian_factors(covars) if factors is None else factors
    diff = X[:, None, :] - means[None, :, :]
    with np.errstate(over="ignore", invalid="ignore"):
        if whitening.ndim == 2:
            quad = np.einsum("ksd,sd->ks", diff * diff, whitening)
        else:
            z = np.einsum("sij,ksj->ksi", whitening, diff)
            quad = np.einsum("ksi,ksi->ks", z, z)
        out = log_norm[None, :] - 0.5 * quad
    out[np.isnan(out)] = -np.inf
    return out


# ---------------------------------------------------------------------------------- rest gate
#: Features every column of which grows with muscle activity (amplitude or variance of a channel
#: over the window or a sub-window): the only ones the rest gate reads.
ACTIVITY_FEATURES = ("std", "var", "mav", "rms", "wl", "logvar")
#: The rest gate's quantile (ours, sixth pass of issue 8): a frame is *quiet* when every feature
#: is below this quantile of the calibration's rest frames.
REST_GATE_QUANTILE = 0.9


def gate_applies(features: str) -> bool:
    """Whether the rest gate can read feature set ``features`` (only activity features)."""
    from hsiopt.myo.features import parse_feature_set, split_token

    return all(split_token(t)[0] in ACTIVITY_FEATURES for t in parse_feature_set(features))


def rest_ceiling(X: np.ndarray, labels: np.ndarray, quantile: float) -> np.ndarray | None:
    """Per-feature ``quantile`` of the rest-labelled frames, shape (d,) (None with fewer than
    3 of them).

    Parameters
    ----------
    X : ndarray, shape (k, d)
        Feature frames (activity features, :func:`gate_applies`).
    labels : ndarray, shape (k,), int
        Gesture index per frame, -1 where unknown.
    quantile : float in (0, 1)
    """
    rest = np.asarray(X)[np.asarray(labels) == REST]
    if rest.shape[0] < 3:
        return None
    return np.quantile(rest, quantile, axis=0)


def gate_rest(log_b: np.ndarray, X: np.ndarray, ceiling: np.ndarray | None) -> np.ndarray:
    """The rest gate: a frame no more active than the calibration's rest on any feature is rest.

    Where every feature of a frame is below ``ceiling`` (:func:`rest_ceiling`), the gestures'
    log-densities become ``-inf`` and rest keeps its own, so the forward recursion and the
    per-window classifier both decode rest there. A Gaussian classifier extrapolates linearly (or
    quadratically) far from its training frames, and a recording quieter than its calibration's
    rest can land on a gesture's side of a boundary; the gate is the "no motion" threshold of
    myoelectric pattern recognition applied to every channel at once.

    Parameters
    ----------
    log_b : ndarray, shape (k, 5) or (5,)
        Log emission densities.
    X : ndarray, shape (k, d) or (d,)
        The frames they belong to.
    ceiling : ndarray, shape (d,), or None
        None: ``log_b`` unchanged.

    Returns
    -------
    ndarray, the shape of ``log_b`` (a new array where a frame is gated).
    """
    if ceiling is None:
        return log_b
    quiet = np.all(np.atleast_2d(X) < ceiling, axis=1)
    if not quiet.any():
        return log_b
    out = np.atleast_2d(np.array(log_b, dtype=float))
    gestures = np.arange(N_STATES) != REST
    out[np.ix_(quiet, gestures)] = -np.inf
    return out if np.ndim(log_b) == 2 else out[0]


# ------------------------------------------------------------------------------ forward filter
def batched_forward(log_b: np.ndarray, self_transition: Sequence[float],
                    emission_weight: Sequence[float]) -> np.ndarray:
    """Filtering posteriors of one contiguous frame sequence for many parameter pairs.

    Parameters
    ----------
    log_b : ndarray, shape (k, 5)
        Log emission densities.
    self_transition, emission_weight : sequences of length C
        Pairs ``(p, w)``: transition matrix ``p`` on the diagonal and ``(1-p)/4`` elsewhere,
        uniform start, emissions raised to the power ``w``.

    Returns
    -------
    posterior : ndarray, shape (C, k, 5)
        ``p(s_t | x_1..x_t)`` for every pair: :func:`hsiopt.myo.gesture_decoder.forward_filter`
        (hmmlearn's forward pass) once per pair.
    """
    from hsiopt.myo.gesture_decoder import forward_filter

    log_b = np.asarray(log_b, dtype=float)
    start = np.full(N_STATES, 1.0 / N_STATES)
    out = np.empty((len(self_transition), log_b.shape[0], N_STATES))
    for c, (p, w) in enumerate(zip(self_transition, emission_weight)):
        q = (1.0 - float(p)) / (N_STATES - 1)
        transmat = np.full((N_STATES, N_STATES), q) + np.eye(N_STATES) * (float(p) - q)
        out[c] = np.exp(forward_filter(float(w) * log_b, transmat, start)[0])
    return out


def temporal_grid(self_transition, emission_weight) -> list[tuple[float, float]]:
    """The (p, w) candidates: every pair, with the per-window limit p = 1/5 once (its w is
    irrelevant) and first, so that a tie goes to the simpler per-window classifier."""
    ps = SELF_TRANSITIONS if self_transition == "auto" else (float(self_transition),)
    ws = EMISSION_WEIGHTS if emission_weight == "auto" else (float(emission_weight),)
    grid = []
    for p in ps:
        for w in ws:
            if abs(p - 1.0 / N_STATES) < 1e-12:
                if any(abs(g[0] - p) < 1e-12 for g in grid):
                    continue
                w = ws[0]
            grid.append((float(p), float(w)))
    grid.sort(key=lambda g: abs(g[0] - 1.0 / N_STATES) > 1e-12)
    return grid


# ------------------------------------------------------------------------------------ events
REST = GESTURES.index("rest")


def runs(states: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal runs ``(start, end, state)`` of equal consecutive values."""
    states = np.asarray(states, dtype=int)
    if states.size == 0:
        return []
    change = np.flatnonzero(np.diff(states) != 0) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [states.size]])
    return [(int(a), int(b), int(states[a])) for a, b in zip(starts, ends)]


def event_errors(decoded: np.ndarray, truth: np.ndarray) -> tuple[int, int]:
    """Event-level errors of one contiguous decoded stretch: ``(spurious_onsets, missed)``.

    A *gesture run* is a maximal run of one non-rest gesture. Each true run is *detected* by the
    first decoded run of the same gesture that overlaps it. ``spurious_onsets`` = decoded gesture
    runs that detect no true run: every decoded onset that is not the first detection of a real
    gesture (an insertion during rest or another gesture, or a gesture broken into pieces).
    ``missed`` = true gesture runs not detected. Frames with truth -1 (unlabelled) take the
    label before them (rest at the start), so they neither split a true run nor form one.

    Parameters
    ----------
    decoded, truth : ndarray, shape (k,), int
        Decoded and true gesture index per frame (GESTURES order).
    """
    decoded = np.asarray(decoded, dtype=int)
    truth = np.asarray(truth, dtype=int)
    if decoded.shape != truth.shape:
        raise InputError("decoded and truth must have one entry per frame")
    if (truth < 0).any():
        idx = np.where(truth >= 0, np.arange(truth.size), -1)
        np.maximum.accumulate(idx, out=idx)
        truth = np.where(idx >= 0, truth[np.maximum(idx, 0)], REST)
    dec = [r for r in runs(decoded) if r[2] != REST]
    true = [r for r in runs(truth) if r[2] != REST]
    detecting = set()
    missed = 0
    for t0, t1, g in true:
        hit = next((i for i, (d0, d1, h) in enumerate(dec) if h == g and d0 < t1 and t0 < d1),
                   None)
        if hit is None:
            missed += 1
        else:
            detecting.add(hit)
    return len(dec) - len(detecting), missed


def choose_candidate(accuracy: Sequence[float], spurious: Sequence[int], n_frames: int,
                     log_score: Sequence[float] | None = None) -> int:
    """Index of the chosen candidate by the one-standard-error rule (module docstring).

    Parameters
    ----------
    accuracy : sequence of float
        Held-out accuracy per candidate, in preference order (simplest first).
    spurious : sequence of int
        Held-out spurious onsets per candidate.
    n_frames : int
        Held-out frames the accuracies are over (for the binomial standard error).
    log_score : sequence of float, optional
        Held-out mean log posterior probability of the true gesture per candidate (a proper
        scoring rule): breaks ties of spurious onsets and accuracy before the candidate order.
    """
    acc = np.asarray(accuracy, dtype=float)
    score = np.zeros(acc.size) if log_score is None else np.asarray(log_score, dtype=float)
    best = float(acc.max())
    se = math.sqrt(max(best * (1.0 - best), 0.0) / max(int(n_frames), 1))
    eligible = np.flatnonzero(acc >= best - se - 1e-12)
    return int(min(eligible, key=lambda i: (spurious[i], -acc[i], -score[i], i)))


# ------------------------------------------------------------------------------------- folds
def sequence_ids(n: int, lengths: Sequence[int] | None) -> np.ndarray:
    """Sequence index of each of ``n`` concatenated frames (``lengths`` as in hmmlearn)."""
    if lengths is None:
        return np.zeros(n, dtype=int)
    lengths = np.asarray(lengths, dtype=int)
    if lengths.sum() != n or np.any(lengths <= 0):
        raise InputError(f"lengths must be positive and sum to the {n} frames")
    return np.repeat(np.arange(lengths.size), lengths)


def segments(mask: np.ndarray, seq: np.ndarray) -> list[tuple[int, int]]:
    """Contiguous stretches ``[a, b)`` of True in ``mask`` that do not cross a sequence break."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero((np.diff(idx) != 1) | (np.diff(seq[idx]) != 0)) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [idx.size]])
    return [(int(idx[a]), int(idx[b - 1]) + 1) for a, b in zip(starts, ends)]


def heldout_folds(truth: np.ndarray, seq: np.ndarray | None = None,
                  max_folds: int = 6) -> tuple[np.ndarray, str]:
    """Fold index per frame (-1: in no fold) and a description of the scheme.

    The runs of each gesture in ``truth`` (frames with truth -1 break runs and are in no fold)
    are its repetitions: fold ``j`` holds run ``j`` (mod the number of folds) of every gesture;
    the number of folds is the smallest repetition count over gestures, at most ``max_folds``.
    When some gesture has a single run, there are 2 folds: the other gestures' runs alternate and
    each single run is cut into two contiguous halves.
    """
    truth = np.asarray(truth, dtype=int)
    seq = np.zeros(truth.size, dtype=int) if seq is None else seq
    runs: list[tuple[int, int, int]] = []  # (gesture, start, end)
    for g in range(N_STATES):
        for a, b in segments(truth == g, seq):
            runs.append((g, a, b))
    counts = np.bincount([r[0] for r in runs], minlength=N_STATES)
    folds = np.full(truth.size, -1, dtype=int)
    if counts.min() == 0:
        return folds, "no folds: some gesture never occurs"
    n_folds = int(min(counts.min(), max_folds)) if counts.min() >= 2 else 2
    seen = np.zeros(N_STATES, dtype=int)
    for g, a, b in sorted(runs, key=lambda r: r[1]):
        if counts[g] >= 2:
            folds[a:b] = seen[g] % n_folds
            seen[g] += 1
        else:  # a single repetition: its two contiguous halves
            mid = (a + b) // 2
            folds[a:mid] = 0
            folds[mid:b] = 1
    if counts.min() >= 2:
        return folds, f"leave one repetition out ({n_folds} folds: repetition k of every gesture)"
    single = ", ".join(GESTURES[g] for g in range(N_STATES) if counts[g] == 1)
    return folds, (f"2 folds: alternate repetitions; a gesture with a single repetition "
                   f"({single}) is cut into contiguous halves")


def training_mask(folds: np.ndarray, fold: int, seq: np.ndarray, overlap: int) -> np.ndarray:
    """Frames usable to train for held-out ``fold``: not in it and not within ``overlap`` frames
    (windows sharing samples) of one of its frames in the same sequence."""
    held = folds == fold
    near = held.copy()
    for shift in range(1, overlap + 1):
        near[shift:] |= held[:-shift] & (seq[shift:] == seq[:-shift])
        near[:-shift] |= held[shift:] & (seq[:-shift] == seq[shift:])
    return ~near
