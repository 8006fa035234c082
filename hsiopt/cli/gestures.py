"""``hsiopt gestures ...``: train the 5-gesture HMM from a calibration recording, decode a stream,
synthesize EMG to try both without an armband."""

from __future__ import annotations

import argparse

from hsiopt.cli._common import (
    add_command_group,
    add_json_flag,
    check_output_path,
    emit,
    finite_float,
    nonnegative_int,
    positive_at_most,
    positive_float,
    sample_rate,
)

GESTURE_NAMES = ("fist", "spread", "wave_up", "wave_down", "rest")  # = hsiopt.myo.samples.GESTURES


def _start_value(text: str):
    """argparse type: 'auto' or a finite number of seconds."""
    if text.strip().lower() == "auto":
        return "auto"
    return finite_float(text)


def register(subparsers) -> None:
    sub = add_command_group(
        subparsers, "gestures",
        help="EMG gesture HMM: train from a calibration recording, decode, synthesize test data",
        description=(
            "Five-gesture HMM (fist, spread, wave_up, wave_down, rest) on EMG window features. "
            "Try it without a band: 'hsiopt gestures synth calib.csv --calibration', "
            "'hsiopt gestures train calib.csv -o model.json', "
            "'hsiopt gestures synth live.csv --seed 2', 'hsiopt gestures decode model.json live.csv'."
        ),
    )

    train = sub.add_parser(
        "train",
        help="train a gesture model from a calibration or a labelled recording",
        description=(
            "Labels come from the recording's label column (--labels, --label-map; found "
            "automatically when the reader knows the column) or else from the calibration "
            "protocol (the paper's: the gestures in --order, --gesture-seconds each, cycling, "
            "from --start). Every setting left 'auto' (covariance, shrinkage, self-transition, "
            "emission weight, Baum-Welch) is chosen on held-out repetitions of the calibration; "
            "--json reports the candidates' held-out scores. --paper trains the paper's decoder "
            "as described (mean/std, diagonal, 1 s / 0.2 s, Baum-Welch always, untempered)."
        ),
    )
    train.add_argument("calibration", metavar="CALIB.csv",
                       help="hsiopt recording (prefix or one of its files) or another tool's EMG CSV")
    train.add_argument("-o", "--output", required=True, metavar="MODEL.json",
                       help="where to write the model (JSON)")
    _add_label_options(train)
    _add_model_options(train)
    add_json_flag(train)
    train.set_defaults(handler=run_train, command_path="gestures train")

    evaluate = sub.add_parser(
        "evaluate",
        help="cross-validate the decoder on labelled recordings (beside an LDA baseline)",
        description=(
            "Folds by repetition (fold k holds the k-th repetition of every gesture) or by file; "
            "the decoder is trained on the rest (its own model selection nested inside) and "
            "decodes each held-out stretch as a live stream. Prints per-fold accuracy, balanced "
            "accuracy and the same-fold accuracy of scikit-learn's LDA on per-window "
            "log-variance (0.5 s / 0.1 s) and of the per-window classifier, and the confusion "
            "matrix. --json prints {\"gestures\", \"folds\": [{\"fold\", \"n_frames\", "
            "\"accuracy\", \"balanced_accuracy\", \"lda_accuracy\", "
            "\"per_window_accuracy\"}], \"mean\": {...}, \"confusion\"} (rows: true gesture)."
        ),
    )
    evaluate.add_argument("recordings", metavar="REC.csv", nargs="+",
                          help="labelled recordings or calibration files")
    evaluate.add_argument("--folds", choices=("auto", "repetition", "file"), default="auto",
                          help="fold by repetition or by file (auto: file if several files)")
    _add_label_options(evaluate)
    _add_model_options(evaluate)
    add_json_flag(evaluate)
    evaluate.set_defaults(handler=run_evaluate, command_path="gestures evaluate")

    decode = sub.add_parser(
        "decode",
        help="decode gestures from an EMG recording with a trained model",
        description=(
            "Runs the online decoder (window features, forward recursion one frame at a time). "
            "With --json prints {\"gestures\": [...], \"frames\": [{\"t\", \"gesture\", "
            "\"posterior\"}, ...]}; t is the end of the window in s from the first sample, "
            "posterior is in the order of \"gestures\"."
        ),
    )
    decode.add_argument("model", metavar="MODEL.json", help="model written by 'gestures train'")
    decode.add_argument("stream", metavar="STREAM.csv",
                        help="hsiopt recording (prefix or _emg.csv) or a plain 8-column EMG CSV")
    decode.add_argument("--threshold", type=float, default=None,
                        help="report rest when the largest posterior is below this (0..1)")
    add_json_flag(decode)
    decode.set_defaults(handler=run_decode, command_path="gestures decode")

    synth = sub.add_parser(
        "synth",
        help="write synthetic armband EMG (calibration protocol or random gestures) as CSV",
        description=(
            "Writes hsiopt's EMG CSV (header t,emg0..emg7; 200 Hz int8) from the seeded synthetic "
            "armband. --calibration follows the paper's protocol (gestures in fixed order, "
            "--gesture-seconds each); otherwise random gestures held 2-6 s. The session (electrode "
            "patterns, gains) is drawn from --session-seed, so a calibration and a live file with "
            "the same --session-seed come from one sitting."
        ),
    )
    synth.add_argument("output", metavar="OUT.csv", help="CSV file to write")
    synth.add_argument("--seconds", type=positive_at_most(36000.0, " s"), default=60.0,
                       help="length, s (60; at most 10 h)")
    synth.add_argument("--calibration", action="store_true",
                       help="follow the calibration protocol instead of random gestures")
    synth.add_argument("--gesture-seconds", type=positive_float, default=3.0,
                       help="seconds per gesture with --calibration (3)")
    synth.add_argument("--order", default=",".join(GESTURE_NAMES),
                       help="gesture order with --calibration")
    synth.add_argument("--seed", type=nonnegative_int, default=0, help="noise and schedule seed (0)")
    synth.add_argument("--session-seed", type=nonnegative_int, default=0,
                       help="session seed: electrode patterns, gains, offsets (0)")
    synth.add_argument("--rotation", type=int, default=0,
                       help="rotate the band by this many electrodes (0)")
    synth.add_argument("--truth", metavar="TRUTH.json", default=None,
                       help="also write the ground truth as JSON: the schedule and the true segments (s)")
    synth.add_argument("--overwrite", action="store_true",
                       help="replace existing OUT.csv / TRUTH.json files")
    add_json_flag(synth)
    synth.set_defaults(handler=run_synth, command_path="gestures synth")


