"""Held-out gesture-decoding accuracy and spurious onsets: hsiopt's default decoder, an LDA
baseline, the per-window classifier and the paper's decoder, on the synthetic armband and 19
real recordings.

Data sets (every number is on frames the decoder was not trained on):

- ``synthetic``: per seed, one sitting of the synthetic armband; the paper's 1-minute
  calibration trains the decoders; a new random live recording of the same sitting (gestures in
  any order, held 2-6 s) is decoded. One fold per seed.
- ``synthetic_short_repeated`` (a stress case built to mimic issue 8's set 2): a 15 s calibration
  (one protocol cycle, ~10 clean frames per gesture), every sample repeated once (a ~100 Hz stream
  up-sampled to 200 Hz), and sittings twice as variable (gains and electrode patterns of other
  people, log-normal sigma 0.3 instead of 0.15). One fold per seed.
- ``real_60186``: the real Myo excerpt in ``tests/fixtures/real`` (public myo-readings-dataset,
  participant 60186; fist, wrist flexion/extension/radial deviation and rest standing in for the
  paper's gestures), cross-validated by ``hsiopt.myo.gesture_evaluation.cross_validate`` (2
  folds: halves of each repetition). Far too small to rank decoders; reported for honesty.
- ``real_10000``: a second participant of the same dataset (10000-1,
  ``tests/fixtures/real/myo_readings_10000-1.npz``): two full repetitions of each gesture, so
  2 folds leave one repetition out (``folds="repetition"``). The paper's decoder is
  cross-validated the same way.
- ``real_10101``: a third participant of the same dataset (10101-1,
  ``tests/fixtures/real/myo_readings_10101-1.npz``), pulled the same way and evaluated the same
  way as ``real_10000`` (fourth pass).
- ``real_19999`` and ``real_6666_left``: two more participants of the same dataset (fifth pass;
  6666 wears the band on the left arm), and ``real_10101_s2`` and ``real_19999_s2``, the second
  session (the band put on again) of two of them. These five were confirmatory for the fifth
  pass's decoder (added after its design, run once). Its one fold below 0.75 (10101 session 2)
  led to the sixth pass's rest gate (:func:`hsiopt.myo.gesture_selection.gate_rest`), designed
  looking at these sets: they are design sets now.
- ``real_10101_s3``, ``real_19999_s3``, ``real_6666_left_s2``, ``real_10000_s2`` and
  ``real_10000_s3`` (sixth pass), ``real_R03`` and ``real_R40052_0`` (seventh pass; folders of
  the data set's older ``_readings/`` layout, who recorded them is not known): further
  recordings chosen from the listing by rules fixed before their data was read, confirmatory
  for the decoder frozen at commit 029c0d7 and run once each (docs/gestures.md keeps those
  results). The eighth pass's change was chosen looking at them: they are design sets now.
- ``real_12548_s1``, ``real_12548_s2``, ``real_12548_s3`` (participant 12548, new to the
  study) and ``real_40052_s1``, ``real_40052_s2`` (:data:`CONFIRMATORY`): chosen by a rule
  fixed before their data was read, vendored after the eighth pass's change was frozen (commit
  f49c211) and run once. **These are the confirmatory sets of the decoder as it is.**

Besides each set, ``pooled.csv`` pools the folds with equal weight: every real set
(``real_all``), the sets the current design looked at (``real_design``) and the confirmatory
ones (``real_confirmatory``), with the standard
error of the mean default - LDA difference over folds (the unit of issue 8's own table, a
public set's folds over its people; per set and pooled in ``difference.png``).

Decoders: ``default`` = ``GestureHMM()`` (everything chosen on held-out repetitions of the
calibration, the feature scale too: log-variance over the whole 0.5 s window or its last
0.4 / 0.3 / 0.2 s, or both scales -- on the same frames, frame times and labels as LDA; since
the sixth pass with the rest gate at the 0.9 quantile of the calibration's rest frames; since
the eighth pass with a tied or diagonal covariance only);
``lda`` = scikit-learn LDA on per-window log-variance (0.5 s / 0.1 s, the same
labelled frames); ``per_window`` = the default's Gaussians without temporal smoothing;
``paper`` = ``GestureHMM.paper()``. Accuracy is over all frames (transitions included) against the
majority true gesture of each window. *Spurious onsets per minute*
(:func:`hsiopt.myo.gesture_selection.event_errors`): decoded gesture onsets that are not the first
detection of a true gesture, per minute of decoded stream -- the errors a user sees as a swarm
command nobody gave. *Near a change*: accuracy on the frames within 0.5 s of a change of the frame
truth (:func:`hsiopt.myo.gesture_evaluation.near_change`), where a decoder's reaction time shows.

The *scale comparison* (``scales.csv``, ``scales.png``) runs the default decoder with each
candidate feature set fixed on the same folds, beside what the held-out choice gave.

Outputs in ``out_dir``: ``folds.csv`` (every fold, with the feature set the default chose),
``table.csv`` (means, worst folds, held-out frames and one binomial standard error per set),
``scales.csv``, ``pooled.csv``, ``summary.json``, ``accuracy.png``, ``scales.png``,
``difference.png``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

DECODERS = ("default", "lda", "per_window", "paper")
#: per-fold key of a decoder's spurious onsets per minute
SPURIOUS = {d: f"{d}_spurious_per_min" for d in DECODERS}
#: per-fold key of a decoder's accuracy within 0.5 s of a change of the frame truth (the paper's
#: decoder has other frames: not split)
NEAR = {d: f"{d}_near_change" for d in DECODERS[:3]}
REAL_MAP = "7=fist,3=spread,2=wave_up,1=wave_down,0=rest"
REAL_ROOT = Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "real"
REAL_DIR = REAL_ROOT / "myo_readings_60186-1"
REAL_NPZ = REAL_ROOT / "myo_readings_10000-1.npz"
#: The recordings vendored as NPZ after the first design (set name -> fixture), in the order
#: they were added: 10101 in the fourth pass; 19999, 6666 (left arm) and the second sessions of
#: 10101 and 19999 (the band put on again) in the fifth; further sessions of 10101, 19999, 6666
#: and 10000 in the sixth; two folders of the older ``_readings/`` layout in the seventh;
#: participant 12548 and two more sessions of 40052 in the eighth. Each was chosen from the file
#: listing by a rule fixed before its data was read (tests/fixtures/real/README.md; 6666-3 and
#: the older folders 01 and 02 were set aside on their labels alone).
NPZ_SETS = {"real_10101": REAL_ROOT / "myo_readings_10101-1.npz",
            "real_19999": REAL_ROOT / "myo_readings_19999-1.npz",
            "real_6666_left": REAL_ROOT / "myo_readings_6666-1.npz",
            "real_10101_s2": REAL_ROOT / "myo_readings_10101-2.npz",
            "real_19999_s2": REAL_ROOT / "myo_readings_19999-2.npz",
            "real_10101_s3": REAL_ROOT / "myo_readings_10101-3.npz",
            "real_19999_s3": REAL_ROOT / "myo_readings_19999-3.npz",
            "real_6666_left_s2": REAL_ROOT / "myo_readings_6666-2.npz",
            "real_10000_s2": REAL_ROOT / "myo_readings_10000-2.npz",
            "real_10000_s3": REAL_ROOT / "myo_readings_10000-3.npz",
            "real_R03": REAL_ROOT / "myo_readings_R03.npz",
            "real_R40052_0": REAL_ROOT / "myo_readings_R40052-0.npz",
            "real_12548_s1": REAL_ROOT / "myo_readings_12548-1.npz",
            "real_12548_s2": REAL_ROOT / "myo_readings_12548-2.npz",
            "real_12548_s3": REAL_ROOT / "myo_readings_12548-3.npz",
            "real_40052_s1": REAL_ROOT / "myo_readings_40052-1.npz",
            "real_40052_s2": REAL_ROOT / "myo_readings_40052-2.npz"}
#: The sets confirmatory for the decoder as it is: added after its last design change (the
#: eighth pass: no per-state covariances in the held-out choice, frozen at commit f49c211) and
#: used for no decision -- participant 12548, new to the study, and two further sessions of
#: 40052. Every earlier set is a design set of that change: the sixth pass's five and the
#: seventh pass's two were confirmatory for the decoder frozen at 029c0d7 (docs/gestures.md
#: keeps those results), and the eighth pass's change was chosen looking at all of them.
CONFIRMATORY = ("real_12548_s1", "real_12548_s2", "real_12548_s3", "real_40052_s1", "real_40052_s2")
#: figure labels of the sets (bar chart ticks, scale-panel titles)
TICKS = {"synthetic": "synthetic\n1-min calibration",
         "synthetic_short_repeated": "synthetic stress\n(set-2-like) 15 s cal.,\nrepeated samples",
         "real_60186": "real Myo excerpt\n(participant 60186)",
         "real_10000": "real Myo\n(participant 10000)",
         "real_10101": "real Myo\n(participant 10101)",
         "real_19999": "real Myo\n(participant 19999)",
         "real_6666_left": "real Myo, left arm\n(participant 6666)",
         "real_10101_s2": "real Myo\n(10101, session 2)",
         "real_19999_s2": "real Myo\n(19999, session 2)",
         "real_10101_s3": "real Myo\n(10101, session 3)",
         "real_19999_s3": "real Myo\n(19999, session 3)",
         "real_6666_left_s2": "real, left arm\n(6666, session 2)",
         "real_10000_s2": "real Myo\n(10000, session 2)",
         "real_10000_s3": "real Myo\n(10000, session 3)",
         "real_R03": "real Myo\n(older folder 03)",
         "real_R40052_0": "real Myo\n(older folder 40052-0)",
         "real_12548_s1": "real Myo\n(12548, session 1,\nconfirmatory)",
         "real_12548_s2": "real Myo\n(12548, session 2,\nconfirmatory)",
         "real_12548_s3": "real Myo\n(12548, session 3,\nconfirmatory)",
         "real_40052_s1": "real Myo\n(40052, session 1,\nconfirmatory)",
         "real_40052_s2": "real Myo\n(40052, session 2,\nconfirmatory)"}


def _synthetic_data(seed: int, live_seconds: float, short_repeated: bool):
    """One synthetic fold's calibration EMG, live EMG and live per-sample labels."""
    from hsiopt.myo.synthetic import (
        calibration_schedule,
        random_schedule,
        random_session,
        synthesize_emg,
    )

    rng = np.random.default_rng([seed, 8, int(short_repeated)])
    s = rng.integers(0, 2**31 - 1, size=4)
    session = random_session(int(s[0]), variability=0.3 if short_repeated else 0.15)
    total = 15.0 if short_repeated else 60.0
    _, cal, _ = synthesize_emg(calibration_schedule(total_seconds=total), seed=int(s[1]),
                               session=session)
    _, live, labels = synthesize_emg(random_schedule(live_seconds, int(s[2])), seed=int(s[3]),
                                     session=session)
    if short_repeated:  # ~100 Hz samples, each repeated: the stream stays 200 Hz
        cal = np.repeat(cal[::2], 2, axis=0)[:cal.shape[0]]
        live = np.repeat(live[::2], 2, axis=0)[:live.shape[0]]
    return cal, live, labels


