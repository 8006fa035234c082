"""Recordings of armband streams: hsiopt's files and other tools', read as one :class:`Recording`.

:func:`read_recording` takes an hsiopt prefix ``P`` (``P_emg.csv``, ``P_imu.csv``,
``P_meta.json``, written by :class:`Recorder`), one of those files, or another tool's EMG CSV (a
public data set, myo-raw, Myo Connect's ``emg-<stamp>.csv`` with its orientation, accelerometer
and gyro files); EMG and IMU files of one tool keep one clock. Gaps (a sample spacing above
``gap_factor / rate``, default 3 sample periods) are reported in :attr:`Recording.emg_gaps` /
:attr:`Recording.imu_gaps`, not treated as errors.

One module per job; every name below stays importable from here:

- :mod:`hsiopt.myo.recording_format`: hsiopt's format (file names, columns, metadata, version);
- :mod:`hsiopt.myo.recorder`: the crash-safe writer :class:`Recorder` and :func:`record_source`;
- :mod:`hsiopt.myo.emg_csv`: :func:`read_emg_csv` (hsiopt's and other tools' EMG layouts) and
  :func:`read_labels`;
- :mod:`hsiopt.myo.imu_csv`: :func:`read_imu_csv` and Myo Connect's IMU files;
- :mod:`hsiopt.myo.csv_table`: the text-table pieces they share (fields with the csv module,
  numbers, time columns and units);
- this module: :class:`Recording` and :func:`read_recording`, which combine them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hsiopt.errors import FileFormatError
from hsiopt.myo.emg_csv import read_emg_csv, read_emg_file, read_labels
from hsiopt.myo.imu_csv import read_imu_csv, read_imu_file, read_myo_connect_imu
from hsiopt.myo.recorder import Recorder, record_source
from hsiopt.myo.recording_format import (
    EMG_COLUMNS,
    FORMAT_NAME,
    FORMAT_VERSION,
    IMU_COLUMNS,
    load_metadata,
    recording_paths,
    recording_prefix,
)
from hsiopt.myo.samples import EMG_RATE_HZ, IMU_RATE_HZ, EmgBlock, Gap, ImuBlock, detect_gaps

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "EMG_COLUMNS",
    "IMU_COLUMNS",
    "Gap",
    "Recording",
    "Recorder",
    "recording_paths",
    "detect_gaps",
    "read_emg_csv",
    "read_imu_csv",
    "read_labels",
    "read_recording",
    "record_source",
]


@dataclass(frozen=True)
class Recording:
    """A recording read back from disk.

    Attributes
    ----------
    emg : EmgBlock
        All EMG samples (times in s from the start of the recording).
    imu : ImuBlock
        All IMU samples (empty for EMG-only files).
    metadata : dict
        Contents of the ``_meta.json`` side file (empty for plain CSVs).
    emg_gaps, imu_gaps : list of Gap
        Holes in the sample times.
    paths : dict
        The files read.
    emg_rate, imu_rate : float
        Nominal rates, Hz.
    layout : str
        How the EMG file was read (columns, time unit, header), for reports.
    """

    emg: EmgBlock
    imu: ImuBlock
    metadata: dict = field(default_factory=dict)
    emg_gaps: list = field(default_factory=list)
    imu_gaps: list = field(default_factory=list)
    paths: dict = field(default_factory=dict)
    emg_rate: float = EMG_RATE_HZ
    imu_rate: float = IMU_RATE_HZ
    layout: str = ""

    @property
    def duration(self) -> float:
        """Time from the first to the last sample of either stream, s."""
        times = [b.t for b in (self.emg, self.imu) if len(b)]
        if not times:
            return 0.0
        return float(max(t[-1] for t in times) - min(t[0] for t in times))

    def summary(self) -> dict[str, Any]:
        """Counts, rates, durations and gaps (JSON-ready).

        ``*_rate_measured_hz`` is the sample rate within continuous stretches (gaps left out),
        ``*_rate_effective_hz`` the average over the whole span including gaps; ``*_gap_list``
        holds ``{start, end, duration, missing_samples}`` per gap; ``counters`` are the source's
        (BLE: packets, malformed dropped, disconnects, reconnects, ...).
        """

        def measured(block, gap_list, effective=False):
            """Samples per second within continuous stretches (gaps left out), or overall."""
            n = len(block)
            if n < 2 or block.t[-1] <= block.t[0]:
                return None
            span = float(block.t[-1] - block.t[0])
            if effective:
                return (n - 1) / span
            intervals = n - 1 - len(gap_list)
            span -= sum(g.duration for g in gap_list)
            return intervals / span if intervals > 0 and span > 0 else None

        def gaps(items):
            return [
                {"start": g.start, "end": g.end, "duration": g.duration,
                 "missing_samples": g.missing_samples}
                for g in items
            ]

        meta = self.metadata
        return {
            "files": {k: str(v) for k, v in self.paths.items()},
            "format_version": meta.get("format_version"),
            "layout": self.layout,
            "source": meta.get("source"),
            "device_address": meta.get("device_address"),
            "firmware": (meta.get("firmware") or {}).get("version")
            if isinstance(meta.get("firmware"), dict) else meta.get("firmware"),
            "closed": meta.get("closed"),
            "duration_s": self.duration,
            "emg_samples": len(self.emg),
            "imu_samples": len(self.imu),
            "emg_rate_nominal_hz": self.emg_rate,
            "imu_rate_nominal_hz": self.imu_rate if len(self.imu) else None,
            "emg_rate_measured_hz": measured(self.emg, self.emg_gaps),
            "imu_rate_measured_hz": measured(self.imu, self.imu_gaps),
            "emg_rate_effective_hz": measured(self.emg, self.emg_gaps, effective=True),
            "imu_rate_effective_hz": measured(self.imu, self.imu_gaps, effective=True),
            "emg_gaps": len(self.emg_gaps),
            "imu_gaps": len(self.imu_gaps),
            "emg_missing_samples_estimate": int(sum(g.missing_samples for g in self.emg_gaps)),
            "emg_gap_list": gaps(self.emg_gaps),
            "imu_gap_list": gaps(self.imu_gaps),
            "counters": meta.get("counters", {}),
        }


def read_recording(
    prefix_or_path: str | os.PathLike, rate: float | None = None, *, gap_factor: float = 3.0
) -> Recording:
    """Read a recording: an hsiopt prefix (or one of its files) or a plain EMG CSV.

    Parameters
    ----------
    prefix_or_path : path-like
        ``P`` (reads ``P_emg.csv``, and ``P_imu.csv`` / ``P_meta.json`` if present), any of
        those three files, or a plain EMG CSV.
    rate : float, optional
        EMG rate, Hz (default: the metadata's, else 200).
    gap_factor : float
        Gap threshold in sample periods.
    """
    text = str(prefix_or_path)
    prefix = recording_prefix(text)
    if prefix is None:
        if recording_paths(text)["emg"].exists():
            prefix = text
        elif Path(text).is_file():
            emg_rate = float(rate) if rate is not None else EMG_RATE_HZ
            emg, gaps, layout, origin = read_emg_file(text, emg_rate, gap_factor)
            found = {"emg": Path(text)}
            imu, imu_gaps = _empty_imu(), []
            connect = read_myo_connect_imu(text, IMU_RATE_HZ, gap_factor)
            if connect is not None:
                imu, imu_gaps, imu_layout, imu_origin = connect
                emg, imu, emg_gaps_shift = _align(emg, imu, origin, imu_origin)
                gaps = detect_gaps(emg.t, emg_rate, gap_factor) if emg_gaps_shift else gaps
                imu_gaps = detect_gaps(imu.t, IMU_RATE_HZ, gap_factor)
                found["imu"] = Path(text).with_name("orientation" + Path(text).name[3:])
                layout += f"; IMU (Myo Connect files): {imu_layout}"
            return Recording(
                emg=emg,
                imu=imu,
                metadata={},
                emg_gaps=gaps,
                imu_gaps=imu_gaps,
                paths=found,
                emg_rate=emg_rate,
                layout=layout,
            )
        else:
            raise FileFormatError(
                f"no recording at {text!r}: expected {text}_emg.csv or an EMG CSV file"
            )
    paths = recording_paths(prefix)
    meta = load_metadata(paths["meta"]) if paths["meta"].exists() else {}
    rates = meta.get("rates_hz") if isinstance(meta.get("rates_hz"), dict) else {}
    emg_rate = float(rate) if rate is not None else float(rates.get("emg", EMG_RATE_HZ))
    imu_rate = float(rates.get("imu", IMU_RATE_HZ))
    if not paths["emg"].exists():
        raise FileFormatError(f"recording {prefix!r} has no EMG file {str(paths['emg'])!r}")
    emg, emg_gaps, layout, origin = read_emg_file(paths["emg"], emg_rate, gap_factor)
    found = {"emg": paths["emg"]}
    if paths["imu"].exists():
        imu, imu_gaps, imu_layout, imu_origin = read_imu_file(paths["imu"], imu_rate, gap_factor)
        found["imu"] = paths["imu"]
        if imu_origin is not None or origin is not None:  # another tool's pair of files
            emg, imu, _ = _align(emg, imu, origin, imu_origin)
            emg_gaps = detect_gaps(emg.t, emg_rate, gap_factor)
            imu_gaps = detect_gaps(imu.t, imu_rate, gap_factor)
            layout += f"; IMU: {imu_layout}"
    else:
        imu, imu_gaps = _empty_imu(), []
    if meta:
        found["meta"] = paths["meta"]
    return Recording(
        emg=emg, imu=imu, metadata=meta, emg_gaps=emg_gaps, imu_gaps=imu_gaps, paths=found,
        emg_rate=emg_rate, imu_rate=imu_rate, layout=layout,
    )


def _align(emg: EmgBlock, imu: ImuBlock, emg_origin, imu_origin):
    """Put EMG and IMU read from another tool's files on one time axis (t = 0 at the earlier
    first sample) when both have time stamps on the same clock; else both start at 0.
    Returns (emg, imu, shifted)."""
    if emg_origin is None or imu_origin is None or not len(emg) or not len(imu):
        return emg, imu, False
    (emg_raw, emg_scale), (imu_raw, imu_scale) = emg_origin, imu_origin
    if emg_scale == imu_scale:  # difference of the raw stamps: exact for integer stamps
        lead = (imu_raw - emg_raw) * emg_scale  # > 0: the IMU starts later
    else:
        lead = imu_raw * imu_scale - emg_raw * emg_scale
    if lead >= 0:
        imu = ImuBlock(t=imu.t + lead, quaternion=imu.quaternion, accel=imu.accel, gyro=imu.gyro)
    else:
        emg = EmgBlock(t=emg.t - lead, emg=emg.emg)
    return emg, imu, lead < 0


def _empty_imu() -> ImuBlock:
    return ImuBlock(t=np.zeros(0), quaternion=np.zeros((0, 4)), accel=np.zeros((0, 3)),
                    gyro=np.zeros((0, 3)))
