"""Planner timings: HID solvers, DSLQR mode selection methods, whole plans (informational).

Issue 3 sets no time target for the planner; this script records where the time goes and compares
each DSLQR method against the per-step argmin (the baseline the DSLQR must reproduce here, because
modes only weight the constant coordinate of ``[h^e; 1]``), measured in the same run.

    python -m benchmarks.bench_planner
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _best_of(fn, repeat, *args, **kwargs):
    best = np.inf
    out = None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn(*args, **kwargs)
        best = min(best, time.perf_counter() - start)
    return best, out


def _per_step_argmin(costs):
    return np.argmin(np.where(np.isfinite(costs), costs, np.inf), axis=1)


def main() -> None:
    from hsiopt.hid.dynamics import lqr_casadi, lqr_riccati
    from hsiopt.hid.planner import select_modes
    from hsiopt.scenario import load_scenario

    x0 = np.random.default_rng(0).normal(size=12)
    t_ric, _ = _best_of(lqr_riccati, 20, None, None, 1.0, 100.0, 1500.0, 8, x0)
    t_cas, _ = _best_of(lqr_casadi, 3, None, None, 1.0, 100.0, 1500.0, 8, x0)
    print(f"HID LQR (d = 12, N = 8): riccati {t_ric * 1e3:.3f} ms, casadi QP {t_cas * 1e3:.1f} ms "
          f"(ratio {t_cas / t_ric:.0f}x)")

    for name in ("scenario_paper.json", "scenario_hid_pentagon.json"):
        scenario = load_scenario(ROOT / "examples" / name)
        t_plan, plan = _best_of(scenario.plan, 1)
        costs = plan.mode_costs[1:]
        t_base, base = _best_of(_per_step_argmin, 20, costs)
        print(f"{name}: M = {scenario.agents}, N = {scenario.horizon}, plan {t_plan:.2f} s; "
              f"per-step argmin baseline {t_base * 1e6:.1f} us")
        for method in ("pruned", "exact", "brute"):
            try:
                t, (modes, _) = _best_of(select_modes, 1, plan.hid, costs,
                                         method=method)
            except Exception as exc:  # noqa: BLE001 - report and go on
                print(f"  dslqr {method:6s}: failed ({type(exc).__name__}: {exc})")
                continue
            same = np.array_equal(modes, base)
            print(f"  dslqr {method:6s}: {t:.3f} s (x{t / t_base:.0f} of baseline), "
                  f"modes equal to per-step argmin: {same}")
        t_joint, joint = _best_of(replace(scenario, planner="joint").plan, 1)
        print(f"  joint planner: {t_joint:.2f} s, cost {joint.cost:.8g} vs sequential "
              f"{plan.cost:.8g} (joint <= sequential: {joint.cost <= plan.cost})")
    print("target: none in issue 3 (informational)")


if __name__ == "__main__":
    main()
