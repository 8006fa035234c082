"""EMG features over sliding windows, offline (vectorised) and online (one frame at a time).

A *feature set* is a name such as ``"mean_std"`` (the paper's: mean and standard deviation of each
channel, 16 numbers) or a ``+``-joined list of per-channel features, e.g. ``"mav+wl"``. Each
per-channel feature contributes 8 numbers (one per channel), in the order given.

Per-channel features of a window ``x[0..W-1]`` (raw int8 units):

=========  ===============================================================
``mean``   ``sum(x) / W``
``std``    population standard deviation ``sqrt(sum(x^2)/W - mean^2)``
``var``    population variance
``mav``    mean absolute value ``sum(|x|) / W``
``rms``    root mean square ``sqrt(sum(x^2) / W)``
``wl``     waveform length per sample ``sum(|x[i+1] - x[i]|) / (W - 1)``
``logvar`` ``log(var + 1/12)`` (1/12 = variance of integer rounding, so silent channels stay finite)
``zc``     zero crossings per sample ``#{i: x[i] x[i+1] < 0} / (W - 1)`` (Hudgins' ZC, threshold 0)
``ssc``    slope sign changes per sample ``#{i: (x[i]-x[i-1]) (x[i]-x[i+1]) > 0} / (W - 2)``
           (Hudgins' SSC, threshold 0)
=========  ===============================================================

One feature is not per channel: ``logcov`` is the channel covariance matrix of the window in
the log-Euclidean tangent space, ``logm(C + I/12)`` (``C`` the 8 x 8 population covariance, ``I/12``
the rounding variance as for ``logvar``), as its 36 upper-triangle entries with the off-diagonal
ones scaled by sqrt(2) (so Euclidean distances of feature vectors are Frobenius distances of the
matrix logarithms; the Riemannian covariance features of the sEMG/BCI literature, computed at the
identity instead of a data-dependent reference point, so a frame does not depend on the model).
Its diagonal carries what ``logvar`` carries, the rest the correlation between electrodes.

Windows: ``window_s`` long (default 1 s), a new one every ``shift_s`` (default 0.2 s, i.e. 5
frames per second). Frame ``k`` covers samples ``k*S .. k*S+W-1`` (``W`` and ``S`` in samples) and is
stamped ``t = (k*S + W) / rate`` seconds after the first sample, the end of the window. Both the
offline function and :class:`FeatureStream` compute every frame from exact window sums (integer
EMG summed in float64 is exact), so they agree to the last bit.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from hsiopt.errors import InputError
from hsiopt.myo.samples import EMG_CHANNELS, EMG_RATE_HZ, EmgBlock

__all__ = [
    "BASE_FEATURES",
    "FEATURE_SETS",
    "MATRIX_FEATURES",
    "FeatureSettings",
    "FeatureStream",
    "emg_features",
    "feature_columns",
    "feature_names",
    "log_covariance",
    "parse_feature_set",
    "split_token",
]

BASE_FEATURES = ("mean", "std", "var", "mav", "rms", "wl", "logvar", "zc", "ssc", "logcov")
#: Features of the whole window rather than of each channel, and their length.
MATRIX_FEATURES = {"logcov": EMG_CHANNELS * (EMG_CHANNELS + 1) // 2}

#: Named feature sets (aliases); any "+"-joined list of BASE_FEATURES is also accepted.
FEATURE_SETS = {
    "mean_std": ("mean", "std"),
    "mav": ("mav",),
    "rms": ("rms",),
    "wl": ("wl",),
    "logvar": ("logvar",),
    "mav_wl": ("mav", "wl"),
    "logvar_wl": ("logvar", "wl"),
    #: Hudgins' time-domain set (MAV, WL, ZC, SSC), the classic sEMG feature set.
    "td": ("mav", "wl", "zc", "ssc"),
    "logvar_td": ("logvar", "wl", "zc", "ssc"),
}

_QUANTISATION_VAR = 1.0 / 12.0


def parse_feature_set(features: str) -> tuple[str, ...]:
    """Resolve a feature-set name (``"mean_std"``) or ``"a+b+..."`` into feature tokens.

    A token is a base feature (``"logvar"``) or a base feature over the last ``S`` seconds of the
    window (``"logvar@0.2"``, see the module docstring); tokens come back normalised
    (``"logvar@0.20"`` -> ``"logvar@0.2"``).
    """
    if not isinstance(features, str) or not features.strip():
        raise InputError("feature set must be a non-empty name such as 'mean_std' or 'mav+wl'")
    text = features.strip().lower()
    if text in FEATURE_SETS:
        return FEATURE_SETS[text]
    parts = tuple(_normalise_token(p.strip(), features) for p in text.split("+"))
    if len(set(parts)) != len(parts):
        raise InputError(f"feature set {features!r} repeats a feature")
    return parts


def _normalise_token(token: str, features: str) -> str:
    base, sep, seconds = token.partition("@")
    if base not in BASE_FEATURES:
        raise InputError(
            f"unknown feature {base!r}; use one of {', '.join(FEATURE_SETS)} or a '+'-list "
            f"of {', '.join(BASE_FEATURES)} (each optionally @SECONDS: over the window's last "
            "SECONDS)"
        )
    if not sep:
        return base
    try:
        value = float(seconds)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"feature {token!r} in {features!r}: the sub-window after '@' must be a "
                         "number of seconds > 0")
    return f"{base}@{value:g}"


def split_token(token: str) -> tuple[str, float | None]:
    """``"logvar@0.2"`` -> ``("logvar", 0.2)``; ``"logvar"`` -> ``("logvar", None)`` (the whole
    window)."""
    base, _, seconds = token.partition("@")
    return base, (float(seconds) if seconds else None)


def feature_names(features: str, channels: int = EMG_CHANNELS) -> list[str]:
    """Column names of a feature vector, e.g. ``["mean_0", ..., "std_7"]`` (``"logvar@0.2_3"``
    for channel 3 of a sub-window feature)."""
    names = []
    for token in parse_feature_set(features):
        if split_token(token)[0] in MATRIX_FEATURES:
            names += [f"{token}_{i}{j}" for i in range(channels) for j in range(i, channels)]
        else:
            names += [f"{token}_{c}" for c in range(channels)]
    return names


def feature_columns(features: str, within: str) -> np.ndarray:
    """Column indices of feature set ``features`` inside the vectors of feature set ``within``.

    Raises ``InputError`` if ``within`` lacks a feature of ``features``.
    """
    names = feature_names(within)
    index = {name: i for i, name in enumerate(names)}
    wanted = feature_names(features)
    missing = [n for n in wanted if n not in index]
    if missing:
        raise InputError(f"feature set {within!r} has no column {missing[0]!r} of {features!r}")
    return np.array([index[n] for n in wanted], dtype=int)


#: Largest window or shift, in samples (a week at 200 Hz is 1.2e8).
MAX_WINDOW_SAMPLES = 1e9


@dataclass(frozen=True)
class FeatureSettings:
    """Windowing and feature set.

    Attributes
    ----------
    features : str
        Feature-set name or ``+``-list (see module docstring).
    window_s : float
        Window length, s.
    shift_s : float
        Shift between consecutive windows, s.
    rate : float
        EMG sampling rate, Hz.
    """

    features: str = "mean_std"
    window_s: float = 1.0
    shift_s: float = 0.2
    rate: float = EMG_RATE_HZ

    def __post_init__(self):
        parse_feature_set(self.features)
        for name in ("window_s", "shift_s", "rate"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
                raise InputError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("window_s", "shift_s"):
            samples = getattr(self, name) * self.rate
            if not samples <= MAX_WINDOW_SAMPLES:
                raise InputError(f"{name} = {getattr(self, name)!r} s at {self.rate!r} Hz is "
                                 f"{samples:.3g} samples, more than the supported "
                                 f"{MAX_WINDOW_SAMPLES:g}")
        if self.window_samples < 2:
            raise InputError("the window must hold at least 2 samples")
        for token in parse_feature_set(self.features):
            w = self.sub_window_samples(token)
            if not 2 <= w <= self.window_samples:
                raise InputError(f"feature {token!r}: its sub-window holds {w} samples at "
                                 f"{self.rate:g} Hz; it needs 2 .. {self.window_samples} (the "
                                 "window)")

    def sub_window_samples(self, token: str) -> int:
        """Samples a feature token is computed over: the last ``round(S * rate)`` of the window
        for ``"name@S"``, the whole window ``W`` otherwise."""
        seconds = split_token(token)[1]
        return self.window_samples if seconds is None else int(round(seconds * self.rate))

    @property
    def window_samples(self) -> int:
        """Window length W in samples."""
        return int(round(self.window_s * self.rate))

    @property
    def shift_samples(self) -> int:
        """Shift S in samples (at least 1)."""
        return max(1, int(round(self.shift_s * self.rate)))

    @property
    def n_features(self) -> int:
        """Length of one feature vector."""
        return sum(MATRIX_FEATURES.get(split_token(token)[0], EMG_CHANNELS)
                   for token in parse_feature_set(self.features))

    def n_frames(self, n_samples: int) -> int:
        """Number of complete windows in ``n_samples`` samples."""
        W, S = self.window_samples, self.shift_samples
        return 0 if n_samples < W else (n_samples - W) // S + 1

    def to_dict(self) -> dict:
        return {"features": self.features, "window_s": float(self.window_s),
                "shift_s": float(self.shift_s), "rate": float(self.rate)}


_TRIU = np.triu_indices(EMG_CHANNELS)
_TRIU_SCALE = np.where(_TRIU[0] == _TRIU[1], 1.0, np.sqrt(2.0))


def log_covariance(cov: np.ndarray) -> np.ndarray:
    """``logm(C + I/12)`` of window covariances as upper-triangle vectors, shape (k, 36).

    Parameters
    ----------
    cov : ndarray, shape (k, 8, 8)
        Population covariances of the windows (symmetric, positive semi-definite).
    """
    vals, vecs = np.linalg.eigh(cov + np.eye(cov.shape[-1]) * _QUANTISATION_VAR)
    logm = np.einsum("kij,kj,klj->kil", vecs, np.log(np.maximum(vals, _QUANTISATION_VAR)), vecs)
    return logm[:, _TRIU[0], _TRIU[1]] * _TRIU_SCALE


def _finish(parts: tuple[str, ...], settings: FeatureSettings, sums: dict) -> np.ndarray:
    """Feature vectors from window sums: ``sums[(term, w)]`` is the sum of a term over the last
    ``w`` samples of each window, shape (k, 8) (``"xx"``: (k, 8, 8))."""
    out = []
    for token in parts:
        name = split_token(token)[0]
        w = settings.sub_window_samples(token)
        s1, s2 = sums[("x", w)], sums[("x2", w)]
        mean = s1 / w
        var = np.maximum(s2 / w - mean * mean, 0.0)
        if name == "mean":
            out.append(mean)
        elif name == "std":
            out.append(np.sqrt(var))
        elif name == "var":
            out.append(var)
        elif name == "mav":
            out.append(sums[("abs", w)] / w)
        elif name == "rms":
            out.append(np.sqrt(s2 / w))
        elif name == "wl":
            out.append(sums[("dabs", w)] / (w - 1))
        elif name == "zc":
            out.append(sums[("zc", w)] / (w - 1))
        elif name == "ssc":
            out.append(sums[("ssc", w)] / max(w - 2, 1))
        elif name == "logcov":
            cov = sums[("xx", w)] / w - mean[:, :, None] * mean[:, None, :]
            out.append(log_covariance(cov))
        else:  # logvar
            out.append(np.log(var + _QUANTISATION_VAR))
    return np.concatenate(out, axis=1)


def _sample_terms(x: np.ndarray, parts: tuple[str, ...]) -> dict:
    """Per-sample (or per-pair) terms whose window sums :func:`_finish` needs, and the number of
    terms each window holds beyond its first sample (0 for x, 1 for differences, 2 for SSC)."""
    bases = {split_token(token)[0] for token in parts}
    terms = {"x": (x, 0), "x2": (x * x, 0)}
    if "mav" in bases:
        terms["abs"] = (np.abs(x), 0)
    if "wl" in bases:
        terms["dabs"] = (np.abs(np.diff(x, axis=0)), 1)
    if "zc" in bases:
        terms["zc"] = ((x[:-1] * x[1:] < 0).astype(float), 1)
    if "ssc" in bases:
        terms["ssc"] = (((x[1:-1] - x[:-2]) * (x[1:-1] - x[2:]) > 0).astype(float), 2)
    if "logcov" in bases:
        terms["xx"] = ((x[:, :, None] * x[:, None, :]).reshape(x.shape[0], -1), 0)
    return terms


def _sub_windows(parts: tuple[str, ...], settings: FeatureSettings) -> list[int]:
    """The distinct window lengths (samples, counted back from the window's end) the tokens use."""
    return sorted({settings.sub_window_samples(token) for token in parts})


def _window_sums(terms: dict, starts: np.ndarray, W: int, lengths: list[int]) -> dict:
    """Sums of every term over the last ``w`` samples of each window, for each ``w`` in
    ``lengths``: the terms of samples ``start + W - w .. start + W - 1`` (a difference or SSC term
    counts when all its samples are inside)."""
    out = {}
    for key, (values, short) in terms.items():
        c = np.zeros((values.shape[0] + 1, values.shape[1]))
        np.cumsum(values, axis=0, out=c[1:])
        for w in lengths:
            sums = c[starts + W - short] - c[starts + W - w]
            out[(key, w)] = sums.reshape(-1, EMG_CHANNELS, EMG_CHANNELS) if key == "xx" else sums
    return out


def _as_emg(emg, name: str = "emg") -> np.ndarray:
    arr = np.asarray(emg)
    if arr.ndim != 2 or arr.shape[1] != EMG_CHANNELS:
        raise InputError(f"{name} must have shape (n, {EMG_CHANNELS}), got {arr.shape}")
    if arr.dtype.kind not in "iuf":
        raise InputError(f"{name} must be numeric")
    out = arr.astype(np.float64)
    if not np.all(np.isfinite(out)):
        raise InputError(f"{name} contains NaN or infinite values")
    return out


def emg_features(
    emg: np.ndarray,
    settings: FeatureSettings | None = None,
    **kwargs,
) -> tuple[np.ndarray, np.ndarray]:
    """Feature frames of an EMG recording (vectorised with cumulative sums).

    Parameters
    ----------
    emg : ndarray, shape (n, 8)
        EMG samples (int8 as the Myo sends them; floats accepted).
    settings : FeatureSettings, optional
        Windowing and feature set; or pass its fields as keywords (``features="mav"``, ...).
    **kwargs
        The fields of :class:`FeatureSettings`, when ``settings`` is not given.

    Returns
    -------
    t : ndarray, shape (k,)
        Frame times: end of each window, s from the first sample.
    features : ndarray, shape (k, n_features)

    Raises
    ------
    InputError
        Wrong shape, NaN, or fewer samples than one window.
    """
    if settings is None:
        settings = FeatureSettings(**kwargs)
    elif kwargs:
        raise InputError("pass either settings or keyword fields, not both")
    x = _as_emg(emg)
    W, S = settings.window_samples, settings.shift_samples
    k = settings.n_frames(x.shape[0])
    if k == 0:
        raise InputError(
            f"EMG too short: {x.shape[0]} samples, one {settings.window_s:g} s window needs {W}"
        )
    parts = parse_feature_set(settings.features)
    starts = np.arange(k) * S

    sums = _window_sums(_sample_terms(x, parts), starts, W, _sub_windows(parts, settings))
    t = (starts + W) / settings.rate
    return t, _finish(parts, settings, sums)


class FeatureStream:
    """Online feature frames from EMG arriving in blocks of any size.

    Keeps the last window of samples; each completed frame costs O(W x 8) (constant), independent
    of how long the stream has run. Frames are identical to :func:`emg_features` on the
    concatenated samples.

    Parameters
    ----------
    settings : FeatureSettings, optional
        Or its fields as keywords.

    Examples
    --------
    >>> stream = FeatureStream(features="mean_std")
    >>> for block in source.blocks():                         # doctest: +SKIP
    ...     for t, x in stream.push(block):
    ...         ...
    """

    def __init__(self, settings: FeatureSettings | None = None, **kwargs):
        if settings is None:
            settings = FeatureSettings(**kwargs)
        elif kwargs:
            raise InputError("pass either settings or keyword fields, not both")
        self.settings = settings
        self._parts = parse_feature_set(settings.features)
        self._lengths = _sub_windows(self._parts, settings)
        self._W = settings.window_samples
        self._S = settings.shift_samples
        capacity = self._W + 4 * self._S + 256
        self._buffer = np.zeros((capacity, EMG_CHANNELS))
        self.reset()

    def reset(self) -> None:
        """Forget all samples (the next frame needs a full window again)."""
        self._fill = 0            # samples in the buffer
        self._offset = 0          # absolute index of buffer[0]
        self._next_start = 0      # absolute index where the next window starts
        self.n_samples = 0        #: samples received so far

    def push(self, block: EmgBlock | np.ndarray) -> list[tuple[float, np.ndarray]]:
        """Add samples; return the frames completed by them as ``(t, features)`` pairs."""
        emg = block.emg if isinstance(block, EmgBlock) else block
        x = _as_emg(emg, "EMG block")
        frames = []
        pos = 0
        while pos < x.shape[0]:
            room = self._buffer.shape[0] - self._fill
            if room == 0:
                self._compact()
                room = self._buffer.shape[0] - self._fill
            take = min(room, x.shape[0] - pos)
            self._buffer[self._fill:self._fill + take] = x[pos:pos + take]
            self._fill += take
            self.n_samples += take
            pos += take
            frames.extend(self._emit())
        return frames

    def extend(self, blocks: Iterable[EmgBlock]) -> Iterator[tuple[float, np.ndarray]]:
        """Push every EMG block of an iterable (other blocks are skipped); yield frames."""
        for block in blocks:
            if isinstance(block, EmgBlock):
                yield from self.push(block)

    def _emit(self) -> list[tuple[float, np.ndarray]]:
        out = []
        W = self._W
        while self._next_start + W <= self._offset + self._fill:
            a = self._next_start - self._offset
            window = self._buffer[a:a + W]
            sums = {}
            for key, (values, _) in _sample_terms(window, self._parts).items():
                for w in self._lengths:  # the last w samples: the last rows of every term
                    total = values[W - w:].sum(axis=0, keepdims=True)
                    sums[(key, w)] = (total.reshape(1, EMG_CHANNELS, EMG_CHANNELS)
                                      if key == "xx" else total)
            t = (self._next_start + W) / self.settings.rate
            out.append((t, _finish(self._parts, self.settings, sums)[0]))
            self._next_start += self._S
        return out

    def _compact(self) -> None:
        keep_from = min(self._next_start, self._offset + self._fill) - self._offset
        keep = self._fill - keep_from
        self._buffer[:keep] = self._buffer[keep_from:self._fill]
        self._offset += keep_from
        self._fill = keep
