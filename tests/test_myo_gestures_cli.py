"""``hsiopt gestures synth/train/decode``: JSON contract, accuracy end to end, one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hsiopt.cli import main
from hsiopt.myo.samples import GESTURES


def run(capsys, *argv):
    try:
        status = main(list(argv))
    except SystemExit as exc:  # argparse usage errors
        status = exc.code
    out, err = capsys.readouterr()
    return status, out, err


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("gestures_cli")
    calib, live, model = root / "calib.csv", root / "live.csv", root / "model.json"
    truth = root / "truth.json"
    assert main(["gestures", "synth", str(calib), "--calibration", "--seed", "1",
                 "--session-seed", "5"]) == 0
    assert main(["gestures", "synth", str(live), "--seconds", "40", "--seed", "2",
                 "--session-seed", "5", "--truth", str(truth)]) == 0
    assert main(["gestures", "train", str(calib), "-o", str(model)]) == 0
    return {"root": root, "calib": calib, "live": live, "model": model, "truth": truth}


def test_synth_writes_hsiopt_emg_csv(files, capsys):
    lines = files["live"].read_text().splitlines()
    assert lines[0] == "t,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7"
    assert len(lines) == 1 + 40 * 200
    values = np.array([[int(v) for v in line.split(",")[1:]] for line in lines[1:50]])
    assert values.shape == (49, 8) and values.min() >= -128 and values.max() <= 127
    status, out, _ = run(capsys, "gestures", "synth", str(files["root"] / "x.csv"), "--seconds",
                         "2", "--json")
    assert status == 0 and json.loads(out)["samples"] == 400


def test_train_json(files, capsys):
    status, out, _ = run(capsys, "gestures", "train", str(files["calib"]), "-o",
                         str(files["root"] / "m2.json"), "--features", "mean_std", "--covariance",
                         "diag", "--window", "1", "--shift", "0.2", "--json")
    assert status == 0
    payload = json.loads(out)
    assert payload["gestures"] == list(GESTURES)
    assert payload["features"] == "mean_std"
    assert set(payload["labelled_frames"]) == set(GESTURES)
    saved = json.loads((files["root"] / "m2.json").read_text())
    assert saved["feature_settings"]["window_s"] == 1.0
    assert np.asarray(saved["means"]).shape == (5, 16)


def test_decode_json_contract_and_accuracy(files, capsys):
    status, out, _ = run(capsys, "gestures", "decode", str(files["model"]), str(files["live"]),
                         "--json")
    assert status == 0
    payload = json.loads(out)
    assert payload["gestures"] == list(GESTURES)
    frames = payload["frames"]
    assert len(frames) == (40 * 200 - 100) // 20 + 1  # 0.5 s windows every 0.1 s
    assert frames[0]["t"] == pytest.approx(0.5)
    assert all(set(f) == {"t", "gesture", "posterior"} for f in frames)
    for f in frames:
        assert f["gesture"] in GESTURES
        assert sum(f["posterior"]) == pytest.approx(1.0, abs=1e-5)
        assert GESTURES[int(np.argmax(f["posterior"]))] == f["gesture"]
    # against the truth file: gesture at the middle of each window
    segments = json.loads(files["truth"].read_text())["segments"]

    def truth_at(t):
        return next(s["gesture"] for s in segments if s["start"] <= t < s["end"])

    hits = [f["gesture"] == truth_at(f["t"] - 0.25) for f in frames]
    assert np.mean(hits) >= 0.85


def test_decode_text_lists_runs(files, capsys):
    status, out, _ = run(capsys, "gestures", "decode", str(files["model"]), str(files["live"]))
    assert status == 0
    assert out.splitlines()[0].startswith(f"{(40 * 200 - 100) // 20 + 1} frames")


def test_decode_plain_8_column_csv(files, capsys, tmp_path):
    rows = [line.split(",", 1)[1] for line in files["live"].read_text().splitlines()[1:1001]]
    plain = tmp_path / "plain.csv"
    plain.write_text("\n".join(rows) + "\n")
    status, out, _ = run(capsys, "gestures", "decode", str(files["model"]), str(plain), "--json")
    assert status == 0 and len(json.loads(out)["frames"]) == (1000 - 100) // 20 + 1


def one_line_error(capsys, *argv, match):
    status, out, err = run(capsys, *argv)
    assert status == 2, (out, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert match in err, err


def test_bad_input_is_one_line_exit_2(files, capsys, tmp_path):
    model, live = str(files["model"]), str(files["live"])
    one_line_error(capsys, "gestures", "decode", model, str(tmp_path / "nope.csv"), match="nope")
    one_line_error(capsys, "gestures", "decode", str(tmp_path / "nope.json"), live, match="nope")
    nan = tmp_path / "nan.csv"
    nan.write_text("1,2,3,4,5,6,7,8\n1,2,nan,4,5,6,7,8\n")
    one_line_error(capsys, "gestures", "decode", model, str(nan), match="line 2")
    cols = tmp_path / "cols.csv"
    cols.write_text("1,2,3,4,5,6,7\n")
    one_line_error(capsys, "gestures", "train", str(cols), "-o", str(tmp_path / "m.json"),
                   match="columns")
    short = tmp_path / "short.csv"
    short.write_text("1,2,3,4,5,6,7,8\n" * 50)
    one_line_error(capsys, "gestures", "decode", model, str(short), match="too short")
    one_line_error(capsys, "gestures", "train", str(short), "-o", str(tmp_path / "m.json"),
                   match="too short")
    one_line_error(capsys, "gestures", "train", str(files["calib"]), "-o",
                   str(tmp_path / "m.json"), "--order", "fist,spread,punch,wave_down,rest",
                   match="punch")
    one_line_error(capsys, "gestures", "train", str(files["calib"]), "-o",
                   str(tmp_path / "m.json"), "--features", "bogus", match="bogus")
    damaged = tmp_path / "damaged.json"
    damaged.write_text(files["model"].read_text()[:300])
    one_line_error(capsys, "gestures", "decode", str(damaged), live, match="invalid JSON")
    foreign = tmp_path / "foreign.json"
    foreign.write_text('{"format": "other", "format_version": 1}')
    one_line_error(capsys, "gestures", "decode", str(foreign), live, match="format")


def test_subprocess_error_and_help():
    result = subprocess.run([sys.executable, "-m", "hsiopt", "gestures", "decode", "missing.json",
                             "missing.csv"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert result.stderr.startswith("hsiopt gestures decode: error:")
    result = subprocess.run([sys.executable, "-m", "hsiopt", "gestures", "--help"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "train" in result.stdout and "decode" in result.stdout


def test_train_auto_start(files, capsys, tmp_path):
    # drop the first 1.3 s: the protocol's first cue is then 1.3 s before the first sample
    lines = files["calib"].read_text().splitlines()
    cut = tmp_path / "cut.csv"
    cut.write_text("\n".join([lines[0], *lines[1 + 260:]]) + "\n")
    status, out, _ = run(capsys, "gestures", "train", str(cut), "-o", str(tmp_path / "m.json"),
                         "--start", "auto", "--json")
    assert status == 0
    assert json.loads(out)["start_s"] == pytest.approx(-1.3, abs=0.15)
    one_line_error(capsys, "gestures", "train", str(cut), "-o", str(tmp_path / "m.json"),
                   "--start", "soon", match="not a number")


REAL = Path(__file__).parent / "fixtures" / "real" / "myo_readings_60186-1"
REAL_MAP = "7=fist,3=spread,2=wave_up,1=wave_down,0=rest"


@pytest.fixture(scope="module")
def real_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("real") / "real.txt"
    path.write_text("".join((REAL / f"{n}.txt").read_text() for n in ("7", "1", "2", "3")))
    return path


def test_train_from_label_column_and_warning_when_ignored(real_csv, capsys, tmp_path):
    status, out, _ = run(capsys, "gestures", "train", str(real_csv), "-o",
                         str(tmp_path / "p.json"), "--json")
    payload = json.loads(out)
    assert status == 0 and payload["labels_from"] == "protocol"
    assert any("label column 'column 9' is ignored" in w for w in payload["warnings"])
    status, out, _ = run(capsys, "gestures", "train", str(real_csv), "-o",
                         str(tmp_path / "l.json"), "--label-map", REAL_MAP, "--json")
    payload = json.loads(out)
    assert status == 0 and payload["labels_from"] == "label column 'column 9'"
    assert payload["selection"]["folds"] == 2 and payload["selection"]["candidates"]
    assert not payload["warnings"]


def test_evaluate_json_contract(real_csv, capsys):
    status, out, _ = run(capsys, "gestures", "evaluate", str(real_csv), "--label-map", REAL_MAP,
                         "--json")
    assert status == 0
    payload = json.loads(out)
    assert set(payload) == {"gestures", "folds", "mean", "confusion"}
    assert payload["gestures"] == list(GESTURES)
    for row in payload["folds"]:
        assert set(row) == {"fold", "n_frames", "accuracy", "balanced_accuracy", "lda_accuracy",
                            "per_window_accuracy"}
    assert set(payload["mean"]) == {"accuracy", "balanced_accuracy", "lda_accuracy",
                                    "per_window_accuracy"}
    assert np.asarray(payload["confusion"]).shape == (5, 5)
    assert np.asarray(payload["confusion"]).sum() == sum(r["n_frames"] for r in payload["folds"])


def test_evaluate_text_reports_the_difference_to_lda_fold_by_fold(real_csv, capsys):
    """The text output's "decoder - LDA" line is the folds' mean difference, its standard error
    over folds (statistics.stdev / sqrt(n)) and the fold counts, recomputed from --json."""
    import re
    import statistics

    args = ("gestures", "evaluate", str(real_csv), "--label-map", REAL_MAP)
    status, text, _ = run(capsys, *args)
    assert status == 0
    _, out, _ = run(capsys, *args, "--json")
    folds = json.loads(out)["folds"]
    diff = [r["accuracy"] - r["lda_accuracy"] for r in folds]
    line = next(x for x in text.splitlines() if x.startswith("decoder - LDA:"))
    got = re.match(r"decoder - LDA: ([-+]\d\.\d{3}) \(mean of (\d+) folds, standard error "
                   r"(\d\.\d{3}) over folds; above in (\d+), level in (\d+), below in (\d+)\)",
                   line)
    assert got, line
    assert float(got[1]) == pytest.approx(statistics.fmean(diff), abs=6e-4)
    assert int(got[2]) == len(folds)
    assert float(got[3]) == pytest.approx(statistics.stdev(diff) / len(diff) ** 0.5, abs=6e-4)
    assert [int(got[i]) for i in (4, 5, 6)] == [sum(d > 1e-12 for d in diff),
                                                sum(abs(d) <= 1e-12 for d in diff),
                                                sum(d < -1e-12 for d in diff)]


def test_paired_difference_on_worked_cases():
    from hsiopt.errors import InputError
    from hsiopt.myo.gesture_evaluation import paired_difference

    d = paired_difference([0.9, 0.8, 0.7], [0.85, 0.8, 0.75])
    # differences +0.05, 0, -0.05: mean 0, stdev 0.05, standard error 0.05 / sqrt(3)
    assert d["mean"] == pytest.approx(0.0, abs=1e-15)
    assert d["se"] == pytest.approx(0.05 / 3 ** 0.5, rel=1e-12)
    assert (d["above"], d["level"], d["below"]) == (1, 1, 1)
    one = paired_difference([0.9], [0.8])
    assert one["mean"] == pytest.approx(0.1) and one["se"] is None
    with pytest.raises(InputError):
        paired_difference([], [])


def test_evaluate_one_file_per_gesture_takes_one_map_and_folds_by_repetition(capsys):
    """A dataset of one file per gesture (as myo-readings-dataset ships): the map is checked
    against all files together, and auto folds cannot leave a file out, so they are repetitions."""
    files = [str(REAL / f"{n}.txt") for n in ("7", "1", "2", "3")]
    status, out, _ = run(capsys, "gestures", "evaluate", *files, "--label-map", REAL_MAP,
                         "--json")
    assert status == 0
    assert len(json.loads(out)["folds"]) == 2
    one_line_error(capsys, "gestures", "evaluate", *files, "--label-map",
                   "7=fist,5=spread,2=wave_up,1=wave_down,0=rest",
                   match="label 5, which does not occur in the labels read (labels there: 0, 1, 2, 3, 7)")


def test_label_and_recording_bad_input(real_csv, capsys, tmp_path, files):
    m = str(tmp_path / "m.json")
    one_line_error(capsys, "gestures", "train", str(real_csv), "-o", m, "--label-map",
                   "7=fist,3=punch", match="unknown gesture 'punch'")
    one_line_error(capsys, "gestures", "train", str(real_csv), "-o", m, "--label-map",
                   "7=fist,5=spread", match="label 5, which does not occur")
    text = tmp_path / "text_labels.csv"
    text.write_text("emg1,emg2,emg3,emg4,emg5,emg6,emg7,emg8,label\n"
                    + "1,2,3,4,5,6,7,8,fist\n" * 300)
    one_line_error(capsys, "gestures", "train", str(text), "-o", m, "--labels", "label",
                   match="not integer")
    one_line_error(capsys, "gestures", "evaluate", str(real_csv), "--label-map", REAL_MAP,
                   "--paper", match="clean frames")
    one_line_error(capsys, "gestures", "train", str(real_csv), "-o", m, "--paper",
                   "--covariance", "full", match="--paper fixes")


def test_train_refuses_any_file_of_its_recording(capsys, tmp_path):
    """Issue 9 item 1: the output may not be the meta, EMG or IMU file, by any spelling."""
    prefix = tmp_path / "rec"
    assert main(["myo", "record", str(prefix), "--synthetic", "--seconds", "20"]) == 0
    capsys.readouterr()
    files = {p: p.read_bytes() for p in tmp_path.iterdir()}
    for arg, out in [("rec_emg.csv", "rec_meta.json"), ("rec_meta.json", "./rec_emg.csv"),
                     ("rec", "rec_imu.csv"), ("rec_emg.csv", "sub/../rec_imu.csv")]:
        (tmp_path / "sub").mkdir(exist_ok=True)
        one_line_error(capsys, "gestures", "train", str(tmp_path / arg), "-o",
                       str(tmp_path / out), match="refusing to overwrite")
    for p, data in files.items():
        assert p.read_bytes() == data


def test_synth_refuses_to_overwrite(capsys, tmp_path):
    """Issue 9 item 4: an existing output (a real recording) and --truth = OUT are refused."""
    rec = tmp_path / "rec_emg.csv"
    rec.write_text("t,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n0,1,2,3,4,5,6,7,8\n")
    before = rec.read_text()
    one_line_error(capsys, "gestures", "synth", str(rec), match="exists")
    one_line_error(capsys, "gestures", "synth", str(tmp_path / "a.csv"), "--truth",
                   str(tmp_path / "a.csv"), match="is OUT.csv")
    assert rec.read_text() == before and not (tmp_path / "a.csv").exists()
    assert main(["gestures", "synth", str(rec), "--seconds", "1", "--overwrite"]) == 0


def test_train_rest_gate_option(files, capsys):
    out_model = str(files["root"] / "gate.json")
    status, out, _ = run(capsys, "gestures", "train", str(files["calib"]), "-o", out_model)
    assert status == 0 and "rest gate at the rest frames' 0.9 quantile" in out
    assert json.loads((files["root"] / "gate.json").read_text())["rest_gate"] == 0.9
    status, out, _ = run(capsys, "gestures", "train", str(files["calib"]), "-o",
                         str(files["root"] / "nogate.json"), "--rest-gate", "off", "--json")
    payload = json.loads(out)
    assert status == 0 and payload["selection"]["chosen"]["rest_gate"] is None
    saved = json.loads((files["root"] / "nogate.json").read_text())
    assert saved["rest_gate"] is None and saved["rest_ceiling"] is None
    one_line_error(capsys, "gestures", "train", str(files["calib"]), "-o",
                   str(files["root"] / "m.json"), "--rest-gate", "1.5", match="rest gate")
    one_line_error(capsys, "gestures", "train", str(files["calib"]), "-o",
                   str(files["root"] / "m.json"), "--paper", "--rest-gate", "0.9",
                   match="rest-gate")