def _synthetic_fold(seed: int, live_seconds: float, short_repeated: bool) -> dict:
    import warnings

    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

    from hsiopt.myo.features import emg_features
    from hsiopt.myo.gesture_evaluation import LDA_SETTINGS, NEAR_CHANGE_S, near_change
    from hsiopt.myo.gesture_selection import event_errors
    from hsiopt.myo.gestures import GestureHMM, protocol_frame_labels, window_labels

    cal, live, labels = _synthetic_data(seed, live_seconds, short_repeated)
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        default = GestureHMM().fit_calibration(cal)
        paper = GestureHMM.paper().fit_calibration(cal)
    def score(name, states, truth, settings):
        out[name] = float(np.mean(states == truth))
        minutes = states.size * settings.shift_s / 60.0
        out[SPURIOUS[name]] = event_errors(states, truth)[0] / minutes
        if name in NEAR:
            near = near_change(truth, int(round(NEAR_CHANGE_S / settings.shift_s)))
            out[NEAR[name]] = float(np.mean(states[near] == truth[near]))
        out.setdefault("frames", states.size)

    truth, _ = window_labels(labels, default.settings)
    score("default", default.decode(live).states, truth, default.settings)
    _, X = default.features(live)
    score("per_window", default.classify_windows(X), truth, default.settings)
    truth_p, _ = window_labels(labels, paper.settings)
    score("paper", paper.decode(live).states, truth_p, paper.settings)
    t, Xc = emg_features(cal, LDA_SETTINGS)
    y = protocol_frame_labels(t, LDA_SETTINGS.window_s, guard_s=0.25)
    lda = LinearDiscriminantAnalysis().fit(Xc[y >= 0], y[y >= 0])
    _, Xl = emg_features(live, LDA_SETTINGS)
    truth_l, _ = window_labels(labels, LDA_SETTINGS)
    score("lda", lda.predict(Xl), truth_l, LDA_SETTINGS)
    out["chosen"] = default.training_["selection"].get("chosen")
    return out


