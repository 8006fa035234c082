"""Replay a recording as an armband source, at real speed or as fast as possible.

:class:`ReplaySource` implements :class:`hsiopt.myo.samples.ArmbandSource` on top of
:func:`hsiopt.myo.recording.read_recording`, so it replays hsiopt's own recordings and plain EMG
CSVs alike. EMG comes out in blocks of ``emg_block`` samples (default 2, as the Myo notifies) and
IMU in single samples, merged in time order (a block is emitted when its last sample is due).
At ``speed=s`` the replay sleeps so that sample time advances ``s`` times as fast as the wall clock
(1.0 = real time); ``speed=None`` emits everything without sleeping. Times in the blocks are the
recording's own sample times.
"""

from __future__ import annotations

import heapq
import math
import os
import time
from collections.abc import Callable, Iterator

from hsiopt.errors import InputError
from hsiopt.myo.recording import Recording, read_recording
from hsiopt.myo.samples import EmgBlock, ImuBlock

__all__ = ["ReplaySource"]


class ReplaySource:
    """Blocks from a recording (see the module docstring).

    Parameters
    ----------
    path_or_prefix : path-like or Recording
        A recording prefix, one of its files, a plain EMG CSV, or an already read
        :class:`~hsiopt.myo.recording.Recording`.
    speed : float or None
        Replay speed relative to real time (> 0); None for as fast as possible.
    emg_block : int
        EMG samples per emitted block.
    imu_block : int
        IMU samples per emitted block.
    rate : float, optional
        EMG rate for plain CSVs (default 200 Hz or the recording's metadata).
    loop : bool
        Start again from the beginning when the recording ends (times keep increasing).
    sleep : callable
        Sleep function (tests); ``time.sleep`` by default.
    clock : callable
        Monotonic clock, s (tests); ``time.monotonic`` by default.
    """

    def __init__(
        self,
        path_or_prefix: str | os.PathLike | Recording,
        speed: float | None = 1.0,
        *,
        emg_block: int = 2,
        imu_block: int = 1,
        rate: float | None = None,
        loop: bool = False,
        sleep: Callable[[float], None] = time.sleep,
        clock: Callable[[], float] = time.monotonic,
    ):
        if speed is not None and not (math.isfinite(speed) and speed > 0):
            raise InputError(f"replay speed must be > 0 (or None for as fast as possible), got {speed!r}")
        for label, value in (("emg_block", emg_block), ("imu_block", imu_block)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"{label} must be an integer >= 1, got {value!r}")
        if isinstance(path_or_prefix, Recording):
            self.recording = path_or_prefix
        else:
            self.recording = read_recording(path_or_prefix, rate=rate)
        self.speed = speed
        self.emg_block = emg_block
        self.imu_block = imu_block
        self.loop = bool(loop)
        self._sleep = sleep
        self._clock = clock

    @property
    def duration(self) -> float:
        """Sample-time length of one pass through the recording, s."""
        return self.recording.duration

    def _one_pass(self, shift: float) -> Iterator[tuple[float, int, EmgBlock | ImuBlock]]:
        emg, imu = self.recording.emg, self.recording.imu

        def emg_blocks():
            for i in range(0, len(emg), self.emg_block):
                j = min(i + self.emg_block, len(emg))
                block = EmgBlock(t=emg.t[i:j] + shift, emg=emg.emg[i:j])
                yield float(block.t[-1]), 0, block

        def imu_blocks():
            for i in range(0, len(imu), self.imu_block):
                j = min(i + self.imu_block, len(imu))
                block = ImuBlock(t=imu.t[i:j] + shift, quaternion=imu.quaternion[i:j],
                                 accel=imu.accel[i:j], gyro=imu.gyro[i:j])
                yield float(block.t[-1]), 1, block

        yield from heapq.merge(emg_blocks(), imu_blocks(), key=lambda item: (item[0], item[1]))

    def blocks(self) -> Iterator[EmgBlock | ImuBlock]:
        """Yield the recording's EMG and IMU blocks in time order (paced unless ``speed=None``)."""
        starts = [b.t[0] for b in (self.recording.emg, self.recording.imu) if len(b)]
        if not starts:
            return
        t_first = float(min(starts))
        period = self.duration + 1.0 / self.recording.emg_rate
        wall_start = self._clock()
        shift = 0.0
        while True:
            for due, _, block in self._one_pass(shift):
                if self.speed is not None:
                    delay = (due - t_first) / self.speed - (self._clock() - wall_start)
                    if delay > 0:
                        self._sleep(delay)
                yield block
            if not self.loop:
                return
            shift += period

    def __iter__(self) -> Iterator[EmgBlock | ImuBlock]:
        return self.blocks()

