"""MyoBleSource against a fake bleak client (no hardware here), and the SampleClock time stamps.

The fake exposes bleak's method names (connect, disconnect, read_gatt_char, write_gatt_char,
start_notify, stop_notify) and delivers notifications on the source's event loop, as bleak does.
"""

import asyncio
import struct
import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsiopt.errors import DeviceError
from hsiopt.myo import protocol as P
from hsiopt.myo.ble import MyoBleSource, SampleClock, scan_myos
from hsiopt.myo.recording import Recorder, read_recording, record_source
from hsiopt.myo.samples import EmgBlock, ImuBlock

NEVER_SLEEP = bytes.fromhex("090101")
SET_MODE = bytes.fromhex("0103030100")
FIRMWARE = bytes.fromhex("01 00 05 00 b2 07 02 00")


class FakeDevice:
    def __init__(self, address="C0:FF:EE:00:00:01", name="Myo"):
        self.address = address
        self.name = name


class FakeBand:
    """The armband side: hands out clients, logs every call of every client, has a clock."""

    def __init__(self):
        self.clients = []
        self.log = []  # (client index, operation, uuid, payload)
        self.fail_connects = 0
        self.hang_connect = False
        self.now = 0.0
        self.device = FakeDevice()

    def factory(self, device, disconnected_callback):
        client = FakeClient(self, len(self.clients), device, disconnected_callback)
        self.clients.append(client)
        return client

    async def finder(self, address, name, timeout):
        return self.device

    def clock(self):
        return self.now

    @property
    def current(self):
        return self.clients[-1]

    def writes(self, index=None):
        return [entry[3] for entry in self.log
                if entry[1] == "write" and (index is None or entry[0] == index)]

    def operations(self, index):
        return [(op, uuid, data) for i, op, uuid, data in self.log if i == index]


class FakeClient:
    def __init__(self, band, index, device, disconnected_callback):
        self.band = band
        self.index = index
        self.address = device.address
        self.disconnected_callback = disconnected_callback
        self.callbacks = {}
        self.is_connected = False
        self.loop = None

    def _log(self, op, uuid=None, data=None):
        self.band.log.append((self.index, op, uuid, data))

    async def connect(self):
        self.loop = asyncio.get_running_loop()
        self._log("connect")
        if self.band.hang_connect:
            await asyncio.sleep(3600)
        if self.band.fail_connects > 0:
            self.band.fail_connects -= 1
            raise RuntimeError("simulated: device not reachable")
        self.is_connected = True

    async def disconnect(self):
        self._log("disconnect")
        was = self.is_connected
        self.is_connected = False
        self.callbacks.clear()
        if was:
            self.disconnected_callback(self)

    async def read_gatt_char(self, uuid):
        self._log("read", uuid)
        if uuid == P.FIRMWARE_VERSION_UUID:
            return bytearray(FIRMWARE)
        if uuid == P.BATTERY_LEVEL_UUID:
            return bytearray(b"\x50")
        raise KeyError(uuid)

    async def write_gatt_char(self, uuid, data, response=None):
        assert response is True, "Myo commands must be written with response"
        self._log("write", uuid, bytes(data))

    async def start_notify(self, uuid, callback):
        assert self.is_connected
        self._log("start_notify", uuid)
        self.callbacks[uuid] = callback

    async def stop_notify(self, uuid):
        self._log("stop_notify", uuid)
        self.callbacks.pop(uuid, None)

    # test side (called from the test thread)
    def notify(self, uuid, data, at):
        def deliver():
            self.band.now = at
            callback = self.callbacks.get(uuid)
            if callback is not None:
                callback(uuid, bytearray(data))

        self.loop.call_soon_threadsafe(deliver)

    def drop(self):
        def lost():
            self.is_connected = False
            self.callbacks.clear()
            self.disconnected_callback(self)

        self.loop.call_soon_threadsafe(lost)