def synthetic_fold_point(live_seconds: float, point: tuple[int, bool]) -> dict:
    """One synthetic fold ``(seed, short_repeated)``: the task the study's grid runs on Dask."""
    fold_seed, short_repeated = point
    return _synthetic_fold(fold_seed, live_seconds, short_repeated)


def scale_fold_point(live_seconds: float, point: tuple[int, bool, str]) -> dict:
    """One synthetic fold ``(seed, short_repeated, features)`` of the scale comparison: the
    default decoder with its feature set fixed (every other choice still made on held-out
    repetitions of the calibration); accuracy overall and within 0.5 s of a label change."""
    import warnings

    from hsiopt.myo.gesture_evaluation import NEAR_CHANGE_S, near_change
    from hsiopt.myo.gestures import GestureHMM, window_labels

    fold_seed, short_repeated, features = point
    cal, live, labels = _synthetic_data(fold_seed, live_seconds, short_repeated)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = GestureHMM(features=features).fit_calibration(cal)
    truth, _ = window_labels(labels, model.settings)
    states = model.decode(live).states
    near = near_change(truth, int(round(NEAR_CHANGE_S / model.settings.shift_s)))
    return {"accuracy": float(np.mean(states == truth)),
            "near_change": float(np.mean(states[near] == truth[near]))}


