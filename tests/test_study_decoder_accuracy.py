"""The decoder-accuracy study runs in quick mode and writes its figures and numbers."""

import csv
import json

from studies.decoder_accuracy import main


def test_decoder_accuracy_study_quick(tmp_path):
    summary = main(tmp_path, seed=0, quick=True)
    for name in summary["files"]:
        assert (tmp_path / name).is_file(), name
    for png in ("feature_sets.png", "scenarios.png", "confusion.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (tmp_path / "results.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    # 2 feature sets x 2 windows x 2 covariances x 3 scenarios x 2 decoders, one seed
    # + the default and the paper's decoder without Baum-Welch and with it always kept
    assert len(rows) == 48 + 2 * 2 * 6
    assert all(0.0 <= float(r["accuracy"]) <= 1.0 for r in rows)
    # the HMM with hsiopt's default decoder reaches the paper's 90 % in the same sitting
    assert summary["hsiopt_default"]["hmm_accuracy"] >= 0.9
    confusion = json.loads((tmp_path / "confusion.json").read_text())
    counts = confusion["counts"]
    assert len(counts) == 5 and sum(map(sum, counts)) > 0
    # recalibration matters: a rotated band without recalibration decodes worse
    assert summary["scenarios_hmm_default"]["new_sitting_rotated"] < \
        summary["scenarios_hmm_default"]["same_sitting"]
