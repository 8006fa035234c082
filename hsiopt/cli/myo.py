"""``hsiopt myo ...``: record from a Myo armband (or the synthetic one), inspect recordings, scan.

Subcommands: ``record``, ``info``, ``scan``. ``record`` stops cleanly on Ctrl-C and on SIGTERM
(files closed, summary printed, exit status 0) and warns on stderr when the Bluetooth link delivers
less than 90 % of what the band sends (:class:`hsiopt.myo.link.LinkHealth`). Its signal handlers
are in place before the recording files exist; they only ask the copy loop to stop before its next
block (and wake a silent Bluetooth link), so a signal never cuts a write from its count.

Other modules add subcommands to this group without editing this file: a private module
``hsiopt/cli/_myo_<name>.py`` that defines ``register_myo(myo_subparsers)`` is discovered and
called by :func:`build_myo_group` (it should set ``handler`` and ``command_path="myo <name>"`` on
its parser, like the ones below, and import only the standard library at top level, so that
``hsiopt --help`` stays fast).
"""

from __future__ import annotations

import importlib
import pkgutil
import signal
import threading

from hsiopt.cli._common import (
    add_command_group,
    add_json_flag,
    emit,
    nonnegative_int,
    positive_float,
    sample_rate,
)
from hsiopt.config import defaults

#: ``myo record --seconds S`` on a live band also stops S + this many wall-clock seconds after the
#: start, even if the band went silent (out of range and reconnecting).
_STOP_MARGIN_S = 10.0


def build_myo_group(subparsers):
    """Add the ``myo`` group parser; return its sub-subparsers (for extension hooks)."""
    myo_subparsers = add_command_group(
        subparsers, "myo",
        help="Myo armband: record (BLE or synthetic), inspect recordings, scan",
        description="Myo armband over Bluetooth LE (bleak): record EMG + IMU, inspect, scan.",
    )
    _add_record(myo_subparsers)
    _add_info(myo_subparsers)
    _add_scan(myo_subparsers)
    _run_extension_hooks(myo_subparsers)
    return myo_subparsers


def register(subparsers) -> None:
    build_myo_group(subparsers)


def _run_extension_hooks(myo_subparsers) -> None:
    import hsiopt.cli as cli_package

    for info in sorted(pkgutil.iter_modules(cli_package.__path__), key=lambda m: m.name):
        if info.name.startswith("_myo_"):
            module = importlib.import_module(f"hsiopt.cli.{info.name}")
            hook = getattr(module, "register_myo", None)
            if hook is not None:
                hook(myo_subparsers)


# -- record ------------------------------------------------------------------------------------


def _add_record(myo_subparsers) -> None:
    parser = myo_subparsers.add_parser(
        "record",
        help="record EMG + IMU to OUT_PREFIX_emg.csv, _imu.csv, _meta.json",
        description=(
            "Record a Myo armband over Bluetooth LE (scan for the control service, or --address / "
            "--name), the synthetic armband (--synthetic) or a simulated band behind a simulated "
            "radio (--fake-band). Files are flushed every second, so an interrupted recording "
            "keeps what was recorded; a lost connection is re-established with back-off and the "
            "recording continues. Lost packets are counted per gap and the samples after them keep "
            "their times; a warning is printed when the link delivers less than 90 % of the "
            "packets the band sends. Ctrl-C or SIGTERM stops cleanly."
        ),
    )
    parser.add_argument("out_prefix", metavar="OUT_PREFIX",
                        help="files OUT_PREFIX_emg.csv, OUT_PREFIX_imu.csv, OUT_PREFIX_meta.json")
    parser.add_argument("--address", help="Bluetooth address (macOS: device UUID) of the band")
    parser.add_argument("--name", help="advertised name of the band")
    parser.add_argument("--seconds", type=positive_float, default=None,
                        help="length to record, s (default: until Ctrl-C; 10 with --synthetic "
                             "or --fake-band)")
    parser.add_argument("--synthetic", action="store_true",
                        help="record the synthetic armband instead of a real one")
    parser.add_argument("--fake-band", action="store_true",
                        help="record a simulated band over a simulated BLE link "
                             "(hsiopt.myo.fake_band; see --fake-loss, --fake-interval)")
    parser.add_argument("--fake-loss", type=_probability, default=0.0,
                        help="with --fake-band: probability a notification is lost (default 0)")
    parser.add_argument("--fake-interval", type=_interval, default=0.0075,
                        help="with --fake-band: BLE connection interval, s (default 0.0075)")
    parser.add_argument("--seed", type=nonnegative_int, default=0,
                        help="seed of the synthetic armband or the fake band")
    parser.add_argument("--realtime", action="store_true",
                        help="with --synthetic/--fake-band: pace samples at real time "
                             "(default: as fast as possible)")
    parser.add_argument("--scan-timeout", type=positive_float, default=10.0,
                        help="how long to look for the band, s (default 10)")
    parser.add_argument("--emg-mode", choices=("raw", "filtered"), default="raw",
                        help="EMG mode 0x03 (raw, default) or 0x02 (power-line interference "
                             "removed); both 200 Hz int8")
    parser.add_argument("--set-mode-first", action="store_true",
                        help="start the band before subscribing (the order before issue 16; "
                             "default: subscribe first, while the band is silent)")
    parser.add_argument("--acquire-notify", action="store_true",
                        help="BlueZ: subscribe with AcquireNotify instead of StartNotify (less "
                             "D-Bus traffic; the four EMG characteristics may arrive out of "
                             "order, which the driver undoes)")
    parser.add_argument("--fsync", action="store_true", help="fsync the files at every flush")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing recording with the same prefix")
    add_json_flag(parser)
    parser.set_defaults(handler=run_record, command_path="myo record")


