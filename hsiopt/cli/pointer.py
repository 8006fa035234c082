"""``hsiopt pointer ...``: armband → pointer events (clicks, scrolls, moves), from a recording or a demo."""

from __future__ import annotations

import argparse

from hsiopt.cli._common import (
    add_command_group,
    add_json_flag,
    arg_type,
    emit,
    finite_float,
    nonnegative_float,
    nonnegative_int,
    positive_at_most,
)
from hsiopt.config import defaults


def _replay_speed(text: str):
    """``pointer replay --speed``: x real time, in the range of ``hs.defaults``."""
    from numbers import Real

    from hsiopt._validation import Interval

    return arg_type(Interval(Real, "limits.min_replay_speed", "limits.max_replay_speed"))(text)


def _add_decoder_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--r-arm", type=positive_at_most(100.0, " m"), default=0.6,
                        help="armband-to-fingertip distance, m (0.6)")
    parser.add_argument("--center", choices=("first", "zero"), default="first",
                        help="neutral pointing direction: the first IMU sample's (default) or "
                             "yaw = pitch = 0")
    parser.add_argument("--flip-x", action="store_true",
                        help="mirror the horizontal axis (band worn the other way round)")
    parser.add_argument("--flip-y", action="store_true", help="mirror the vertical axis")
    parser.add_argument("--orientation-noise", type=positive_at_most(180.0, " degrees"),
                        default=1.0, metavar="DEG",
                        help="orientation noise std of the Kalman model, degrees (1)")
    parser.add_argument("--gyro-noise", type=positive_at_most(1e5, " deg/s"), default=1.0, metavar="DPS",
                        help="gyro noise std of the Kalman model, deg/s (1)")
    parser.add_argument("--onset", type=positive_at_most(3600.0, " s"), default=0.4, metavar="S",
                        help="seconds a gesture must persist to fire (0.4)")
    parser.add_argument("--release", type=positive_at_most(3600.0, " s"), default=0.4, metavar="S",
                        help="seconds without the gesture before it can fire again (0.4)")
    parser.add_argument("--threshold", type=finite_float, default=None,
                        help="posterior below which a frame counts as rest (none)")


