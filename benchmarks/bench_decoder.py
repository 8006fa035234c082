"""Gesture decoder timings against issue 4's targets.

- forward step (one feature frame through the online forward recursion) <= 0.2 ms (issue 11
  moved the recursion to hmmlearn's compiled forward pass: the step costs what it did, the batch
  filter is ~30-70x faster than the former frame-by-frame loop);
- training on a 1-minute calibration (features, held-out model selection over every candidate
  incl. Baum-Welch on each fold, final fit) < 2 s (issue 8). Since the third pass the default
  also chooses the feature scale (5 feature sets instead of 1); the second pass's default, one
  fixed feature set (``features="logvar"``), is timed in the same run as the baseline.

Baselines measured in the same run: the 5 x 5 log-sum-exp of the prediction in bare numpy (the
unavoidable core of one step), ``scipy.special.logsumexp`` of 5 values (the library call one might
use instead; slower than a whole step), hmmlearn's ``score`` per frame on the same frames, and
hmmlearn's own ``fit`` from its default k-means initialisation on the same features.

Run: ``python -m benchmarks.bench_decoder``.
"""

from __future__ import annotations

import warnings

import numpy as np

from benchmarks._timing import best_of


def main() -> dict:
    from hmmlearn import hmm
    from scipy.special import logsumexp

    from hsiopt.myo.features import FeatureStream
    from hsiopt.myo.gestures import GestureDecoder, GestureHMM
    from hsiopt.myo.synthetic import (
        calibration_schedule,
        random_schedule,
        random_session,
        synthesize_emg,
    )

    warnings.simplefilter("ignore")
    session = random_session(0)
    _, calibration, _ = synthesize_emg(calibration_schedule(), seed=1, session=session)
    _, live, _ = synthesize_emg(random_schedule(120.0, 2), seed=3, session=session)
    results = {}

    # ---- training
    model = GestureHMM()
    train = best_of(lambda: GestureHMM().fit_calibration(calibration), 3)[0]
    model.fit_calibration(calibration)
    _, Xcal = model.features(calibration)

    def hmmlearn_fit():
        m = hmm.GaussianHMM(5, "full", n_iter=10, random_state=0)
        m.fit(Xcal)

    base_fit = best_of(hmmlearn_fit, 3)[0]
    one_scale = best_of(lambda: GestureHMM(features="logvar").fit_calibration(calibration), 3)[0]
    results["train_s"] = train
    results["train_one_feature_set_s"] = one_scale
    print(f"training on 1 min calibration ({len(Xcal)} frames, {model.settings.features}/"
          f"{model.covariance_type}): {train * 1e3:8.1f} ms   target < 2000 ms: "
          f"{'met' if train < 2.0 else 'NOT met'}")
    print(f"  baseline hmmlearn GaussianHMM.fit (k-means init, 10 it.): {base_fit * 1e3:8.1f} ms"
          f"   ratio {train / base_fit:5.2f}")
    print(f"  baseline one fixed feature set (features='logvar', the second pass's default): "
          f"{one_scale * 1e3:8.1f} ms   ratio {train / one_scale:5.2f}")

    # ---- forward step
    _, X = model.features(live)
    decoder = GestureDecoder(model)

    def steps():
        decoder.reset()
        for x in X:
            decoder.step(x)

    step = best_of(steps, 5)[0] / len(X)
    values = np.random.default_rng(0).standard_normal(5)
    n_lse = 2000  # scipy logsumexp takes ~0.2 ms a call: 2000 calls x 5 repeats = 2 s
    lse = best_of(lambda: [logsumexp(values) for _ in range(n_lse)], 5)[0] / n_lse
    log_a = np.log(np.full((5, 5), 0.2))

    def numpy_core():  # the 5 x 5 log-sum-exp of the prediction, in bare numpy
        pred = values[:, None] + log_a
        top = pred.max(axis=0)
        return top + np.log(np.exp(pred - top).sum(axis=0))

    core = best_of(lambda: [numpy_core() for _ in range(n_lse)], 5)[0] / n_lse
    reference = model.to_hmmlearn()
    few = X[:200]
    score = best_of(lambda: [reference.score(few[i:i + 1]) for i in range(len(few))],
                     3)[0] / len(few)
    results["forward_step_ms"] = step * 1e3
    print(f"forward step ({len(X)} frames): {step * 1e6:8.1f} us/frame   target <= 200 us: "
          f"{'met' if step <= 2e-4 else 'NOT met'}")
    print(f"  baseline numpy 5x5 log-sum-exp (max, exp, sum, log): {core * 1e6:8.1f} us   ratio "
          f"{step / core:5.2f}")
    print(f"  baseline scipy logsumexp of 5 values: {lse * 1e6:8.1f} us   ratio "
          f"{step / lse:5.2f}")
    print(f"  baseline hmmlearn score of one frame: {score * 1e6:8.1f} us   ratio "
          f"{step / score:5.2f}")

    # ---- batch filtering (held-out scoring, model selection): one forward_filter call
    batch = best_of(lambda: model.filter(X), 5)[0] / len(X)
    results["filter_per_frame_us"] = batch * 1e6
    print(f"batch filter of the same {len(X)} frames (hmmlearn's forward pass in 64-frame calls): "
          f"{batch * 1e6:8.2f} us/frame   ratio to the online step {batch / step:5.3f}")

    # ---- streaming: raw EMG packets -> features -> forward
    packets = [live[i:i + 2] for i in range(0, len(live), 2)]

    def stream():
        s = FeatureStream(model.settings)
        d = GestureDecoder(model)
        for p in packets:
            for _, x in s.push(p):
                d.step(x)

    full = best_of(stream, 3)[0]
    seconds = len(live) / model.settings.rate
    results["stream_s_per_min"] = full / seconds * 60
    print(f"streaming {seconds:g} s of EMG in 2-sample packets (features + forward): "
          f"{full * 1e3:8.1f} ms = {full / seconds * 60 * 1e3:.1f} ms per minute of data "
          f"(real time x{seconds / full:.0f})")
    return results


if __name__ == "__main__":
    main()
