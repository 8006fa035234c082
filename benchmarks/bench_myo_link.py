"""Cost of the Myo driver's sequencing per notification (issue 16), against the clock it replaced.

Issue 16 sets no speed target; this checks that using the characteristic as a sequence number,
holding late packets and reordering does not make the driver a load: the band sends 150
notifications a second. Both clocks get the same 60 s of EMG notifications (100/s, 7.5 ms
connection events, 2 % lost at random); the baseline is the pre-issue-16 clock
(``studies._legacy_myo_clock``) on the same stream, in the same run.

Run: ``python -m benchmarks.bench_myo_link``.
"""

from __future__ import annotations

import numpy as np

from benchmarks._timing import best_of


def main() -> dict:
    from hsiopt.myo.link import SampleClock
    from studies._legacy_myo_clock import LegacySampleClock

    rng = np.random.default_rng(0)
    n = 6000  # 60 s of EMG notifications
    ready = (2 * np.arange(n) + 1) * 0.005
    arrival = np.ceil(ready / 0.0075) * 0.0075 + rng.exponential(3e-4, n)
    arrival = np.maximum.accumulate(arrival)
    kept = [(float(arrival[k]), int(k % 4), bytes([k % 256, k // 256 % 256]))
            for k in np.flatnonzero(rng.random(n) >= 0.02)]

    def current():
        clock = SampleClock(200.0, cycle_length=4)
        for a, channel, key in kept:
            clock.push(a, 2, None, channel=channel, key=key)
        clock.flush()

    def legacy():
        clock = LegacySampleClock(200.0)
        for a, _, _ in kept:
            clock.push(a, 2, None)
        clock.flush()

    t_new = best_of(current, 5)[0]
    t_old = best_of(legacy, 5)[0]
    per_new = 1e6 * t_new / len(kept)
    per_old = 1e6 * t_old / len(kept)
    results = {
        "notifications": len(kept),
        "current_us_per_notification": per_new,
        "legacy_us_per_notification": per_old,
        "ratio": t_new / t_old,
        "core_fraction_at_150_per_s": 150 * per_new * 1e-6,
    }
    print(f"{len(kept)} EMG notifications (60 s, 2 % lost): current {per_new:.1f} us each, "
          f"pre-issue-16 clock {per_old:.1f} us each (ratio {t_new / t_old:.2f}); at 150 "
          f"notifications/s the current one uses {100 * results['core_fraction_at_150_per_s']:.2f} "
          f"% of a core")
    return results


if __name__ == "__main__":
    main()