def _real_scale_folds(emg, labels, folds: str, features: str) -> list[dict]:
    import warnings

    from hsiopt.myo.gesture_evaluation import cross_validate
    from hsiopt.myo.gestures import GestureHMM

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = cross_validate(emg, labels, lambda: GestureHMM(features=features), folds=folds,
                                baseline=False)
    return [{"accuracy": r["accuracy"], "near_change": r["near_change_accuracy"]}
            for r in result["folds"]]


def _real_60186_data():
    """The 60186 excerpt (text recordings with a label column), as one recording."""
    from hsiopt.myo.gestures import map_labels, parse_label_map
    from hsiopt.myo.recording import read_labels, read_recording

    mapping = parse_label_map(REAL_MAP)
    emg, labels = [], []
    for name in ("7", "1", "2", "3"):
        rec = read_recording(REAL_DIR / f"{name}.txt")
        values, _ = read_labels(rec.paths["emg"], None, len(rec.emg))
        emg.append(rec.emg.emg)
        labels.append(map_labels(values, mapping))
    return [np.vstack(emg)], [np.concatenate(labels)], "auto"


def _real_npz_data(path):
    emg, labels = load_real_npz(path)
    return [np.vstack(emg)], [np.concatenate(labels)], "repetition"


REAL_SETS = {"real_60186": _real_60186_data,
             "real_10000": lambda: _real_npz_data(REAL_NPZ),
             **{name: (lambda path=path: _real_npz_data(path))
                for name, path in NPZ_SETS.items()}}