def wait_until(predicate, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    raise AssertionError("condition not reached in time")


def make_source(band, **options):
    options.setdefault("backoff_initial", 0.01)
    options.setdefault("backoff_max", 0.05)
    options.setdefault("connect_timeout", 5.0)
    return MyoBleSource(client_factory=band.factory, device_finder=band.finder, clock=band.clock,
                        **options)


class Collector(threading.Thread):
    def __init__(self, source):
        super().__init__(daemon=True)
        self.source = source
        self.blocks = []
        self.error = None

    def run(self):
        try:
            for block in self.source.blocks():
                self.blocks.append(block)
        except Exception as exc:  # noqa: BLE001 - inspected by the test
            self.error = exc

    def emg(self):
        return [b for b in list(self.blocks) if isinstance(b, EmgBlock)]

    def imu(self):
        return [b for b in list(self.blocks) if isinstance(b, ImuBlock)]


def emg_packet(k):
    """Packet k: samples 2k and 2k+1, sample n has value (n % 100) - 50 + channel."""
    rows = [[(n % 100) - 50 + c for c in range(8)] for n in (2 * k, 2 * k + 1)]
    return struct.pack("<16b", *sum(rows, []))


def send_emg(client, first_packet, count, t0):
    for k in range(first_packet, first_packet + count):
        at = t0 + (k - first_packet + 1) * 0.010
        client.notify(P.EMG_DATA_UUIDS[k % 4], emg_packet(k), at)


def expected_connect_sequence(band, index):
    ops = band.operations(index)
    writes = [(u, d) for op, u, d in ops if op == "write"]
    assert writes[:2] == [(P.COMMAND_UUID, NEVER_SLEEP), (P.COMMAND_UUID, SET_MODE)]
    first_sub = next(i for i, (op, _, _) in enumerate(ops) if op == "start_notify")
    set_mode_at = next(i for i, (op, _, d) in enumerate(ops) if op == "write" and d == SET_MODE)
    assert set_mode_at < first_sub
    subscribed = [u for op, u, _ in ops if op == "start_notify"]
    assert subscribed == [*P.EMG_DATA_UUIDS, P.IMU_DATA_UUID]
    reads = [u for op, u, _ in ops if op == "read"]
    assert reads[0] == P.FIRMWARE_VERSION_UUID
    assert ops[0][0] == "connect"


def test_connect_order_firmware_and_parsed_stream():
    from hsiopt.myo.samples import ArmbandSource

    band = FakeBand()
    source = make_source(band).start()
    assert isinstance(source, ArmbandSource)
    try:
        expected_connect_sequence(band, 0)
        assert source.firmware == P.FirmwareVersion(1, 5, 1970, 2)
        assert source.battery == 80
        assert source.address == "C0:FF:EE:00:00:01"
        collector = Collector(source)
        collector.start()
        send_emg(band.current, 0, 50, t0=0.0)
        band.current.notify(P.IMU_DATA_UUID, struct.pack("<10h", 16384, 0, 0, 0, 0, 0, 2048,
                                                         0, 0, 1440), 0.6)
        wait_until(lambda: len(collector.emg()) == 50 and len(collector.imu()) == 1)
        emg = np.concatenate([b.emg for b in collector.emg()])
        n = np.arange(100)
        expected = ((n % 100) - 50)[:, None] + np.arange(8)[None, :]
        np.testing.assert_array_equal(emg, expected)
        t = np.concatenate([b.t for b in collector.emg()])
        # packets every 10 ms of arrival: samples every 5 ms, the last one stamped at its arrival
        np.testing.assert_allclose(np.diff(t), 0.005, atol=1e-9)
        assert t[-1] == pytest.approx(0.5)
        imu = collector.imu()[0]
        assert imu.quaternion.tolist() == [[1.0, 0.0, 0.0, 0.0]]
        assert imu.accel.tolist() == [[0.0, 0.0, 1.0]]
        assert imu.gyro.tolist() == [[0.0, 0.0, 90.0]]
        counters = source.counters()
        assert counters["emg_packets"] == 50 and counters["imu_packets"] == 1
        assert counters["malformed_dropped"] == 0 and counters["emg_gaps"] == 0
    finally:
        source.close()
    collector.join(5)
    assert not collector.is_alive() and collector.error is None


def test_malformed_packets_are_counted_and_dropped():
    band = FakeBand()
    source = make_source(band).start()
    collector = Collector(source)
    collector.start()
    try:
        client = band.current
        client.notify(P.EMG_DATA_UUIDS[0], emg_packet(0), 0.01)
        client.notify(P.EMG_DATA_UUIDS[1], emg_packet(1)[:15], 0.02)   # short
        client.notify(P.EMG_DATA_UUIDS[1], emg_packet(1) + b"\x00", 0.02)  # long
        client.notify(P.IMU_DATA_UUID, bytes(19), 0.02)
        client.notify(P.EMG_DATA_UUIDS[1], emg_packet(1), 0.02)
        wait_until(lambda: source.counters()["emg_packets"] == 4)
        wait_until(lambda: len(collector.emg()) == 2)
        counters = source.counters()
        assert counters["malformed_dropped"] == 3
        assert counters["imu_packets"] == 1 and collector.imu() == []
        assert counters["emg_samples"] == 4
    finally:
        source.close()
    collector.join(5)
    assert collector.error is None


def test_reconnect_resends_setup_and_resumes_stream_and_never_deep_sleeps():
    band = FakeBand()
    source = make_source(band).start()
    collector = Collector(source)
    collector.start()
    try:
        send_emg(band.current, 0, 20, t0=0.0)
        wait_until(lambda: len(collector.emg()) == 20)
        band.fail_connects = 2  # the first two reconnect attempts fail
        band.current.drop()
        wait_until(lambda: len(band.clients) == 4 and band.current.is_connected
                   and len(band.current.callbacks) == 5)
        expected_connect_sequence(band, 3)
        assert source.counters()["disconnects"] == 1 and source.counters()["reconnects"] == 1
        send_emg(band.current, 20, 20, t0=5.0)
        wait_until(lambda: len(collector.emg()) == 40)
        source.vibrate(2)
        assert band.writes(3)[-1] == bytes.fromhex("030102")
    finally:
        source.close()
    collector.join(5)
    assert collector.error is None
    t = np.concatenate([b.t for b in collector.emg()])
    assert np.all(np.diff(t) >= 0)
    assert source.counters()["emg_gaps"] == 1  # the 4.8 s pause is reported
    assert t[40] == pytest.approx(5.005) and t[39] == pytest.approx(0.2)
    # close puts the band back to idle streaming and normal sleep before disconnecting
    last_ops = band.operations(3)
    assert [d for op, _, d in last_ops if op == "write"][-2:] == [
        bytes.fromhex("0103000000"), bytes.fromhex("090100")]
    assert last_ops[-1][0] == "disconnect"
    assert all(not w.startswith(b"\x04") for w in band.writes())
    assert all(u == P.COMMAND_UUID for _, op, u, _ in band.log if op == "write")


def test_recording_survives_a_disconnect_and_resumes(tmp_path):
    band = FakeBand()
    source = make_source(band).start()
    recorder = Recorder(tmp_path / "rec", source.metadata(), counters=source.counters,
                        flush_interval=0.2)
    worker = threading.Thread(target=record_source, args=(source, recorder), daemon=True)
    worker.start()
    send_emg(band.current, 0, 100, t0=0.0)             # 1 s of EMG
    wait_until(lambda: recorder.emg_samples == 200)
    band.current.drop()
    wait_until(lambda: len(band.clients) == 2 and len(band.current.callbacks) == 5)
    # what was recorded before the disconnect is on disk within the flush interval
    wait_until(lambda: (tmp_path / "rec_emg.csv").read_text().count("\n") == 201, timeout=3)
    send_emg(band.current, 100, 100, t0=3.0)
    wait_until(lambda: recorder.emg_samples == 400)
    source.close()
    worker.join(5)
    recorder.close(**source.metadata())
    recording = read_recording(tmp_path / "rec")
    assert len(recording.emg) == 400
    assert len(recording.emg_gaps) == 1
    gap = recording.emg_gaps[0]
    assert gap.start == pytest.approx(1.0) and gap.end == pytest.approx(3.005)
    assert recording.metadata["counters"]["reconnects"] == 1
    assert recording.metadata["firmware"]["version"] == "1.5.1970"
    assert recording.metadata["closed"] is True
    expected_connect_sequence(band, 1)


def test_not_found_and_no_adapter_and_timeout_give_clear_device_errors():
    band = FakeBand()

    async def nothing(address, name, timeout):
        return None

    async def no_adapter(address, name, timeout):
        raise FileNotFoundError(2, "No such file or directory")

    with pytest.raises(DeviceError, match="no Myo found within 0.1 s"):
        MyoBleSource(scan_timeout=0.1, device_finder=nothing, client_factory=band.factory).start()
    with pytest.raises(DeviceError, match="Bluetooth is not available"):
        MyoBleSource(device_finder=no_adapter, client_factory=band.factory).start()
    band.hang_connect = True
    with pytest.raises(DeviceError, match="timed out after 0.2 s"):
        make_source(band, connect_timeout=0.2).start()


def test_gives_up_after_max_reconnect_attempts():
    band = FakeBand()
    source = make_source(band, max_reconnect_attempts=3).start()
    collector = Collector(source)
    collector.start()
    band.fail_connects = 100
    band.current.drop()
    collector.join(10)
    assert not collector.is_alive()
    assert isinstance(collector.error, DeviceError)
    assert "could not reconnect" in str(collector.error)
    assert len(band.clients) == 1 + 3
    source.close()


def test_scan_lists_only_myos():
    class Adv:
        def __init__(self, uuids, name, rssi):
            self.service_uuids, self.local_name, self.rssi = uuids, name, rssi

    async def discover(timeout, return_adv, service_uuids):
        assert return_adv and service_uuids == [P.CONTROL_SERVICE_UUID]
        return {
            "A": (FakeDevice("A", "Myo"), Adv([P.CONTROL_SERVICE_UUID], "Myo", -70)),
            "B": (FakeDevice("B", "Lamp"), Adv(["0000180f-0000-1000-8000-00805f9b34fb"], "Lamp", -40)),
            "C": (FakeDevice("C", "Arm2"), Adv([P.CONTROL_SERVICE_UUID.upper()], "Arm2", -50)),
        }

    found = scan_myos(0.1, discover=discover)
    assert [d["address"] for d in found] == ["C", "A"]

    async def broken(timeout, **kw):
        raise FileNotFoundError(2, "No such file or directory")

    with pytest.raises(DeviceError, match="Bluetooth is not available"):
        scan_myos(0.1, discover=broken)


# -- SampleClock ------------------------------------------------------------------------------


def bursty_arrivals(n_packets, period, rng, burst=4, max_jitter=0.004):
    """Packets of 2 samples; packet j's last sample is taken at 2*(j+1)*period - period... held
    until the next connection event (every `burst` packets) plus jitter."""
    true_last = (2 * np.arange(n_packets) + 1) * period
    event = 2 * burst * period
    arrival = (np.floor(true_last / event) + 1) * event + rng.uniform(0, max_jitter, n_packets)
    return true_last, np.maximum.accumulate(arrival)


def run_clock(clock, arrival, method, n=2):
    """Stamp every packet; return an array (packets, n) of times in packet order."""
    if method == "stamp":
        return np.array([clock.stamp(float(a), n) for a in arrival])
    out = []
    for j, a in enumerate(arrival):
        out += clock.push(float(a), n, j)
    out += clock.flush()
    assert [p for _, p in out] == list(range(len(arrival)))  # order kept, nothing lost
    return np.array([t for t, _ in out])


@pytest.mark.parametrize("method", ["stamp", "push"])
def test_sample_clock_unbunches_bursty_arrivals(method):
    rng = np.random.default_rng(1)
    true_last, arrival = bursty_arrivals(3000, 0.005, rng)
    clock = SampleClock(200.0)
    stamps = run_clock(clock, arrival, method)
    t = stamps.reshape(-1)
    assert np.all(np.diff(t) >= 0)
    assert np.all(stamps[:, 1] <= arrival + 1e-12)  # never stamped after arrival
    true_t = np.column_stack([true_last - 0.005, true_last]).reshape(-1)
    latency = t - true_t
    assert latency.min() >= -1e-9 and latency.max() <= 0.045  # bounded by the burst latency
    assert np.median(np.diff(t)) == pytest.approx(0.005, abs=1e-9)
    raw_spacing = np.diff(np.repeat(arrival, 2))
    assert np.std(np.diff(t)) < 0.1 * np.std(raw_spacing)
    assert clock.gaps == [] and clock.stalls == 0


@pytest.mark.parametrize("method", ["stamp", "push"])
@pytest.mark.parametrize("true_period", [0.005 * 1.01, 0.005 / 1.01])
def test_sample_clock_follows_clock_drift(true_period, method):
    rng = np.random.default_rng(2)
    true_last, arrival = bursty_arrivals(6000, true_period, rng)  # 60 s
    clock = SampleClock(200.0)
    last = run_clock(clock, arrival, method)[:, -1]
    assert clock.gaps == []
    assert np.max(np.abs(last - true_last)) < 0.06
    assert np.all(last <= arrival + 1e-12)


@pytest.mark.parametrize("method", ["stamp", "push"])
def test_sample_clock_detects_lost_packets(method):
    rng = np.random.default_rng(3)
    true_last, arrival = bursty_arrivals(2000, 0.005, rng)
    keep = np.ones(2000, bool)
    keep[800:900] = False  # 100 packets = 200 samples = 1 s lost
    clock = SampleClock(200.0, gap_seconds=0.25)
    last = run_clock(clock, arrival[keep], method)[:, -1]
    assert len(clock.gaps) == 1 and clock.stalls == 0
    assert abs(clock.lost_samples - 200) <= 10
    after = true_last[keep][800:]
    assert np.max(np.abs(last[800:] - after)) < 0.05
    assert np.all(last <= arrival[keep] + 1e-12)


def test_pushed_packets_keep_their_time_line_through_a_stall():
    """A 0.6 s link stall: the held-back packets arrive later in a fast burst. push() keeps the
    sample times contiguous (nothing was lost); stamp() would report a false gap."""
    rng = np.random.default_rng(4)
    true_last, arrival = bursty_arrivals(1000, 0.005, rng)
    stall = (true_last > 2.0) & (true_last < 2.6)
    burst_end = true_last[stall][-1] + 0.05
    arrival = arrival.copy()
    # the stalled packets and those behind them come out 2 ms apart from t = 2.6 s on
    late = np.flatnonzero(true_last > 2.0)
    arrival[late] = np.maximum(arrival[late], 2.6 + 0.002 * np.arange(late.size))
    assert burst_end > 2.6
    clock = SampleClock(200.0, gap_seconds=0.25)
    stamps = run_clock(clock, arrival, "push")
    assert clock.gaps == [] and clock.stalls == 1
    latency = stamps[:, -1] - true_last
    assert latency.min() >= -1e-9 and latency.max() <= 0.045
    assert np.all(stamps[:, -1] <= arrival + 1e-12)
    naive = SampleClock(200.0, gap_seconds=0.25)
    run_clock(naive, arrival, "stamp")
    assert len(naive.gaps) == 1  # the false gap push() avoids


def test_push_releases_a_silent_tail_only_after_the_confirm_time():
    clock = SampleClock(200.0, gap_seconds=0.25, confirm_seconds=0.1)
    assert len(clock.push(0.01, 2, "a")) == 1
    assert clock.push(1.0, 2, "b") == []  # late: held
    assert clock.holding and clock.flush(now=1.05) == []
    released = clock.flush(now=1.2)
    assert [p for _, p in released] == ["b"] and not clock.holding
    assert released[0][0][-1] == pytest.approx(1.0)
    assert len(clock.gaps) == 1


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, 0.2), min_size=1, max_size=200), st.sampled_from([1, 2]))
def test_sample_clock_never_goes_back_nor_ahead_of_arrival(steps, n):
    clock = SampleClock(200.0 if n == 2 else 50.0)
    arrival = np.cumsum(steps)
    previous = -np.inf
    for a in arrival:
        t = clock.stamp(float(a), n)
        assert t.shape == (n,)
        assert np.all(np.diff(t) >= 0) and t[0] >= previous
        assert t[-1] <= a + 1e-12
        previous = t[-1]
    assert clock.samples == n * len(steps)
