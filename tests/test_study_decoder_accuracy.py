"""The decoder-accuracy study runs in quick mode and writes its figure and numbers; its table is
recomputed from its own per-fold file (so the reported means cannot drift from the folds)."""

import csv
import json

import numpy as np
import pytest

from hsiopt.myo.gesture_selection import FEATURE_CANDIDATES
from studies.decoder_accuracy import DECODERS, SPURIOUS, _synthetic_fold, main


def test_decoder_accuracy_study_quick(tmp_path):
    summary = main(tmp_path, seed=0, quick=True)
    assert (tmp_path / "accuracy.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (tmp_path / "folds.csv").open() as handle:
        folds = list(csv.DictReader(handle))
    sets = {row["set"] for row in folds}
    assert sets == {"synthetic", "synthetic_short_repeated", "real_60186", "real_10000", "real_10101"}
    for entry in summary["table"]:
        rows = [r for r in folds if r["set"] == entry["set"]]
        assert entry["folds"] == len(rows)
        for d in DECODERS:
            values = [float(r[d]) for r in rows if r[d] != ""]
            if values:
                assert all(0.0 <= v <= 1.0 for v in values)
                assert entry[d] == np.mean(values)
                assert entry[f"{d}_worst"] == min(values)
        assert entry["default_minus_lda"] == entry["default"] - entry["lda"]
        for d in DECODERS:
            values = [float(r[SPURIOUS[d]]) for r in rows if r[SPURIOUS[d]] != ""]
            if values:
                assert all(v >= 0 for v in values)
                assert entry[SPURIOUS[d]] == np.mean(values)
    assert json.loads((tmp_path / "summary.json").read_text())["quick"] is True
    # the scale comparison: every candidate feature set and "auto" on every set; its "auto" row
    # is the default decoder's own folds, and each mean is its folds' mean
    assert (tmp_path / "scales.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (tmp_path / "scales.csv").open() as handle:
        scales = list(csv.DictReader(handle))
    assert {(r["set"], r["features"]) for r in scales} == {
        (s, f) for s in sets for f in FEATURE_CANDIDATES + ("auto",)}
    for r in scales:
        values = [float(v) for v in r["fold_accuracies"].split()]
        assert float(r["accuracy"]) == pytest.approx(np.mean(values), abs=1e-4)
        entry = next(e for e in summary["table"] if e["set"] == r["set"])
        assert int(r["folds"]) == entry["folds"]
        if r["features"] == "auto":
            assert float(r["accuracy"]) == pytest.approx(entry["default"], abs=1e-12)
    # the default decoder is far above chance (0.2) on every set; whether it beats LDA is what the
    # study reports, not what this test assumes
    assert all(entry["default"] > 0.5 for entry in summary["table"])

    # the summary's folds are the per-fold file, in the grid's order: fold 2 of the stress set is
    # the pure function of its seed, whatever ran it
    assert [(r["set"], r["fold"]) for r in summary["folds"]] == [(r["set"], int(r["fold"]))
                                                                  for r in folds]
    again = _synthetic_fold(1, summary["live_seconds"], True)
    fold = next(r for r in summary["folds"] if r["set"] == "synthetic_short_repeated" and r["fold"] == 2)
    assert all(fold[d] == again[d] for d in DECODERS)
    assert all(fold[SPURIOUS[d]] == again[SPURIOUS[d]] for d in DECODERS)


def test_confirmatory_fixture_layout():
    """The third participant's NPZ (added after the design; see tests/fixtures/real/README.md):
    v1 layout, int8 rows in the original order, each file rest / gesture / rest / gesture / rest
    with two gesture blocks of ~5 s at 200 Hz, and the loader maps its labels by REAL_MAP."""
    from hsiopt.myo.gestures import GESTURES
    from studies.decoder_accuracy import REAL_NPZ_CONFIRMATORY, load_real_npz

    codes = {7: "fist", 3: "spread", 2: "wave_up", 1: "wave_down"}
    with np.load(REAL_NPZ_CONFIRMATORY) as data:
        assert str(data["format"]) == "hsiopt-labelled-emg" and int(data["format_version"]) == 1
        assert "10101-1" in str(data["source"])
        for code in codes:
            emg, label = data[f"emg_{code}"], data[f"label_{code}"]
            assert emg.dtype == np.int8 and emg.shape == (len(label), 8)
            assert set(np.unique(label)) == {0, code}
            changes = np.flatnonzero(np.diff(label)) + 1
            assert len(changes) == 4 and label[0] == 0
            blocks = np.diff(changes)[::2]          # the two gesture blocks, in samples
            assert np.all(np.abs(blocks - 1000) < 50)
    emg, labels = load_real_npz(REAL_NPZ_CONFIRMATORY)
    for code, e, lab in zip(codes, emg, labels):
        assert e.shape == (len(lab), 8)
        assert set(np.unique(lab)) == {GESTURES.index(codes[code]), GESTURES.index("rest")}