def _auto_probability(low: float, high: float, name: str):
    def parse(text: str):
        if text.strip().lower() == "auto":
            return "auto"
        value = finite_float(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{name} must be 'auto' or in [{low:g}, {high:g}]")
        return value
    return parse


def _shrinkage(text: str):
    if text.strip().lower() in ("auto", "ledoit_wolf", "oas"):
        return text.strip().lower()
    value = finite_float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError("shrinkage must be auto, ledoit_wolf, oas or in [0, 1]")
    return value


def _rest_gate(text: str):
    word = text.strip().lower()
    if word in ("auto", "off"):
        return word
    value = finite_float(text)
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError("rest gate must be auto, off or a quantile in (0, 1)")
    return value


def _add_label_options(parser) -> None:
    parser.add_argument("--labels", metavar="COLUMN", default=None,
                        help="train from this label column (a header name or a 1-based column "
                             "number; 'auto': the column the reader takes for a label)")
    parser.add_argument("--label-map", metavar="MAP", default=None,
                        help="file label -> gesture, e.g. 7=fist,3=spread,2=wave_up,"
                             "1=wave_down,0=rest (unmapped labels are left out; default "
                             "0..4 = fist,spread,wave_up,wave_down,rest)")
    parser.add_argument("--rate", type=sample_rate, default=200.0, help="EMG rate, Hz (200)")
    parser.add_argument("--gesture-seconds", type=positive_float, default=3.0,
                        help="protocol: seconds per gesture (3)")
    parser.add_argument("--order", default=",".join(GESTURE_NAMES),
                        help="protocol: comma-separated gesture order of the recording "
                             "(default fist,spread,wave_up,wave_down,rest)")
    parser.add_argument("--start", type=_start_value, default=0.0,
                        help="protocol: time of the first cue, s after the first sample (0; "
                             "negative if the recording began later), or 'auto' (from the EMG)")


def _add_model_options(parser) -> None:
    parser.add_argument("--paper", action="store_true",
                        help="the paper's decoder: mean_std features, diagonal covariance, 1 s / "
                             "0.2 s windows, Baum-Welch always, untempered forward recursion")
    parser.add_argument("--features", default=None,
                        help="feature set: auto (default: log-variance over the whole window "
                             "or its last 0.4/0.3/0.2 s, chosen on held-out repetitions), "
                             "logvar, mean_std (the paper's), mav, rms, wl, mav_wl, logvar_wl, "
                             "or a '+'-list of mean,std,var,mav,rms,wl,logvar,... each "
                             "optionally @SECONDS (over the window's last SECONDS: logvar@0.3)")
    parser.add_argument("--covariance", choices=("auto", "tied", "full", "diag"), default=None,
                        help="emission covariance (auto: tied or diag, chosen on held-out "
                             "repetitions; full only when given)")
    parser.add_argument("--shrinkage", type=_shrinkage, default=None,
                        help="auto (default), ledoit_wolf, oas, or a fixed weight in [0, 1]")
    parser.add_argument("--window", type=positive_float, default=None,
                        help="window length, s (0.5; the paper's is 1)")
    parser.add_argument("--shift", type=positive_float, default=None,
                        help="window shift, s (0.1; the paper's is 0.2)")
    parser.add_argument("--self-transition", type=_auto_probability(0.2, 0.999999, "it"),
                        default=None,
                        help="probability of keeping the gesture from one frame to the next "
                             "(auto; 0.2 = no smoothing, the per-window classifier)")
    parser.add_argument("--emission-weight", type=_auto_probability(1e-6, 1.0, "it"),
                        default=None, help="exponent on the emission likelihood (auto; 1 = "
                                           "textbook HMM)")
    parser.add_argument("--baum-welch", choices=("auto", "always", "never"), default=None,
                        help="Baum-Welch refinement (auto: where it helps the held-out folds)")
    parser.add_argument("--iterations", type=nonnegative_int, default=None,
                        help="maximum Baum-Welch iterations (10)")
    parser.add_argument("--rest-gate", type=_rest_gate, default=None,
                        help="decode a frame as rest when every feature is below this quantile "
                             "of the calibration's rest frames (0.9, ours), off, or auto "
                             "(on or off, chosen on held-out repetitions)")


_MODEL_OPTIONS = ("features", "covariance", "shrinkage", "window", "shift", "self_transition",
                  "emission_weight", "baum_welch", "iterations", "rest_gate")


def _model_factory(args):
    """A function returning an untrained GestureHMM for the command's options."""
    from hsiopt.errors import InputError
    from hsiopt.myo.gestures import GestureHMM

    if args.paper:
        given = [name for name in _MODEL_OPTIONS if getattr(args, name) is not None]
        if given:
            raise InputError(f"--paper fixes the decoder; drop --{given[0].replace('_', '-')}")
        GestureHMM.paper(rate=args.rate)
        return lambda: GestureHMM.paper(rate=args.rate)
    bw = {"auto": "auto", "always": True, "never": False, None: "auto"}[args.baum_welch]
    kwargs = dict(features=args.features or "auto", window_s=args.window or 0.5,
                  shift_s=args.shift or 0.1, rate=args.rate,
                  covariance_type=args.covariance or "auto",
                  shrinkage="auto" if args.shrinkage is None else args.shrinkage,
                  self_transition=("auto" if args.self_transition is None
                                   else args.self_transition),
                  emission_weight=("auto" if args.emission_weight is None
                                   else args.emission_weight),
                  baum_welch=bw, n_iter=10 if args.iterations is None else args.iterations)
    if args.rest_gate is not None:
        kwargs["rest_gate"] = None if args.rest_gate == "off" else args.rest_gate
    GestureHMM(**kwargs)  # validate the options before any work
    return lambda: GestureHMM(**kwargs)


def recording_family(path: str) -> list[str]:
    """Every file that belongs to the recording named by ``path``, however it is spelled: the
    argument, an hsiopt prefix's _emg/_imu/_meta files, and Myo Connect's sibling IMU files."""
    import os

    from hsiopt.myo.recording_format import recording_paths, recording_prefix

    text = str(path)
    prefix = recording_prefix(text) or text
    out = [text] + [str(p) for p in recording_paths(prefix).values()]
    folder, name = os.path.split(text)
    if name.startswith("emg-"):
        stem = name[len("emg-"):]
        out += [os.path.join(folder, f"{kind}-{stem}") for kind in
                ("orientation", "accelerometer", "gyro", "orientationEuler")]
    return out


def _read_emg(path: str, rate: float):
    from hsiopt.errors import InputError
    from hsiopt.myo.recording import read_recording

    recording = read_recording(path, rate=rate)
    emg = recording.emg
    if len(emg) == 0:
        raise InputError(f"{path}: no EMG samples")
    return recording


def _repeated_sample_warning(recording, path: str) -> list[str]:
    """Say so when many consecutive samples are exact repeats (an up-sampled ~100 Hz stream)."""
    import numpy as np

    emg = recording.emg.emg
    if emg.shape[0] < 100:
        return []
    repeated = float(np.mean(np.all(emg[1:] == emg[:-1], axis=1)))
    if repeated < 0.2:
        return []
    return [f"{path}: {repeated:.0%} of the samples repeat the previous one exactly (an "
            "up-sampled stream?); the features are computed on them as they are"]


def _labels_for(args, recording, path: str, warnings_out: list[str], present=None):
    """(per-sample gesture states, column name) from the label column, or None: the protocol.

    ``--labels COLUMN`` names the column; ``--labels auto`` or a ``--label-map`` alone use the
    column the reader takes for a label. Without either, such a column is ignored with a warning
    that names it. ``present``: a set to collect the file's labels into, and then a mapped label
    need not occur in this file (``evaluate`` checks the map against all its files together, so a
    dataset of one file per gesture takes one map).
    """
    import numpy as np

    from hsiopt.errors import InputError
    from hsiopt.myo.gestures import map_labels, parse_label_map
    from hsiopt.myo.recording import read_labels

    emg_path = recording.paths.get("emg", path)
    n = len(recording.emg)
    column = args.labels
    auto = column is None or str(column).strip().lower() == "auto"
    found = read_labels(emg_path, None if auto else column, n)
    if auto:
        asked = column is not None or args.label_map is not None
        if found is None:
            if asked:
                raise InputError(f"{path}: no label column found (the reader knows columns named "
                                 "label, class, gesture, ...); name it with --labels COLUMN")
            return None
        if not asked:
            warnings_out.append(
                f"{path}: the label column {found[1]!r} is ignored: the labels come from the "
                "calibration protocol (pass --labels or --label-map to train from the column)")
            return None
    values, name = found
    labels_here = np.unique(values)
    if present is not None:
        present.update(int(v) for v in labels_here)
    mapping = parse_label_map(args.label_map, present=None if present is not None else labels_here)
    return map_labels(values, mapping), name


def _timing_warnings(recording, rate: float, path: str) -> list[str]:
    """Train and decode use the samples back to back at ``rate``: say so when the file's own
    time stamps disagree (lost samples, or a different rate)."""
    n = len(recording.emg)
    if n < 2:
        return []
    span = float(recording.emg.t[-1] - recording.emg.t[0])
    expected = span * rate + 1.0
    if abs(expected - n) <= max(0.1 * rate, 0.005 * n):
        return []
    effective = (n - 1) / span if span > 0 else float("inf")
    return [
        f"{path}: the time stamps span {span:.2f} s for {n} samples ({effective:.1f} Hz, "
        f"{len(recording.emg_gaps)} gaps): either ~{abs(round(expected - n))} samples "
        f"{'are missing' if expected > n else 'too many'} or the rate is not {rate:g} Hz; the "
        f"samples are used back to back at {rate:g} Hz, so times after a loss are shifted"
    ]


def run_train(args: argparse.Namespace) -> int:
    import warnings

    from hsiopt.errors import InputError
    from hsiopt.myo.gestures import parse_gesture_order

    order = [p.strip() for p in args.order.split(",") if p.strip()]
    parse_gesture_order(order)
    factory = _model_factory(args)
    check_output_path(args.output, recording_family(args.calibration), option="--output")
    recording = _read_emg(args.calibration, args.rate)
    check_output_path(args.output, [str(p) for p in recording.paths.values()], option="--output")
    notes: list[str] = []
    labelled = _labels_for(args, recording, args.calibration, notes)
    model = factory()
    if labelled is None:
        seconds = len(recording.emg) / args.rate
        needed = (0.0 if args.start == "auto" else args.start) + len(order) * args.gesture_seconds
        if seconds < needed:
            raise InputError(
                f"{args.calibration}: calibration too short: {len(recording.emg)} samples = "
                f"{seconds:.1f} s at {args.rate:g} Hz; one protocol cycle ({len(order)} "
                f"gestures x {args.gesture_seconds:g} s, from --start) needs {needed:g} s "
                "(the protocol is 60 s)")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model.fit_calibration(recording.emg.emg, order=order,
                                  gesture_seconds=args.gesture_seconds, start_s=args.start)
        source = "protocol"
    else:
        states, column = labelled
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model.fit_labelled(recording.emg.emg, states)
        source = f"label column {column!r}"
    model.save(args.output)
    info = model.training_
    info["warnings"] = (list(info["warnings"]) + notes
                        + _timing_warnings(recording, args.rate, args.calibration)
                        + _repeated_sample_warning(recording, args.calibration))
    selection = info.get("selection", {})
    payload = {
        "model": args.output,
        "gestures": list(GESTURE_NAMES),
        "labels_from": source,
        "paper": bool(args.paper),
        "features": model.settings.features,
        "window_s": model.settings.window_s,
        "shift_s": model.settings.shift_s,
        "covariance_type": model.covariance_type,
        "shrinkage": model.shrinkage,
        "shrinkage_intensity": info.get("shrinkage_intensity"),
        "self_transition": model.self_transition,
        "emission_weight": model.emission_weight,
        "duration_s": recording.duration,
        "start_s": info.get("start_s"),
        "frames": info["n_frames"],
        "labelled_frames": info["labelled_per_gesture"],
        "supervised_window_accuracy": info["init_window_accuracy"],
        "baum_welch_used": info["baum_welch_used"],
        "baum_welch_iterations": info["baum_welch_iterations"],
        "selection": {
            "folds": selection.get("folds", 0),
            "scheme": selection.get("scheme"),
            "rule": selection.get("rule"),
            "heldout_frames": selection.get("heldout_frames"),
            "chosen": selection.get("chosen"),
            "heldout_accuracy": selection.get("heldout_accuracy"),
            "heldout_spurious_onsets": selection.get("heldout_spurious_onsets"),
            "per_window_heldout_accuracy": selection.get("per_window_heldout_accuracy"),
            "candidates": selection.get("candidates", []),
        },
        "warnings": info["warnings"],
    }
    where = (f"protocol start {info['start_s']:.2f} s" if source == "protocol"
             else f"labels from {source}")
    text = (
        f"trained {args.output}: {model.settings.features} features, "
        f"{model.settings.window_s:g} s / {model.settings.shift_s:g} s, {where}, "
        f"{info['n_frames']} frames "
        f"({', '.join(f'{k} {v}' for k, v in info['labelled_per_gesture'].items())} labelled)\n"
        "chosen: "
        + (f"{model.settings.features} of {len(model.feature_candidates)} feature sets, "
           if len(model.feature_candidates) > 1 else "")
        + f"{model.covariance_type} covariance"
        + (f" (shrinkage {model.shrinkage})" if model.covariance_type != "diag" else "")
        + f", self-transition {model.self_transition:g}, emission weight "
        f"{model.emission_weight:g}, "
        + (f"rest gate at the rest frames' {model.rest_gate:g} quantile"
           if model.rest_gate is not None else "no rest gate")
        + f", Baum-Welch {'used' if info['baum_welch_used'] else 'not used'}"
    )
    if selection.get("heldout_accuracy") is not None:
        text += (f"\nheld-out accuracy {selection['heldout_accuracy']:.3f} "
                 f"(per-window classifier {selection['per_window_heldout_accuracy']:.3f}; "
                 f"{selection['scheme']}; {len(selection['candidates'])} candidates)")
    for message in info["warnings"]:
        text += f"\nwarning: {message}"
    return emit(args, payload, text)


def run_evaluate(args: argparse.Namespace) -> int:
    import sys
    import warnings

    from hsiopt.myo.gesture_evaluation import (
        cross_validate,
        paired_difference,
        protocol_sample_labels,
    )
    from hsiopt.myo.gestures import parse_gesture_order, parse_label_map
    from hsiopt.myo.samples import GESTURES

    order = parse_gesture_order([p.strip() for p in args.order.split(",") if p.strip()])
    factory = _model_factory(args)
    emgs, labels, notes = [], [], []
    present: set[int] = set()
    labelled_files = 0
    for path in args.recordings:
        recording = _read_emg(path, args.rate)
        found = _labels_for(args, recording, path, notes, present)
        labelled_files += found is not None
        if found is None:
            start = args.start
            if start == "auto":
                start = factory().estimate_start(recording.emg.emg, [GESTURES[k] for k in order],
                                                 args.gesture_seconds)
            states = protocol_sample_labels(len(recording.emg), args.rate, order,
                                            args.gesture_seconds, start)
        else:
            states = found[0]
        emgs.append(recording.emg.emg)
        labels.append(states)
        notes += _repeated_sample_warning(recording, path)
    if labelled_files:
        parse_label_map(args.label_map, present=present)  # every mapped label occurs somewhere
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = cross_validate(emgs, labels, factory, folds=args.folds)
    keys = ("fold", "n_frames", "accuracy", "balanced_accuracy", "lda_accuracy",
            "per_window_accuracy")
    payload = {"gestures": result["gestures"],
               "folds": [{k: row[k] for k in keys} for row in result["folds"]],
               "mean": {k: result["mean"][k] for k in keys[2:]},
               "confusion": result["confusion"]}
    for message in notes:
        print(f"warning: {message}", file=sys.stderr)

    def fmt(v):
        return "  -  " if v is None else f"{v:.3f}"

    lines = [f"{result['scheme']}; decoder: {'the paper' if args.paper else 'hsiopt default'}",
             "fold  frames  accuracy  balanced  LDA    per-window"]
    for row in result["folds"]:
        lines.append(f"{row['fold']:4d}  {row['n_frames']:6d}  {fmt(row['accuracy'])}     "
                     f"{fmt(row['balanced_accuracy'])}     {fmt(row['lda_accuracy'])}  "
                     f"{fmt(row['per_window_accuracy'])}")
    m = result["mean"]
    lines.append(f"mean          {fmt(m['accuracy'])}     {fmt(m['balanced_accuracy'])}     "
                 f"{fmt(m['lda_accuracy'])}  {fmt(m['per_window_accuracy'])}")
    with_lda = [r for r in result["folds"] if r["lda_accuracy"] is not None]
    if with_lda:
        d = paired_difference([r["accuracy"] for r in with_lda],
                              [r["lda_accuracy"] for r in with_lda])
        se = "" if d["se"] is None else f", standard error {d['se']:.3f} over folds"
        lines.append(f"decoder - LDA: {d['mean']:+.3f} (mean of {len(with_lda)} folds{se}; "
                     f"above in {d['above']}, level in {d['level']}, below in {d['below']})")
    lines.append("confusion (rows: true " + ", ".join(result["gestures"]) + "):")
    lines += ["  " + " ".join(f"{c:6d}" for c in row) for row in result["confusion"]]
    return emit(args, payload, "\n".join(lines))


def run_decode(args: argparse.Namespace) -> int:
    from hsiopt.errors import InputError
    from hsiopt.myo.gestures import GestureDecoder, load_model
    from hsiopt.myo.samples import GESTURES

    if args.threshold is not None and not (0.0 <= args.threshold <= 1.0):
        raise InputError(f"--threshold must be in [0, 1], got {args.threshold}")
    model = load_model(args.model)
    recording = _read_emg(args.stream, model.settings.rate)
    decoder = GestureDecoder(model, threshold=args.threshold)
    n = len(recording.emg)
    if model.settings.n_frames(n) == 0:
        raise InputError(
            f"{args.stream}: too short: {n} samples, one {model.settings.window_s:g} s window "
            f"needs {model.settings.window_samples}"
        )
    frames = decoder.push(recording.emg.emg)
    payload = {
        "gestures": list(GESTURES),
        "features": model.settings.features,
        "frames": [{"t": round(t, 6), "gesture": GESTURES[k],
                    "posterior": [round(float(p), 6) for p in post]}
                   for t, k, post in frames],
    }
    # text: one line per run of the same gesture
    timing = _timing_warnings(recording, model.settings.rate, args.stream)
    if decoder.n_uninformative:
        timing.append(f"{decoder.n_uninformative} frames are impossible under every gesture "
                      "(far outside the calibration: another armband, a saturated electrode?); "
                      "they carry no evidence and their posterior is the prediction from before")
    if timing:
        payload["warnings"] = timing
    lines = [f"{len(frames)} frames, {n / model.settings.rate:.1f} s"]
    lines += [f"warning: {message}" for message in timing]
    start = 0
    for i in range(1, len(frames) + 1):
        if i == len(frames) or frames[i][1] != frames[start][1]:
            t0 = frames[start][0]
            t1 = frames[i - 1][0]
            lines.append(f"{t0:8.1f} - {t1:8.1f} s  {GESTURES[frames[start][1]]}")
            start = i
    return emit(args, payload, "\n".join(lines))


def run_synth(args: argparse.Namespace) -> int:
    import csv
    import os

    import numpy as np

    from hsiopt.errors import InputError
    from hsiopt.myo.gestures import parse_gesture_order
    from hsiopt.myo.recording import EMG_COLUMNS
    from hsiopt.myo.samples import GESTURES
    from hsiopt.myo.synthetic import (
        calibration_schedule,
        random_schedule,
        random_session,
        synthesize_emg,
    )

    check_output_path(args.output, option="OUT.csv")
    if args.truth:
        check_output_path(args.truth, [args.output], option="--truth")
        if os.path.abspath(args.truth) == os.path.abspath(args.output):
            raise InputError(f"--truth {args.truth!r} is OUT.csv; choose another file")
    if not args.overwrite:
        for path, option in ((args.output, "OUT.csv"), (args.truth, "--truth")):
            if path is not None and os.path.lexists(path):
                raise InputError(f"{option} {path!r} exists: choose another name or pass "
                                 "--overwrite")
    if args.calibration:
        order = [GESTURES[k] for k in parse_gesture_order(args.order)]
        schedule = calibration_schedule(order, args.gesture_seconds, args.seconds)
    else:
        schedule = random_schedule(args.seconds, np.random.default_rng([args.seed, 1]))
    session = random_session(args.session_seed, rotation=args.rotation)
    t, emg, labels = synthesize_emg(schedule, np.random.default_rng([args.seed, 2]),
                                    session=session)
    from hsiopt.io import atomic_write, write_json_atomic

    with atomic_write(args.output, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(EMG_COLUMNS)
        for ti, row in zip(t, emg.tolist()):
            writer.writerow([f"{ti:.6f}", *row])
    segments = []
    change = np.flatnonzero(np.diff(labels)) + 1
    bounds = np.concatenate([[0], change, [labels.size]])
    for a, b in zip(bounds[:-1], bounds[1:]):
        segments.append({"gesture": GESTURES[labels[a]], "start": float(t[a]),
                         "end": float(b / 200.0)})
    if args.truth:
        truth = {"format": "hsiopt-gesture-truth", "format_version": 1, "rate_hz": 200.0,
                 "gestures": list(GESTURES), "schedule": [list(s) for s in schedule],
                 "segments": segments}
        write_json_atomic(args.truth, truth)
    payload = {"output": args.output, "samples": int(t.size), "seconds": float(t.size / 200.0),
               "calibration": bool(args.calibration), "seed": args.seed,
               "session_seed": args.session_seed, "rotation": session.rotation,
               "truth": args.truth, "segments": len(segments)}
    text = (f"wrote {args.output}: {t.size} samples ({t.size / 200.0:.1f} s, 200 Hz), "
            f"{'calibration protocol' if args.calibration else 'random gestures'}, "
            f"{len(segments)} segments")
    return emit(args, payload, text)