def load_real_npz(path: str | Path = REAL_NPZ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """EMG and gesture labels (GESTURES order) of a ``hsiopt-labelled-emg`` NPZ fixture, one
    recording per gesture file, mapped by :data:`REAL_MAP`."""
    from hsiopt.myo.gestures import map_labels, parse_label_map

    mapping = parse_label_map(REAL_MAP)
    with np.load(path) as data:
        if str(data["format"]) != "hsiopt-labelled-emg" or int(data["format_version"]) != 1:
            raise ValueError(f"{path}: not a hsiopt-labelled-emg v1 file")
        codes = [c for c in mapping if c != 0 and f"emg_{c}" in data]
        emg = [data[f"emg_{c}"] for c in codes]
        labels = [map_labels(data[f"label_{c}"].astype(int), mapping) for c in codes]
    return emg, labels


def _cross_validated(emg, labels, folds: str) -> list[dict]:
    """Per-fold accuracies and spurious onsets/min of all four decoders by ``cross_validate``;
    the paper's decoder is None where its 1 s windows leave a fold too few clean frames."""
    import warnings

    from hsiopt.errors import InputError
    from hsiopt.myo.gesture_evaluation import cross_validate
    from hsiopt.myo.gestures import GestureHMM

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = cross_validate(emg, labels, GestureHMM, folds=folds)
        try:
            paper = {r["fold"]: r for r in cross_validate(
                emg, labels, GestureHMM.paper, folds=folds, baseline=False)["folds"]}
        except InputError:
            paper = {}
    rows = []
    for r in result["folds"]:
        p = paper.get(r["fold"], {})
        rows.append({"default": r["accuracy"], "lda": r["lda_accuracy"],
                     "per_window": r["per_window_accuracy"], "paper": p.get("accuracy"),
                     SPURIOUS["default"]: r["spurious_onsets_per_min"],
                     SPURIOUS["lda"]: r["lda_spurious_onsets_per_min"],
                     SPURIOUS["per_window"]: r["per_window_spurious_onsets_per_min"],
                     SPURIOUS["paper"]: p.get("spurious_onsets_per_min"),
                     NEAR["default"]: r["near_change_accuracy"],
                     NEAR["lda"]: r["lda_near_change_accuracy"],
                     NEAR["per_window"]: r["per_window_near_change_accuracy"],
                     "frames": r["n_frames"], "chosen": r["chosen"]})
    return rows


def main(out_dir: str | Path = "paper_figs/decoder_accuracy", seed: int = 0,
         quick: bool = False, scheduler=None) -> dict:
    """Run the study; write the figure and tables into ``out_dir``; return the summary.

    The synthetic folds (one per seed and set) run through :func:`hsiopt.sweep.map_tasks` on
    ``scheduler`` (``None``: here; ``"local"``, an address or a ``Client``); the real sets are
    cross-validated here (their files are in this clone, not on the workers).
    """
    from hsiopt.io import save_figure_atomic, write_json_atomic, write_text_atomic
    from hsiopt.sweep.engine import map_tasks

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n_seeds, live_seconds = (2, 40.0) if quick else (6, 120.0)
    grid = [(seed * 1000 + k, short) for short in (False, True) for k in range(n_seeds)]
    results = map_tasks(synthetic_fold_point, grid, scheduler, shared=(live_seconds,))
    folds: dict[str, list[dict]] = {"synthetic": results[:n_seeds],
                                    "synthetic_short_repeated": results[n_seeds:]}
    real = {name: load() for name, load in REAL_SETS.items()}
    for name, data in real.items():
        folds[name] = _cross_validated(*data)

    fold_rows, table = [], []
    for name, rows in folds.items():
        for i, row in enumerate(rows, start=1):
            fold_rows.append({"set": name, "fold": i, "frames": row["frames"],
                              **{d: row[d] for d in DECODERS},
                              **{SPURIOUS[d]: row[SPURIOUS[d]] for d in DECODERS},
                              **{NEAR[d]: row[NEAR[d]] for d in NEAR},
                              "features": (row.get("chosen") or {}).get("features"),
                              "chosen": json.dumps(row.get("chosen"))})
        entry = {"set": name, "folds": len(rows)}
        for d in DECODERS:
            values = [r[d] for r in rows if r[d] is not None]
            entry[d] = float(np.mean(values)) if values else None
            entry[f"{d}_worst"] = float(np.min(values)) if values else None
        for d in DECODERS:
            values = [r[SPURIOUS[d]] for r in rows if r[SPURIOUS[d]] is not None]
            entry[SPURIOUS[d]] = float(np.mean(values)) if values else None
        for d in NEAR:
            values = [r[NEAR[d]] for r in rows if r[NEAR[d]] is not None]
            entry[NEAR[d]] = float(np.mean(values)) if values else None
        entry["frames"] = int(sum(r["frames"] for r in rows))
        # one binomial standard error of a frame accuracy at the default's level over these
        # frames (frames of one stretch are correlated: the true uncertainty is larger)
        a = entry["default"]
        entry["default_se"] = float(np.sqrt(a * (1 - a) / entry["frames"]))
        entry["default_minus_lda"] = entry["default"] - entry["lda"]
        entry["default_minus_per_window"] = entry["default"] - entry["per_window"]
        table.append(entry)

    for entry in table:
        entry.update(_paired_difference(folds[entry["set"]]))
    pooled = [pooled_sets("real_all", list(REAL_SETS), folds),
              pooled_sets("real_design", [n for n in REAL_SETS if n not in CONFIRMATORY], folds),
              pooled_sets("real_confirmatory", list(CONFIRMATORY), folds)]
    scale_rows = _scale_comparison(seed, n_seeds, live_seconds, scheduler, real, table,
                                   folds)

    def csv_text(rows):
        import io

        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
        return buffer.getvalue()

    write_text_atomic(out / "folds.csv", csv_text(fold_rows))
    write_text_atomic(out / "table.csv", csv_text(table))
    write_text_atomic(out / "scales.csv", csv_text(scale_rows))
    write_text_atomic(out / "pooled.csv", csv_text(pooled))
    summary = {"quick": quick, "seed": seed, "seeds": n_seeds, "live_seconds": live_seconds,
               "table": table, "pooled": pooled, "folds": fold_rows, "scales": scale_rows}
    write_json_atomic(out / "summary.json", summary)
    _figure(folds, table, out, quick, save_figure_atomic)
    _difference_figure(folds, table, pooled, out, quick, save_figure_atomic)
    _scale_figure(scale_rows, table, out, quick, save_figure_atomic)
    return summary


def _paired_difference(rows: list[dict]) -> dict:
    """Default minus LDA fold by fold (:func:`hsiopt.myo.gesture_evaluation.paired_difference`:
    standard error over folds, folds above / level / below; the mean is the caller's), as
    table columns."""
    from hsiopt.myo.gesture_evaluation import paired_difference

    d = paired_difference([r["default"] for r in rows], [r["lda"] for r in rows])
    return {"default_minus_lda_se": d["se"], "folds_above_lda": d["above"],
            "folds_level_with_lda": d["level"], "folds_below_lda": d["below"]}


def pooled_sets(name: str, sets: list[str], folds: dict[str, list[dict]]) -> dict:
    """Every fold of ``sets`` together, each fold weighted equally (a fold is one held-out
    repetition or stretch of one person): the decoders' mean accuracy, the default's worst
    fold, the mean default - LDA difference with its standard error over folds. This is the
    unit of issue 8's own table, which averages a public data set's folds over its people (all
    the real sets here are people of one public set, myo-readings-dataset)."""
    rows = [r for s in sets for r in folds[s]]
    entry = {"pooled": name, "sets": " ".join(sets), "folds": len(rows),
             "frames": int(sum(r["frames"] for r in rows))}
    for d in DECODERS:
        values = [r[d] for r in rows if r[d] is not None]
        entry[d] = float(np.mean(values)) if values else None
    entry["default_worst"] = float(min(r["default"] for r in rows))
    entry["default_minus_lda"] = float(np.mean([r["default"] - r["lda"] for r in rows]))
    entry["default_minus_per_window"] = float(np.mean([r["default"] - r["per_window"]
                                                       for r in rows]))
    entry.update(_paired_difference(rows))
    return entry


def _scale_comparison(seed, n_seeds, live_seconds, scheduler, real, table,
                      folds) -> list[dict]:
    """The default decoder with each candidate feature set fixed, on the study's folds: the
    evidence for (or against) the scale candidates, beside what the held-out selection chose
    ("auto", the default). Every other training choice is still made on held-out repetitions."""
    from hsiopt.myo.gesture_selection import FEATURE_CANDIDATES
    from hsiopt.sweep.engine import map_tasks

    grid = [(seed * 1000 + k, short, f) for f in FEATURE_CANDIDATES for short in (False, True)
            for k in range(n_seeds)]
    results = map_tasks(scale_fold_point, grid, scheduler, shared=(live_seconds,))
    per_set: dict[tuple[str, str], list[dict]] = {}
    for (_, short, f), r in zip(grid, results):
        per_set.setdefault(("synthetic_short_repeated" if short else "synthetic", f), []).append(r)
    for name, data in real.items():
        for f in FEATURE_CANDIDATES:
            per_set[(name, f)] = _real_scale_folds(*data, f)
    rows = []
    for entry in table:
        name = entry["set"]
        for f in FEATURE_CANDIDATES + ("auto",):
            got = (per_set[(name, f)] if f != "auto" else
                   [{"accuracy": r["default"], "near_change": r[NEAR["default"]]}
                    for r in folds[name]])
            acc = [r["accuracy"] for r in got]
            near = [r["near_change"] for r in got if r["near_change"] is not None]
            rows.append({"set": name, "features": f, "folds": len(got),
                         "accuracy": float(np.mean(acc)), "worst": float(np.min(acc)),
                         "near_change": float(np.mean(near)) if near else None,
                         "minus_lda": float(np.mean(acc)) - entry["lda"],
                         "fold_accuracies": " ".join(f"{a:.4f}" for a in acc)})
    return rows



def _figure(folds, table, out, quick, save):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {"default": "hsiopt default (ours)", "lda": "LDA baseline",
              "per_window": "per-window (ours, no smoothing)", "paper": "paper's decoder"}
    colours = {"default": "tab:blue", "lda": "tab:orange", "per_window": "tab:green",
               "paper": "tab:red"}
    fig, (ax, nx, bx) = plt.subplots(3, 1, figsize=(max(13.0, 1.75 * len(folds)), 9.8), sharex=True,
                                     gridspec_kw={"height_ratios": [3, 2, 2]})
    names = list(folds)
    width = 0.2
    for j, d in enumerate(DECODERS):
        x = np.arange(len(names)) + (j - 1.5) * width
        panels = [(ax, d), (bx, SPURIOUS[d])] + ([(nx, NEAR[d])] if d in NEAR else [])
        for axis, key in panels:
            means = [next(t[key] for t in table if t["set"] == n) for n in names]
            axis.bar(x, [m if m is not None else 0 for m in means], width, color=colours[d],
                     label=labels[d], alpha=0.8)
            for xi, n in zip(x, names):
                values = [r[key] for r in folds[n] if r[key] is not None]
                axis.plot([xi] * len(values), values, "k.", ms=3)
                if not values:
                    axis.text(xi, axis.get_ylim()[1] * 0.02, "n/a", ha="center", fontsize=7,
                              rotation=90, va="bottom")
    for xi, n in enumerate(names):
        entry = next(t for t in table if t["set"] == n)
        ax.text(xi, 1.005, f"default - LDA {entry['default_minus_lda']:+.3f}", ha="center",
                va="bottom", fontsize=7)
    _confirmatory_line(names, (ax, nx, bx))
    bx.set_xticks(np.arange(len(names)))
    bx.set_xticklabels([TICKS.get(n, n) for n in names], fontsize=8)
    ax.set_ylabel("held-out frame accuracy")
    ax.set_ylim(0.0, 1.07)
    ax.axhline(0.75, color="grey", lw=0.8, ls=":")
    ax.legend(loc="lower left", fontsize=8, ncol=2)
    ax.set_title("Gesture decoding on held-out frames (bars: mean; dots: folds)"
                 + (" [quick]" if quick else ""), fontsize=10)
    nx.set_ylabel("accuracy within 0.5 s\nof a label change")
    nx.set_ylim(0.0, 1.05)
    bx.set_ylabel("spurious onsets per minute\n(lower is better)")
    bx.set_ylim(bottom=0.0)
    fig.text(0.01, 0.005, "Paper's decoder: mean/std, diagonal, 1 s/0.2 s, Baum-Welch, "
             "untempered (as the paper describes it; its 1 s frames are not split by label "
             "changes).\nDefault (feature scale chosen on held-out repetitions of the "
             "calibration; tied or diagonal covariance; rest gate at the 0.9 quantile of its rest "
             "frames), per-window (the "
             "same, unsmoothed) and the stress cases: our choices. LDA: log-variance, "
             "0.5 s/0.1 s, the same frames and labels.\nDotted line: 0.75. Spurious onset: a "
             "decoded gesture onset that is not the first detection of a true gesture (a "
             "command nobody gave).\nRight of the dashed line: the confirmatory recordings, "
             "added after the decoder's last design change (eighth pass: no per-state "
             "covariances) and used for no decision.", fontsize=7)
    fig.tight_layout(rect=(0, 0.065, 1, 1))
    save(fig, out / "accuracy.png", dpi=110)
    plt.close(fig)


def _confirmatory_line(names, axes):
    """A dashed line left of the first confirmatory set (they come last)."""
    first = [i for i, n in enumerate(names) if n in CONFIRMATORY]
    for axis in axes:
        if first:
            axis.axvline(first[0] - 0.5, color="k", lw=0.8, ls="--")


def _difference_figure(folds, table, pooled, out, quick, save):
    """Default minus LDA per set and pooled over people: fold dots, mean, +-1 SE over folds,
    against the issue's target (+0.01) and zero."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [t["set"] for t in table]
    labels = [TICKS.get(n, n) for n in names] + [
        "all real recordings\n(pooled folds)", "design recordings\n(pooled)",
        "confirmatory\nrecordings (pooled)"]
    entries = table + pooled
    fig, ax = plt.subplots(figsize=(max(13.0, 1.45 * len(entries)), 4.8))
    for x, entry in enumerate(entries):
        rows = (folds[entry["set"]] if "set" in entry else
                [r for s in entry["sets"].split() for r in folds[s]])
        diff = [r["default"] - r["lda"] for r in rows]
        ax.plot([x - 0.15] * len(diff), diff, "k.", ms=4, alpha=0.7)
        se = entry["default_minus_lda_se"] or 0.0
        colour = "tab:purple" if "pooled" in entry else "tab:blue"
        ax.errorbar(x, entry["default_minus_lda"], yerr=se, fmt="s", color=colour, ms=7,
                    capsize=4)
        ax.text(x + 0.12, entry["default_minus_lda"], f"{entry['default_minus_lda']:+.3f}",
                fontsize=7, va="center")
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.axhline(0.01, color="tab:orange", lw=1, ls="--", label="target: LDA + 0.01 (issue 8)")
    _confirmatory_line(names, (ax,))
    ax.axvline(len(names) - 0.5, color="grey", lw=0.8)
    ax.set_xticks(np.arange(len(entries)))
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_ylabel("default - LDA, held-out\nframe accuracy (same frames)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title("Does the default decoder (ours) beat the LDA baseline? Squares: mean over "
                 "folds, bars: +-1 standard error over folds; dots (left): folds"
                 + (" [quick]" if quick else ""), fontsize=10)
    fig.text(0.01, 0.01, "Right of the dashed line: confirmatory recordings (added after the "
             "decoder's last design change, the eighth pass's; used for no decision). Pooled: every "
             "fold of those recordings weighted equally, as issue 8's own table pools a public "
             "data set's folds over people (all are people of one public set;\nsession 2, 3 = "
             "the same person, band put on again). Two folds per recording make each bar crude; "
             "the pooled bars' standard errors treat folds as independent.", fontsize=7)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    save(fig, out / "difference.png", dpi=110)
    plt.close(fig)


def _scale_figure(rows, table, out, quick, save):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [t["set"] for t in table]
    titles = {"synthetic": "synthetic, 1-min calibration",
              "synthetic_short_repeated": "synthetic stress (set-2-like)",
              "real_60186": "real Myo excerpt (60186)",
              "real_10000": "real Myo, 2 repetitions (10000)",
              "real_10101": "real Myo (10101)",
              "real_19999": "real Myo (19999)",
              "real_6666_left": "real, left arm (6666)",
              "real_10101_s2": "real (10101 session 2)",
              "real_19999_s2": "real (19999 session 2)",
              "real_10101_s3": "real (10101 session 3)",
              "real_19999_s3": "real (19999 session 3)",
              "real_6666_left_s2": "left arm (6666 session 2)",
              "real_10000_s2": "real (10000 session 2)",
              "real_10000_s3": "real (10000 session 3)",
              "real_R03": "real (older folder 03)",
              "real_R40052_0": "real (older folder 40052-0)",
              **{f"real_{p}_s{k}": f"real ({p} session {k}, conf.)"
                 for p, k in (("12548", 1), ("12548", 2), ("12548", 3), ("40052", 1),
                              ("40052", 2))}}
    ncols = min(len(names), 4 if len(names) <= 8 else 5)
    nrows = -(-len(names) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.3 * ncols, 4.0 * nrows), squeeze=False)
    axes = axes.ravel()
    for axis in axes[len(names):]:
        axis.set_visible(False)
    for axis, name in zip(axes, names):
        mine = [r for r in rows if r["set"] == name]
        lda = next(t["lda"] for t in table if t["set"] == name)
        x = np.arange(len(mine))
        colours = ["tab:blue" if r["features"] == "auto" else "tab:cyan" for r in mine]
        axis.bar(x, [r["accuracy"] for r in mine], 0.7, color=colours, alpha=0.85)
        for xi, r in zip(x, mine):
            values = [float(v) for v in r["fold_accuracies"].split()]
            axis.plot([xi] * len(values), values, "k.", ms=3)
        axis.axhline(lda, color="tab:orange", lw=1.5, label="LDA baseline (same frames)")
        axis.axhline(lda + 0.01, color="tab:orange", lw=1, ls="--", label="LDA + 0.01 (target)")
        axis.set_xticks(x)
        short = {"logvar": "0.5", "logvar@0.4": "0.4", "logvar@0.3": "0.3",
                 "logvar@0.2": "0.2", "logvar+logvar@0.2": "0.5\n+0.2", "auto": "auto"}
        axis.set_xticklabels([short.get(r["features"], r["features"]) for r in mine],
                             fontsize=8)
        axis.set_xlabel("log-variance over the window's last ... s", fontsize=8)
        axis.set_title(titles.get(name, name), fontsize=9)
        # each panel's axis starts a little below its lowest fold or LDA, on a 0.02 grid
        low = min([lda] + [float(v) for r in mine for v in r["fold_accuracies"].split()])
        axis.set_ylim(np.floor((low - 0.01) * 50) / 50, 1.0)
    for axis in axes[::ncols]:
        axis.set_ylabel("held-out frame accuracy\n(axes do not start at 0)")
    axes[0].legend(loc="lower left", fontsize=7)
    fig.suptitle("Feature time scale of the default decoder (ours): log-variance over the whole "
                 "0.5 s window or its last 0.4/0.3/0.2 s, same frames and labels"
                 + (" [quick]" if quick else ""), fontsize=10)
    fig.text(0.01, 0.01, "Light bars: the scale fixed (0.5 = the whole window; 0.5+0.2 = both "
             "side by side), every other choice made on held-out repetitions, the rest gate "
             "on;\ndark bar 'auto': the default, which also chooses the scale on held-out "
             "repetitions of each calibration (never on the test folds). Dots: folds.",
             fontsize=7)
    fig.tight_layout(rect=(0, 0.05, 1, 0.95))
    save(fig, out / "scales.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="paper_figs/decoder_accuracy")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true")
    a = parser.parse_args()
    result = main(a.out, a.seed, a.quick)
    for row in result["table"]:
        print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()})