def register(subparsers) -> None:
    sub = add_command_group(
        subparsers, "pointer",
        help="armband to pointer events: decode a recording, or run the synthetic demo",
        description=(
            "Intention decoder: EMG features -> HMM gestures -> clicks/scrolls (fist = left click, "
            "spread = right click, wave up/down = scroll up/down) and IMU -> Kalman filter -> "
            "pointer moves, as one time-ordered event stream."
        ),
    )

    decode = sub.add_parser(
        "decode",
        help="pointer events from a recording with a trained gesture model",
        description=(
            "Replays RECORDING (an 'hsiopt myo record' prefix, one of its files, or a plain EMG "
            "CSV) as fast as possible through the decoder. --json prints {\"events\": [{\"t\", "
            "\"kind\", \"x\", \"y\", \"button\", \"step\", \"gesture\"}, ...], \"summary\", ...}; "
            "x, y are metres of fingertip travel from the neutral direction (null before the "
            "first IMU sample)."
        ),
    )
    decode.add_argument("model", metavar="MODEL.json", help="model written by 'hsiopt gestures train'")
    decode.add_argument("recording", metavar="RECORDING_PREFIX", help="recording to decode")
    _add_decoder_options(decode)
    decode.add_argument("--no-moves", action="store_true",
                        help="leave move events out of the output (clicks and scrolls only)")
    decode.add_argument("--min-move", type=nonnegative_float, default=0.0, metavar="M",
                        help="emit a move only after the pointer moved this far, m (0: every IMU sample)")
    add_json_flag(decode)
    decode.set_defaults(handler=run_decode, command_path="pointer decode")

    replay = sub.add_parser(
        "replay",
        help="stream pointer events from a recording at real speed (one line per event)",
        description=(
            "Plays RECORDING at --speed times real time through the live decoder and prints each "
            "event as soon as it is final: a text line, or with --jsonl one JSON object per line "
            "(the PointerEvent fields), for piping into a GUI."
        ),
    )
    replay.add_argument("model", metavar="MODEL.json", help="model written by 'hsiopt gestures train'")
    replay.add_argument("recording", metavar="RECORDING_PREFIX", help="recording to play")
    _add_decoder_options(replay)
    replay.add_argument("--speed", type=_replay_speed, default=1.0,
                        help=f"playback speed relative to real time, "
                             f"{defaults['limits.min_replay_speed']:g} .. "
                             f"{defaults['limits.max_replay_speed']:g} (1.0); the replay may last "
                             f"at most {defaults['limits.max_replay_wall_seconds']:g} s of "
                             "wall-clock time")
    replay.add_argument("--no-moves", action="store_true", help="print clicks and scrolls only")
    replay.add_argument("--min-move", type=nonnegative_float, default=0.0, metavar="M",
                        help="emit a move only after the pointer moved this far, m (0)")
    replay.add_argument("--jsonl", action="store_true", help="one JSON object per event and line")
    replay.set_defaults(handler=run_replay, command_path="pointer replay")

    demo = sub.add_parser(
        "demo",
        help="synthetic armband tracing a pentagon: events summary and tracking error",
        description=(
            "Calibrates the gesture HMM on a synthetic 1-minute protocol, then decodes a synthetic "
            "user who traces a pentagon (noisy IMU) while making random gestures."
        ),
    )
    demo.add_argument("--seconds", type=positive_at_most(86400.0, " s"), default=30.0,
                      help="length of the live session, s (30)")
    demo.add_argument("--seed", type=nonnegative_int, default=0, help="random seed (0)")
    demo.add_argument("--radius", type=positive_at_most(10.0, " m"), default=0.15,
                      help="pentagon circumradius, m (0.15)")
    demo.add_argument("--speed", type=positive_at_most(100.0, " m/s"), default=0.2,
                      help="tracing speed, m/s (0.2)")
    demo.add_argument("--save", metavar="DIR", default=None,
                      help="also write DIR/model.json and the live session as recording DIR/live "
                           "(replay it with 'hsiopt pointer decode DIR/model.json DIR/live')")
    add_json_flag(demo)
    demo.set_defaults(handler=run_demo, command_path="pointer demo",
                      option_names={"save_dir": "--save"})


def _format_event(e) -> str:
    what = {"click": f"{e.button} click", "scroll": "scroll up" if e.step > 0 else "scroll down"}
    return f"{e.t:8.3f} s  {what.get(e.kind, e.kind):12s} at ({e.x:+.3f}, {e.y:+.3f})  [{e.gesture}]"


def _load_inputs(args: argparse.Namespace, speed):
    """Model, replay source, arm decoder and event mapper from the shared options."""
    from hsiopt.errors import InputError
    from hsiopt.myo.events import GestureEventMapper
    from hsiopt.myo.gestures import load_model
    from hsiopt.myo.kalman import ArmDecoder, PointerMapping
    from hsiopt.myo.replay import ReplaySource

    if args.threshold is not None and not (0.0 <= args.threshold <= 1.0):
        raise InputError(f"--threshold must be in [0, 1], got {args.threshold}")
    model = load_model(args.model)
    if speed is None:
        source = ReplaySource(args.recording, speed=None, emg_block=40, imu_block=10,
                              rate=model.settings.rate)
    else:
        source = ReplaySource(args.recording, speed=speed, rate=model.settings.rate)
    recording = source.recording
    longest = defaults["limits.max_replay_wall_seconds"]
    if speed is not None and recording.duration / speed > longest:
        raise InputError(
            f"--speed {speed:g}: replaying {recording.duration:.4g} s would take "
            f"{recording.duration / speed:.3g} s, more than {longest:g} s; use "
            f"--speed >= {recording.duration / longest:.3g}")
    if len(recording.emg) < model.settings.window_samples:
        raise InputError(
            f"{args.recording}: too short: {len(recording.emg)} EMG samples, one "
            f"{model.settings.window_s:g} s window needs {model.settings.window_samples}"
        )
    arm = ArmDecoder(
        r_arm=args.r_arm,
        sample_period=1.0 / recording.imu_rate,
        orientation_noise_deg=args.orientation_noise,
        gyro_noise_dps=args.gyro_noise,
        center="first" if args.center == "first" else None,
        mapping=PointerMapping(gain=(-1.0 if args.flip_x else 1.0, -1.0 if args.flip_y else 1.0)),
    )
    mapper = GestureEventMapper.from_seconds(args.onset, args.release, 1.0 / model.settings.shift_s)
    return model, source, arm, mapper