def _probability(text: str) -> float:
    import argparse
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1], got {text!r}") from None
    if not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1], got {text!r}")
    return value


def _interval(text: str) -> float:
    import argparse

    value = positive_float(text)
    if not 0.0075 <= value <= 4.0:
        raise argparse.ArgumentTypeError(
            f"a BLE connection interval is 0.0075 .. 4 s, got {text!r}")
    return value


_EMG_MODES = {"raw": 3, "filtered": 2}


def _ble_source(args):
    """The live source of ``myo record`` (a separate function so tests can substitute a fake)."""
    from hsiopt.myo.ble import MyoBleSource

    options = {
        "subscribe_before_set_mode": not getattr(args, "set_mode_first", False),
        "use_start_notify": not getattr(args, "acquire_notify", False),
        "emg_mode": _EMG_MODES[getattr(args, "emg_mode", "raw")],
    }
    if getattr(args, "fake_band", False):
        from hsiopt.myo.fake_band import FakeMyo, RadioModel

        seconds = 10.0 if args.seconds is None else args.seconds
        band = FakeMyo(RadioModel(connection_interval=args.fake_interval, loss=args.fake_loss),
                       seconds=seconds + 1.0, seed=args.seed, realtime=args.realtime)
        options.update(band.source_options(), backoff_initial=0.05, backoff_max=0.5)
        return MyoBleSource(**options)
    return MyoBleSource(address=args.address, name=args.name, scan_timeout=args.scan_timeout,
                        **options)


