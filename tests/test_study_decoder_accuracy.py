"""The decoder-accuracy study runs in quick mode and writes its figure and numbers; its table is
recomputed from its own per-fold file (so the reported means cannot drift from the folds)."""

import csv
import json

import numpy as np
import pytest

from hsiopt.myo.gesture_selection import FEATURE_CANDIDATES
from studies.decoder_accuracy import (
    CONFIRMATORY,
    DECODERS,
    NPZ_SETS,
    REAL_SETS,
    SPURIOUS,
    _synthetic_fold,
    main,
)


def test_decoder_accuracy_study_quick(tmp_path):
    summary = main(tmp_path, seed=0, quick=True)
    assert (tmp_path / "accuracy.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (tmp_path / "folds.csv").open() as handle:
        folds = list(csv.DictReader(handle))
    sets = {row["set"] for row in folds}
    assert sets == {"synthetic", "synthetic_short_repeated", "real_60186", "real_10000",
                    "real_10101", "real_19999", "real_6666_left", "real_10101_s2",
                    "real_19999_s2", "real_10101_s3", "real_19999_s3", "real_6666_left_s2",
                    "real_10000_s2", "real_10000_s3", "real_R03", "real_R40052_0",
                    "real_12548_s1", "real_12548_s2", "real_12548_s3", "real_40052_s1", "real_40052_s2"}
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
    # per set and pooled over people: default - LDA recomputed fold by fold from folds.csv
    # (mean, standard error over folds with ddof=1, folds above / level / below)
    assert (tmp_path / "difference.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pooled = {p["pooled"]: p for p in summary["pooled"]}
    assert pooled["real_all"]["sets"].split() == list(REAL_SETS)
    assert pooled["real_confirmatory"]["sets"].split() == list(CONFIRMATORY)
    assert pooled["real_design"]["sets"].split() == [s for s in REAL_SETS if s not in CONFIRMATORY]
    assert set(CONFIRMATORY) <= set(NPZ_SETS)
    groups = [(e, [e["set"]]) for e in summary["table"]] + [
        (p, p["sets"].split()) for p in summary["pooled"]]
    for entry, members in groups:
        rows = [r for r in folds if r["set"] in members]
        diff = np.array([float(r["default"]) - float(r["lda"]) for r in rows])
        assert entry["default_minus_lda"] == pytest.approx(diff.mean(), abs=1e-12)
        if diff.size > 1:
            assert entry["default_minus_lda_se"] == pytest.approx(
                np.sqrt(np.sum((diff - diff.mean()) ** 2) / (diff.size - 1) / diff.size),
                abs=1e-12)
        assert (entry["folds_above_lda"] + entry["folds_level_with_lda"]
                + entry["folds_below_lda"]) == len(rows)
        assert entry["folds_above_lda"] == int(np.sum(diff > 1e-12))
        if "pooled" in entry:
            assert entry["folds"] == len(rows)
            assert entry["default"] == pytest.approx(
                np.mean([float(r["default"]) for r in rows]), abs=1e-12)
            assert entry["default_worst"] == min(float(r["default"]) for r in rows)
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


@pytest.mark.parametrize("name", list(NPZ_SETS))
def test_npz_fixture_layout(name):
    """Each NPZ recording vendored after the first design (see
    tests/fixtures/real/README.md): v1 layout, int8 rows in the original order, each file with
    two complete gesture blocks of 3-5.5 s at 200 Hz between rest, and the loader maps its
    labels by REAL_MAP."""
    from hsiopt.myo.gestures import GESTURES
    from studies.decoder_accuracy import load_real_npz

    path = NPZ_SETS[name]
    codes = {7: "fist", 3: "spread", 2: "wave_up", 1: "wave_down"}
    with np.load(path, allow_pickle=False) as data:
        assert str(data["format"]) == "hsiopt-labelled-emg" and int(data["format_version"]) == 1
        # the source names the session folder (R...: a folder of the older _readings/ layout)
        stem = path.stem.removeprefix("myo_readings_")
        folder = f"_readings/{stem[1:]}/" if stem.startswith("R") else f"/{stem}/"
        assert folder in str(data["source"])
        for code in codes:
            emg, label = data[f"emg_{code}"], data[f"label_{code}"]
            assert emg.dtype == np.int8 and emg.shape == (len(label), 8)
            assert set(np.unique(label)) == {0, code}
            changes = np.flatnonzero(np.diff(label)) + 1
            bounds = np.concatenate([[0], changes, [len(label)]])
            blocks = [b - a for a, b in zip(bounds[:-1], bounds[1:])
                      if label[a] == code and a > 0 and b < len(label)]
            long = [b for b in blocks if b >= 600]    # repetitions of 3-5.5 s (6666's
            assert len(long) == 2                     # radial deviation also has a 0.4 s
            assert all(b <= 1100 for b in long)       # false start, kept as recorded)
    emg, labels = load_real_npz(path)
    for code, e, lab in zip(codes, emg, labels):
        assert e.shape == (len(lab), 8)
        assert set(np.unique(lab)) == {GESTURES.index(codes[code]), GESTURES.index("rest")}