def run_decode(args: argparse.Namespace) -> int:
    from hsiopt.myo.pipeline import decode_session
    from hsiopt.myo.scoring import summarize_events

    model, source, arm, mapper = _load_inputs(args, speed=None)
    recording = source.recording
    session = decode_session(source, model, arm=arm, mapper=mapper, threshold=args.threshold,
                             min_move=args.min_move)
    events = session.events
    summary = summarize_events(events)
    shown = [e for e in events if not (args.no_moves and e.kind == "move")]
    payload = {
        "recording": str(args.recording),
        "duration_s": recording.duration,
        "emg_samples": len(recording.emg),
        "imu_samples": len(recording.imu),
        "frames": len(session.frames),
        "imu_unusable_samples": arm.invalid_samples,
        "imu_gaps_bridged": arm.gaps,
        "summary": summary,
        "decoder": {**arm.config(), **mapper.config(), "threshold": args.threshold},
        "events": [e.to_dict() for e in shown],
    }
    lines = [
        f"{recording.duration:.1f} s: {len(recording.emg)} EMG samples, {len(recording.imu)} IMU samples, "
        f"{len(session.frames)} gesture frames",
        "events: " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in summary.items()),
    ]
    if len(recording.imu) == 0:
        lines.append("no IMU in this recording: clicks and scrolls carry no position")
    if arm.invalid_samples or arm.gaps:
        lines.append(f"IMU: {arm.invalid_samples} unusable samples skipped, {arm.gaps} gaps bridged")
    lines += [_format_event(e) for e in events if e.kind != "move"]
    return emit(args, payload, "\n".join(lines))


def run_replay(args: argparse.Namespace) -> int:
    import sys

    from hsiopt.io import dumps_json
    from hsiopt.myo.intention import IntentionDecoder

    model, source, arm, mapper = _load_inputs(args, speed=args.speed)
    decoder = IntentionDecoder(model, arm=arm, mapper=mapper, threshold=args.threshold,
                               min_move=args.min_move)
    for event in decoder.run(source):
        if args.no_moves and event.kind == "move":
            continue
        if args.jsonl:
            sys.stdout.write(dumps_json(event.to_dict()) + "\n")
        elif event.kind == "move":
            sys.stdout.write(f"{event.t:8.3f} s  move         to ({event.x:+.3f}, {event.y:+.3f})\n")
        else:
            sys.stdout.write(_format_event(event) + "\n")
        sys.stdout.flush()
    return 0


def run_demo(args: argparse.Namespace) -> int:
    from hsiopt.myo.pointer_demo import tracing_demo

    result = tracing_demo(args.seconds, args.seed, radius=args.radius, speed=args.speed,
                          save_dir=args.save)
    tr, gm, ev = result["tracking"], result["gesture_match"], result["events"]
    lines = [
        f"synthetic user, {result['seconds']:g} s, tracing a pentagon of radius {tr['radius_m']:g} m "
        f"(seed {result['seed']})",
        f"pointer tracking: RMS error {1000 * tr['rms_error_m']:.1f} mm "
        f"({100 * tr['rms_error_relative']:.1f} % of the radius; raw orientation "
        f"{1000 * tr['raw_rms_error_m']:.1f} mm), max {1000 * tr['max_error_m']:.1f} mm",
        f"gestures: {gm['detected']}/{gm['gestures']} detected, {gm['spurious']} spurious, "
        f"mean latency {gm['mean_latency_s']:.2f} s",
        "events: " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in ev.items()),
    ]
    if result["saved"]:
        lines.append(f"saved {result['saved']['model']} and recording {result['saved']['recording']}")
    return emit(args, result, "\n".join(lines))
