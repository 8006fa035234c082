"""Benchmark of the behaviour specifier's fill (issue 2, section 6: M = 100 000 fill < 1 s).

Run: ``python -m benchmarks.bench_formation``. The baseline, measured in the same run, is one
vectorised shapely ``contains_xy`` over M points in the same polygon (prepared): the cost of a
single membership test of the answer, which any fill must at least pay once.
"""

from __future__ import annotations

import numpy as np

from benchmarks._timing import best_of

TARGET_SECONDS = 1.0
M = 100_000

SHAPES = {
    "paper triangle (area 40)": [(0, 0), (10, 0), (5, 8)],
    "concave L": [(0, 0), (4, 0), (4, 1), (1, 1), (1, 3), (0, 3)],
    "C (centroid outside)": [(0, 0), (3, 0), (3, 0.6), (0.6, 0.6), (0.6, 2.4), (3, 2.4), (3, 3), (0, 3)],
    "rectangle 3x1 (tie-break)": [(0, 0), (3, 0), (3, 1), (0, 1)],
    "200-gon star": None,
}


def _star(n: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = rng.uniform(0.5, 1.0, n)
    return np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])



def main() -> dict:
    import shapely
    from shapely.geometry import Polygon

    from hsiopt.hid.formation import fill_polygon

    results = {}
    print(f"fill_polygon with M = {M} (target < {TARGET_SECONDS:.1f} s); best of 3")
    for name, vertices in SHAPES.items():
        if vertices is None:
            vertices = _star()
        polygon = Polygon(vertices)
        shapely.prepare(polygon)
        lo, hi = np.min(vertices, axis=0), np.max(vertices, axis=0)
        sample = np.random.default_rng(1).uniform(lo, hi, size=(M, 2))
        t_base, _ = best_of(lambda p=polygon, s=sample: shapely.contains_xy(p, s[:, 0], s[:, 1]), 3)
        t_fill, fill = best_of(lambda v=vertices: fill_polygon(v, M), 3)
        assert fill.slots.shape == (M, 2), fill.slots.shape  # exactly M slots, as the target asks
        met = t_fill < TARGET_SECONDS
        results[name] = {"fill_s": t_fill, "baseline_s": t_base, "ratio": t_fill / t_base, "met": met,
                         "exact": fill.exact, "evaluations": fill.evaluations}
        print(
            f"  {name:28s} fill {t_fill * 1e3:8.1f} ms  baseline contains_xy(M) {t_base * 1e3:6.1f} ms  "
            f"ratio {t_fill / t_base:6.2f}  counts {fill.evaluations:3d}  "
            f"{'exact' if fill.exact else f'dropped {fill.dropped}'}  target {'met' if met else 'MISSED'}"
        )
    return results


if __name__ == "__main__":
    main()
