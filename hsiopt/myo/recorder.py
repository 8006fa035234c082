"""The crash-safe recording writer: armband blocks → hsiopt's recording files.

:class:`Recorder` appends rows to ``P_emg.csv`` and ``P_imu.csv`` (the format is in
:mod:`hsiopt.myo.recording_format`) and flushes both at least every ``flush_interval`` seconds
(1 s by default) from a background timer, also while no data arrive (a lost connection), so a
crash or a killed process loses at most the last second. ``fsync=True`` also forces the data to
the disk. ``P_meta.json`` is written when the recording opens, rewritten atomically at every
flush and at :meth:`Recorder.close` (``"closed": true``). :func:`record_source` copies a source
into a recorder.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from hsiopt.errors import FileFormatError, InputError
from hsiopt.myo.recording_format import (
    EMG_COLUMNS,
    EMG_ROW_FORMAT,
    FORMAT_NAME,
    FORMAT_VERSION,
    IMU_COLUMNS,
    IMU_ROW_FORMAT,
    recording_paths,
)
from hsiopt.myo.samples import EMG_CHANNELS, EMG_RATE_HZ, IMU_RATE_HZ, EmgBlock, ImuBlock

__all__ = ["Recorder", "record_source"]


def _utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


class Recorder:
    """Append EMG and IMU blocks to a recording, flushing at least every ``flush_interval`` s.

    Parameters
    ----------
    out_prefix : path-like
        Files ``<prefix>_emg.csv``, ``<prefix>_imu.csv``, ``<prefix>_meta.json`` are created
        (existing ones are replaced); the parent directory must exist.
    metadata : dict, optional
        Extra metadata (source, device address, firmware, modes, rates, ...), JSON-serialisable.
    flush_interval : float
        Maximum time data stay in memory, s.
    fsync : bool
        Also ``os.fsync`` at every flush (survives a power cut, costs disk writes).
    counters : callable, optional
        Called at every flush and at close; its dict is stored as ``"counters"`` in the metadata
        (e.g. :meth:`hsiopt.myo.ble.MyoBleSource.counters`).

    Examples
    --------
    >>> with Recorder("session1", {"source": "synthetic"}) as rec:   # doctest: +SKIP
    ...     for block in source.blocks():
    ...         rec.write(block)
    """

    def __init__(
        self,
        out_prefix: str | os.PathLike,
        metadata: dict | None = None,
        *,
        flush_interval: float = 1.0,
        fsync: bool = False,
        counters: Callable[[], dict] | None = None,
    ):
        if not (math.isfinite(flush_interval) and flush_interval > 0):
            raise InputError(f"flush_interval must be > 0 seconds, got {flush_interval!r}")
        self.paths = recording_paths(out_prefix)
        parent = self.paths["emg"].parent
        if not parent.is_dir():
            raise FileFormatError(f"cannot create recording {str(out_prefix)!r}: "
                                  f"directory {str(parent)!r} does not exist")
        self.flush_interval = float(flush_interval)
        self.fsync = bool(fsync)
        self._counters = counters
        self.metadata: dict[str, Any] = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "start_time_utc": _utc_now(),
            "source": None,
            "device_address": None,
            "firmware": None,
            "modes": None,
            "rates_hz": {"emg": EMG_RATE_HZ, "imu": IMU_RATE_HZ},
            "columns": {"emg": list(EMG_COLUMNS), "imu": list(IMU_COLUMNS)},
            "units": {"t": "s", "emg": "raw int8", "q": "unit quaternion", "a": "g",
                      "g": "deg/s"},
            "counters": {},
        }
        if metadata:
            self.metadata.update(metadata)
        self.emg_samples = 0
        self.imu_samples = 0
        self._last_t = -math.inf
        self._first_t: float | None = None
        self._lock = threading.Lock()
        self._dirty = False
        self._closed = False
        self._emg = self.paths["emg"].open("w", newline="")
        self._imu = self.paths["imu"].open("w", newline="")
        self._emg.write(",".join(EMG_COLUMNS) + "\n")
        self._imu.write(",".join(IMU_COLUMNS) + "\n")
        with self._lock:
            self._flush_locked()
        self._stop = threading.Event()
        self._timer = threading.Thread(target=self._flush_loop, name="recorder-flush", daemon=True)
        self._timer.start()

    @property
    def duration(self) -> float:
        """Sample time from the first to the last sample written so far, s."""
        return 0.0 if self._first_t is None else max(self._last_t - self._first_t, 0.0)

    def update_metadata(self, **entries: Any) -> None:
        """Add or replace metadata entries (written at the next flush)."""
        with self._lock:
            self.metadata.update(entries)
            self._dirty = True

    def write(self, block: EmgBlock | ImuBlock) -> None:
        """Append one block (EMG or IMU)."""
        if isinstance(block, EmgBlock):
            self.write_emg(block.t, block.emg)
        elif isinstance(block, ImuBlock):
            self.write_imu(block.t, block.quaternion, block.accel, block.gyro)
        else:
            raise InputError(f"cannot record a {type(block).__name__}; expected EmgBlock/ImuBlock")

    def write_emg(self, t: np.ndarray, emg: np.ndarray) -> None:
        """Append EMG samples: times (n,) in s and values (n, 8) in -128..127."""
        t = np.asarray(t, dtype=float).reshape(-1)
        emg = np.asarray(emg)
        if emg.shape != (t.size, EMG_CHANNELS):
            raise InputError(f"EMG block must have shape {t.size}x8, got "
                             f"{'x'.join(map(str, emg.shape))}")
        if not np.all(np.isfinite(t)):
            raise InputError("EMG sample times must be finite")
        flat = [v for pair in zip(t.tolist(), emg.astype(np.int64).tolist()) for v in (pair[0], *pair[1])]
        text = EMG_ROW_FORMAT * t.size % tuple(flat)
        with self._lock:
            self._check_open()
            self._emg.write(text)
            self.emg_samples += t.size
            self._note_times(t)

    def write_imu(self, t, quaternion, accel, gyro) -> None:
        """Append IMU samples: times (n,), quaternion (n, 4), accel (n, 3) g, gyro (n, 3) deg/s."""
        t = np.asarray(t, dtype=float).reshape(-1)
        values = np.hstack([
            np.asarray(quaternion, float).reshape(t.size, 4),
            np.asarray(accel, float).reshape(t.size, 3),
            np.asarray(gyro, float).reshape(t.size, 3),
        ])
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(values))):
            raise InputError("IMU samples must be finite")
        rows = np.column_stack([t, values]) + 0.0  # + 0.0 turns -0.0 into 0.0
        text = IMU_ROW_FORMAT * t.size % tuple(rows.ravel().tolist())
        with self._lock:
            self._check_open()
            self._imu.write(text)
            self.imu_samples += t.size
            self._note_times(t)

    def flush(self) -> None:
        """Flush both CSVs and rewrite the metadata file now."""
        with self._lock:
            if not self._closed:
                self._flush_locked()

    def close(self, **final_metadata: Any) -> dict[str, Any]:
        """Flush, write the final metadata (``closed: true``) and close the files.

        Returns the final metadata. Calling it twice is harmless.
        """
        self._stop.set()
        if self._timer.is_alive() and threading.current_thread() is not self._timer:
            self._timer.join(2.0 * self.flush_interval + 1.0)
        with self._lock:
            if self._closed:
                return dict(self.metadata)
            self.metadata.update(final_metadata)
            self.metadata["closed"] = True
            self.metadata["end_time_utc"] = _utc_now()
            self._flush_locked()
            self._emg.close()
            self._imu.close()
            self._closed = True
            return dict(self.metadata)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # internals

    def _check_open(self) -> None:
        if self._closed:
            raise InputError("recording is closed")
        self._dirty = True

    def _note_times(self, t: np.ndarray) -> None:
        if t.size:
            if self._first_t is None:
                self._first_t = float(t[0])
            self._last_t = max(self._last_t, float(t[-1]))

    def _flush_loop(self) -> None:
        while not self._stop.wait(self.flush_interval / 2.0):
            with self._lock:
                if not self._closed and self._dirty:
                    self._flush_locked()

    def _flush_locked(self) -> None:
        for handle in (self._emg, self._imu):
            handle.flush()
            if self.fsync:
                os.fsync(handle.fileno())
        meta = self.metadata
        meta.setdefault("closed", False)
        meta["samples"] = {"emg": self.emg_samples, "imu": self.imu_samples}
        meta["duration_s"] = self.duration
        if self._counters is not None:
            try:
                meta["counters"] = dict(self._counters())
            except Exception as exc:  # noqa: BLE001 - counters are informative
                meta["counters"] = {"error": f"{type(exc).__name__}: {exc}"}
        from hsiopt.io import dumps_json

        tmp = self.paths["meta"].with_name(self.paths["meta"].name + ".tmp")
        tmp.write_text(dumps_json(meta, indent=2) + "\n")
        if self.fsync:
            with tmp.open("rb") as handle:
                os.fsync(handle.fileno())
        os.replace(tmp, self.paths["meta"])
        self._dirty = False


def record_source(
    source,
    recorder: Recorder,
    seconds: float | None = None,
    on_block: Callable | None = None,
    stop: threading.Event | None = None,
) -> dict[str, Any]:
    """Copy a source's blocks into ``recorder`` until it ends or ``seconds`` of samples are in.

    ``seconds`` counts sample time from the first sample; ``stop``, once set (e.g. by a signal
    handler), ends the copy before the next block, so no write is cut short. Returns
    ``{"emg_samples", "imu_samples", "duration_s"}``. The recorder is not closed.
    """
    first = None
    for block in source.blocks():
        if stop is not None and stop.is_set():
            break
        if len(block) == 0:
            continue
        if first is None:
            first = float(block.t[0])
        if seconds is not None and float(block.t[0]) - first >= seconds:
            break
        recorder.write(block)
        if on_block is not None:
            on_block(block)
    return {
        "emg_samples": recorder.emg_samples,
        "imu_samples": recorder.imu_samples,
        "duration_s": recorder.duration,
    }
