"""hsiopt's recording format (version 1): file names, columns, metadata.

Files of a recording with prefix ``P``
--------------------------------------
``P_emg.csv``
    Header ``t,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7``, then one row per sample: time in seconds
    (6 decimals) and the 8 raw int8 values.
``P_imu.csv``
    Header ``t,qw,qx,qy,qz,ax,ay,az,gx,gy,gz``: time (s), unit quaternion (w, x, y, z),
    acceleration (g) and angular velocity (deg/s).
``P_meta.json``
    ``{"format": "hsiopt.myo.recording", "format_version": 1, "start_time_utc", "source",
    "device_address", "firmware", "modes", "rates_hz", "counters", "samples", "duration_s",
    "closed", ...}``; written when the recording opens, rewritten at every flush (atomically) and
    at :meth:`~hsiopt.myo.recorder.Recorder.close` (``"closed": true``).

The readers ignore a last row without a line end in hsiopt's own files (a row cut by a crash).

Written by :class:`hsiopt.myo.recorder.Recorder`, read by :func:`hsiopt.myo.recording.read_recording`
(the EMG and IMU files also by :mod:`hsiopt.myo.emg_csv` and :mod:`hsiopt.myo.imu_csv`).
"""

from __future__ import annotations

import os
from pathlib import Path

from hsiopt.errors import FileFormatError
from hsiopt.myo.samples import EMG_CHANNELS

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "EMG_COLUMNS", "IMU_COLUMNS", "recording_paths",
           "recording_prefix", "load_metadata"]

FORMAT_NAME = "hsiopt.myo.recording"
FORMAT_VERSION = 1
EMG_COLUMNS = ("t",) + tuple(f"emg{k}" for k in range(EMG_CHANNELS))
IMU_COLUMNS = ("t", "qw", "qx", "qy", "qz", "ax", "ay", "az", "gx", "gy", "gz")
#: One CSV row of each stream, as the writer formats it (time: 6 decimals, i.e. 1 us).
EMG_ROW_FORMAT = "%.6f" + ",%d" * EMG_CHANNELS + "\n"
IMU_ROW_FORMAT = "%.6f" + ",%.10g" * 10 + "\n"


def recording_paths(prefix: str | os.PathLike) -> dict[str, Path]:
    """The three file paths of a recording prefix: ``{"emg", "imu", "meta"}``."""
    prefix = str(prefix)
    return {
        "emg": Path(prefix + "_emg.csv"),
        "imu": Path(prefix + "_imu.csv"),
        "meta": Path(prefix + "_meta.json"),
    }


def recording_prefix(path: str | os.PathLike) -> str | None:
    """The prefix ``P`` when ``path`` is one of a recording's files (``P_emg.csv``,
    ``P_imu.csv``, ``P_meta.json``), else None."""
    text = str(path)
    for suffix in ("_emg.csv", "_imu.csv", "_meta.json"):
        if text.endswith(suffix):
            return text[: -len(suffix)]
    return None


def load_metadata(path: Path) -> dict:
    """The ``P_meta.json`` of a recording, checked: hsiopt's format, a version this code reads."""
    from hsiopt.io import load_json

    meta = load_json(path, name="recording metadata")
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise FileFormatError(f"{path}: not an hsiopt recording metadata file")
    version = meta.get("format_version")
    if not isinstance(version, int) or version < 1 or version > FORMAT_VERSION:
        raise FileFormatError(
            f"{path}: unsupported recording format_version {version!r} "
            f"(this hsiopt reads up to {FORMAT_VERSION})"
        )
    return meta
