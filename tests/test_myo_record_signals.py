"""`hsiopt myo record` stopped by SIGTERM (or SIGINT) in a real subprocess closes its recording.

Issue 9 item 10: SIGTERM used to stop a recording without closing it. Both signals must leave
closed files whose metadata counts exactly the rows on disk, a summary on stdout and exit 0.
When the signal comes does not matter: the test waits for data on disk (written only once the
handlers are in place) and asserts nothing about how much more is recorded after the signal,
and a signal arriving at the worst moment -- just as a block's write returns, before it is
counted -- is forced in a second test.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from hsiopt.myo.recording import read_recording


def start_recording(prefix, *source):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "hsiopt", "myo", "record", str(prefix), *source, "--realtime",
         "--seconds", "120", "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def wait_for_rows(path, rows, process, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().count("\n") > rows:
            return
        if process.poll() is not None:
            raise AssertionError(f"recorder exited early: {process.communicate()}")
        time.sleep(0.1)
    raise AssertionError("no data recorded in time")


@pytest.mark.parametrize("signum, source", [
    (signal.SIGTERM, ("--synthetic",)),
    (signal.SIGINT, ("--synthetic",)),
    (signal.SIGTERM, ("--fake-band",)),
])
def test_a_signal_stops_and_closes_the_recording(tmp_path, signum, source):
    prefix = tmp_path / "rec"
    process = start_recording(prefix, *source)
    try:
        # >= 300 EMG rows (1.5 s) on disk: the duration asserted below holds even if the
        # recorder writes nothing more before the signal stops it (a stalled CPU)
        wait_for_rows(tmp_path / "rec_emg.csv", 300, process)
        process.send_signal(signum)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    assert "Traceback" not in err
    payload = json.loads(out)
    assert payload["interrupted"] is True
    assert payload["stopped_by"] == signal.Signals(signum).name
    meta = json.loads((tmp_path / "rec_meta.json").read_text())
    assert meta["closed"] is True and meta["interrupted"] is True
    assert meta["stopped_by"] == signal.Signals(signum).name
    recording = read_recording(prefix)
    assert len(recording.emg) == meta["samples"]["emg"] == payload["emg_samples"] >= 300
    assert len(recording.imu) == meta["samples"]["imu"]
    assert 1.0 < payload["duration_s"] < 100


# The EMG file of the recorder, with the signal arriving just as the 100th block's write returns:
# the moment where an exception raised by a signal handler skipped counting that block.
SIGNAL_AFTER_WRITE = """
import os, sys
from hsiopt.myo import recorder

class SignalAfterWrite:
    def __init__(self, handle, signum, after):
        self.handle, self.signum, self.after, self.writes = handle, signum, after, 0

    def write(self, text):
        written = self.handle.write(text)
        self.writes += 1
        if self.writes == self.after:
            os.kill(os.getpid(), self.signum)
        return written

    def __getattr__(self, name):
        return getattr(self.handle, name)

original = recorder.Recorder.__init__

def init(self, *args, **kwargs):
    original(self, *args, **kwargs)  # writes the header
    self._emg = SignalAfterWrite(self._emg, int(os.environ["SIGNUM"]), 100)

recorder.Recorder.__init__ = init
from hsiopt.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_a_write_keeps_the_counts_exact(tmp_path, signum):
    prefix = tmp_path / "rec"
    script = tmp_path / "record.py"
    script.write_text(SIGNAL_AFTER_WRITE)
    proc = subprocess.run([sys.executable, str(script), "myo", "record", str(prefix), "--synthetic",
                           "--seconds", "5", "--json"], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, SIGNUM=str(int(signum))))
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)
    meta = json.loads((tmp_path / "rec_meta.json").read_text())
    assert payload["stopped_by"] == meta["stopped_by"] == signal.Signals(signum).name
    recording = read_recording(prefix)
    # the block written when the signal came is kept and counted, and nothing after it
    assert len(recording.emg) == meta["samples"]["emg"] == payload["emg_samples"] == 200
    assert len(recording.imu) == meta["samples"]["imu"] == payload["imu_samples"]