class _StopOnSignal:
    """SIGINT / SIGTERM during a recording: stop before the next block, close, summarise.

    The handler raises nothing (an exception raised between a block's write and its count left
    the metadata short of the rows on disk): it sets ``stop``, which :func:`record_source` checks
    before every block, and closes a live source from another thread, which ends its
    :meth:`blocks` even while the band is silent. A second signal waits for the clean close.
    """

    def __init__(self, source=None):
        self.stop = threading.Event()
        self.source = source
        self.signal_name: str | None = None
        self.previous: dict = {}

    def __call__(self, signum, frame) -> None:
        if self.stop.is_set():
            return
        self.signal_name = signal.Signals(signum).name
        self.stop.set()
        if self.source is not None:
            threading.Thread(target=self.source.close, name="myo-record-stop", daemon=True).start()

    def install(self) -> None:
        if threading.current_thread() is threading.main_thread():
            self.previous = {sig: signal.signal(sig, self) for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore(self) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        self.previous = {}


class _LinkWarnings:
    """Print a warning on stderr when the link turns short or silent (and when it recovers),
    checked once per second of samples."""

    def __init__(self, source):
        self.source = source
        self.next_check = None
        self.state = None
        self.printed: list[str] = []

    def __call__(self, block) -> None:
        t = float(block.t[-1])
        if self.next_check is not None and t < self.next_check:
            return
        self.next_check = t + 1.0
        health = self.source.link_health()
        if health.state in ("short", "silent") and health.state != self.state:
            self.say(f"warning: {health.summary()}")
        elif health.state == "ok" and self.state in ("short", "silent"):
            self.say(f"{health.summary()} (recovered)")
        if health.state != "starting":
            self.state = health.state

    def say(self, text: str) -> None:
        import sys

        self.printed.append(text)
        print(f"hsiopt myo record: {text}", file=sys.stderr, flush=True)


def run_record(args) -> int:
    from hsiopt.errors import DeviceError, InputError
    from hsiopt.myo.recording import Recorder, record_source
    from hsiopt.myo.samples import EMG_RATE_HZ, IMU_RATE_HZ

    if args.synthetic and (args.address or args.name or args.fake_band):
        raise InputError("--synthetic cannot be combined with --address/--name/--fake-band")
    if args.fake_band and (args.address or args.name):
        raise InputError("--fake-band cannot be combined with --address/--name")
    if not args.fake_band and (args.fake_loss or args.fake_interval != 0.0075):
        raise InputError("--fake-loss and --fake-interval need --fake-band")
    if not args.overwrite:
        from hsiopt.myo.recording import recording_paths

        existing = [str(p) for p in recording_paths(args.out_prefix).values() if p.exists()]
        if existing:
            raise InputError(f"{existing[0]} exists: choose another OUT_PREFIX or pass --overwrite")
    seconds = args.seconds
    counters = None
    ble = None
    if args.synthetic or args.fake_band:
        seconds = 10.0 if seconds is None else seconds
        if seconds > defaults["limits.max_synthetic_seconds"] and not args.realtime:
            what = "--synthetic" if args.synthetic else "--fake-band"
            raise InputError(f"--seconds {seconds:g} with {what} (as fast as possible) exceeds "
                             f"{defaults['limits.max_synthetic_seconds']:g} s; record longer with --realtime")
    if args.synthetic:
        from hsiopt.myo.synthetic import SyntheticArmband

        source = SyntheticArmband(seed=args.seed, seconds=seconds, realtime=args.realtime)
        metadata = {
            "source": "synthetic",
            "seed": args.seed,
            "modes": {"emg": 3, "imu": 1, "classifier": 0},
            "rates_hz": {"emg": EMG_RATE_HZ, "imu": IMU_RATE_HZ},
        }
    else:
        ble = _ble_source(args)
        try:
            ble.start()
        except DeviceError as exc:
            raise DeviceError(f"{exc}; to record without an armband use --synthetic") from None
        source = ble
        counters = ble.counters
        metadata = ble.metadata()
        if args.fake_band:
            metadata.update(source="fake_band", seed=args.seed,
                            fake_radio={"loss": args.fake_loss, "interval_s": args.fake_interval})
    stopper = _StopOnSignal(ble)
    stopper.install()  # before the files exist: a signal from now on closes them
    try:
        recorder = Recorder(args.out_prefix, metadata, fsync=args.fsync, counters=counters)
    except BaseException:
        stopper.restore()
        raise
    warnings = None
    if ble is not None:
        import sys

        warnings = _LinkWarnings(ble)
        if not args.json:
            length = f"{seconds:g} s" if seconds is not None else "until Ctrl-C"
            battery = "" if ble.battery is None else f", battery {ble.battery} %"
            print(f"recording {ble.address} (firmware {ble.firmware}{battery}) to "
                  f"{args.out_prefix}_*: {length}", file=sys.stderr, flush=True)
        for text in ble.warnings:
            warnings.say(f"warning: {text}")
    timer = None
    if ble is not None and seconds is not None:
        # stop even if no sample arrives (e.g. the band is out of range and reconnecting)
        timer = threading.Timer(seconds + _STOP_MARGIN_S, ble.close)
        timer.daemon = True
        timer.start()
    interrupted = False
    stopped_by = None
    error = None
    link = None
    try:
        record_source(source, recorder, seconds, on_block=warnings, stop=stopper.stop)
    except DeviceError as exc:  # the band was lost for good: keep what was recorded
        error = exc
    finally:
        if timer is not None:
            timer.cancel()
        if stopper.stop.is_set():
            interrupted, stopped_by = True, stopper.signal_name
        final = {"interrupted": interrupted}
        if stopped_by is not None:
            final["stopped_by"] = stopped_by
        if ble is not None:
            link = ble.link_health()
            ble.close()
            final.update(ble.metadata(), link=link.as_dict(), source=metadata["source"])
        recorder.close(**final)
        stopper.restore()
    summary = _read_recording(args.out_prefix).summary()
    payload = {
        "prefix": str(args.out_prefix),
        "source": metadata["source"],
        "device_address": summary["device_address"],
        "firmware": summary["firmware"],
        "duration_s": summary["duration_s"],
        "emg_samples": summary["emg_samples"],
        "imu_samples": summary["imu_samples"],
        "emg_rate_hz": summary["emg_rate_measured_hz"],
        "imu_rate_hz": summary["imu_rate_measured_hz"],
        "malformed_dropped": summary["counters"].get("malformed_dropped", 0),
        "emg_gaps": summary["emg_gaps"],
        "imu_gaps": summary["imu_gaps"],
        "reconnects": summary["counters"].get("reconnects", 0),
        "interrupted": interrupted,
        "files": summary["files"],
    }
    if stopped_by is not None:
        payload["stopped_by"] = stopped_by
    if ble is not None:
        payload["link"] = delivery_report(summary["counters"], link.as_dict())
        payload["warnings"] = list(warnings.printed)
    if error is not None:
        payload["error"] = str(error)
    emit(args, payload, _record_text(payload))
    if error is not None:
        import sys

        print(f"hsiopt myo record: error: {error} (recording kept)", file=sys.stderr)
        return 2
    return 0


def delivery_report(counters: dict, link: dict | None = None) -> dict:
    """What the driver's counters say about the link over a whole recording (JSON-ready).

    ``*_delivered_fraction`` = samples recorded / (recorded + counted lost); ``last_window`` is the
    link health of the last seconds (:class:`hsiopt.myo.link.LinkHealth`), when known.
    """
    out = {}
    for stream in ("emg", "imu"):
        got = counters.get(f"{stream}_samples")
        lost = counters.get(f"{stream}_lost_samples_estimate")
        if got is None or lost is None:
            continue
        total = got + lost
        out[f"{stream}_lost_samples"] = int(lost)
        out[f"{stream}_delivered_fraction"] = None if total == 0 else got / total
        for key in ("duplicates", "reordered", "late_dropped"):
            if f"{stream}_{key}" in counters:
                out[f"{stream}_{key}"] = counters[f"{stream}_{key}"]
    if link:
        out["last_window"] = link
    return out


def _delivery_lines(report: dict) -> list[str]:
    lines = []
    parts = []
    for stream in ("emg", "imu"):
        fraction = report.get(f"{stream}_delivered_fraction")
        if fraction is not None:
            parts.append(f"{stream.upper()} {100 * fraction:.1f} % delivered "
                         f"({report[f'{stream}_lost_samples']} samples lost)")
    if parts:
        lines.append("link: " + ", ".join(parts))
        worst = min(report.get(f"{s}_delivered_fraction") or 1.0 for s in ("emg", "imu"))
        if worst < 0.95:
            lines.append("warning: the link lost more than 5 % of the samples: shorten the BLE "
                         "connection interval (docs/myo.md, 'Throughput')")
    last = report.get("last_window")
    if last and last.get("summary"):
        lines.append(f"last {last['window_s']:g} s: {last['summary']}")
    return lines


def _rate(value) -> str:
    return "n/a" if value is None else f"{value:.1f} Hz"


def _record_text(p: dict) -> str:
    lines = [
        f"recorded {p['prefix']} ({p['source']}"
        + (f", {p['device_address']}, firmware {p['firmware']}" if p["device_address"] else "")
        + ")" + (f" - interrupted ({p.get('stopped_by', 'SIGINT')})" if p["interrupted"] else ""),
        f"duration: {p['duration_s']:.2f} s",
        f"EMG: {p['emg_samples']} samples ({_rate(p['emg_rate_hz'])}), gaps: {p['emg_gaps']}",
        f"IMU: {p['imu_samples']} samples ({_rate(p['imu_rate_hz'])}), gaps: {p['imu_gaps']}",
        f"malformed packets dropped: {p['malformed_dropped']}, reconnects: {p['reconnects']}",
        *_delivery_lines(p.get("link") or {}),
        "files: " + ", ".join(p["files"].values()),
    ]
    if "error" in p:
        lines.append(f"stopped: {p['error']}")
    return "\n".join(lines)


# -- info --------------------------------------------------------------------------------------


def _add_info(myo_subparsers) -> None:
    parser = myo_subparsers.add_parser(
        "info",
        help="duration, sample counts, rates and gaps of a recording",
        description=(
            "Summarise a recording: an hsiopt prefix (or one of its files) or a plain EMG CSV "
            "(8 integer columns per row, optional header, or time + 8 columns)."
        ),
    )
    parser.add_argument("recording", metavar="RECORDING", help="prefix, _emg.csv file or plain CSV")
    parser.add_argument("--rate", type=sample_rate, default=None,
                        help="EMG rate of a plain CSV, Hz (default 200 or the metadata's)")
    parser.add_argument("--max-gaps", type=nonnegative_int, default=10,
                        help="gaps to list in the text output (default 10)")
    add_json_flag(parser)
    parser.set_defaults(handler=run_info, command_path="myo info")


def _read_recording(path, rate=None):
    """Read a recording; in one the BLE driver stamped, a lost EMG packet (2 samples) leaves a
    spacing of exactly 3 sample periods and a lost IMU packet one of 2, so gaps are spacings above
    2.5 and 1.5 periods there (other files keep the reader's 3, which tolerates host-stamped
    jitter)."""
    import dataclasses

    from hsiopt.myo.recording import detect_gaps, read_recording

    recording = read_recording(path, rate=rate)
    if recording.metadata.get("source") in ("ble", "fake_band"):
        recording = dataclasses.replace(
            recording,
            emg_gaps=detect_gaps(recording.emg.t, recording.emg_rate, 2.5),
            imu_gaps=detect_gaps(recording.imu.t, recording.imu_rate, 1.5),
        )
    return recording


def run_info(args) -> int:
    recording = _read_recording(args.recording, rate=args.rate)
    summary = recording.summary()
    version = summary["format_version"]
    lines = [
        f"recording: {', '.join(summary['files'].values())}",
        (f"format: hsiopt v{version}" if version else f"format: CSV without metadata: {summary['layout']}")
        + (f", source {summary['source']}" if summary["source"] else "")
        + ("" if summary["closed"] is not False else " (not closed: interrupted recording)"),
    ]
    if summary["device_address"]:
        lines.append(f"device: {summary['device_address']}, firmware {summary['firmware']}")
    lines += [
        f"duration: {summary['duration_s']:.3f} s",
        f"EMG: {summary['emg_samples']} samples, nominal {_rate(summary['emg_rate_nominal_hz'])}, "
        f"measured {_rate(summary['emg_rate_measured_hz'])} "
        f"(with gaps {_rate(summary['emg_rate_effective_hz'])}), gaps {summary['emg_gaps']} "
        f"(~{summary['emg_missing_samples_estimate']} samples missing)",
        f"IMU: {summary['imu_samples']} samples"
        + (f", nominal {_rate(summary['imu_rate_nominal_hz'])}, measured "
           f"{_rate(summary['imu_rate_measured_hz'])}, gaps {summary['imu_gaps']}"
           if summary["imu_samples"] else ""),
    ]
    for gap in summary["emg_gap_list"][: args.max_gaps]:
        lines.append(f"  EMG gap {gap['start']:.3f}-{gap['end']:.3f} s "
                     f"({gap['duration'] * 1000:.0f} ms, ~{gap['missing_samples']} samples)")
    if len(summary["emg_gap_list"]) > args.max_gaps:
        lines.append(f"  ... {len(summary['emg_gap_list']) - args.max_gaps} more EMG gaps")
    counters = summary["counters"]
    if counters:
        keys = ("emg_packets", "imu_packets", "malformed_dropped", "disconnects", "reconnects")
        shown = [f"{k} {counters[k]}" for k in keys if k in counters]
        if shown:
            lines.append("counters: " + ", ".join(shown))
        report = delivery_report(counters, recording.metadata.get("link"))
        if report:
            summary["link"] = report
            lines += _delivery_lines(report)
    return emit(args, summary, "\n".join(lines))


# -- scan --------------------------------------------------------------------------------------


def _add_scan(myo_subparsers) -> None:
    parser = myo_subparsers.add_parser(
        "scan",
        help="list Myo armbands in range",
        description="Scan for devices advertising the Myo control service (bleak).",
    )
    parser.add_argument("--timeout", type=positive_float, default=5.0, help="scan time, s (default 5)")
    add_json_flag(parser)
    parser.set_defaults(handler=run_scan, command_path="myo scan")


def run_scan(args) -> int:
    from hsiopt.myo.ble import scan_myos

    found = scan_myos(args.timeout)
    if not found:
        text = f"no Myo armband found in {args.timeout:g} s"
    else:
        text = "\n".join(
            f"{d['address']}  {d['name'] or '?'}  rssi {d['rssi'] if d['rssi'] is not None else '?'}"
            for d in found
        )
    return emit(args, {"devices": found, "timeout_s": args.timeout}, text)
