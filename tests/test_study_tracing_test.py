"""studies/tracing_test.py in quick mode: files, table shape, metrics against shapely."""

import csv
import json

import numpy as np
import pytest
from shapely.geometry import LinearRing, Point

from studies import tracing_test


def test_metrics_against_shapely_and_brute_force():
    vertices = tracing_test.target_pentagon()
    rng = np.random.default_rng(0)
    points = rng.uniform(0.0, 1.0, size=(200, 2))
    ring = LinearRing(vertices)
    expected = [ring.distance(Point(p)) for p in points]
    np.testing.assert_allclose(tracing_test.distance_to_polygon(points, vertices), expected, atol=1e-12)
    # arc position: shapely's project measures along the ring from vertex 0 in vertex order
    near = points[:50] * 0.05 + vertices[0] * 0.95  # points close to the ring, around vertex 0
    np.testing.assert_allclose(
        np.mod(tracing_test.perimeter_position(near, vertices) + 1e-9, ring.length) - 1e-9,
        [ring.project(Point(p)) for p in near], atol=1e-9,
    )
    # 3.5 loops counter-clockwise on the boundary, then 3 loops back: 3 and 0 loops
    from hsiopt.myo.arm_motion import point_on_polygon

    s = np.linspace(0.0, 3.5 * ring.length, 2000)
    assert tracing_test.loops_completed(point_on_polygon(vertices, s), vertices) == 3
    back = np.concatenate([s, s[-1] - s])
    assert tracing_test.loops_completed(point_on_polygon(vertices, back), vertices) == 0


def test_quick_run_writes_figure_table_and_traces(tmp_path):
    summary = tracing_test.main(tmp_path, seed=1, quick=True)
    for name in summary["files"]:
        assert (tmp_path / name).is_file()
    assert (tmp_path / "tracing_test.png").stat().st_size > 10_000
    rows = list(csv.DictReader(open(tmp_path / "tracing_table.csv")))
    assert len(rows) == 5
    for row in rows:
        for side in ("mouse", "wearable"):
            avg = float(row[f"{side}_avg_error"])
            total = float(row[f"{side}_total_error"])
            assert 0 < avg < 0.1
            assert total == pytest.approx(avg * int(row["samples"]), rel=2e-3)
        assert int(row["mouse_loops"]) >= 1
        assert float(row["wearable_decoder_rms"]) < 0.05
    traces = list(csv.DictReader(open(tmp_path / "tracing_traces.csv")))
    assert len(traces) == 2 * 5 * int(rows[0]["samples"])
    saved = json.loads((tmp_path / "tracing_summary.json").read_text())
    assert saved["mouse"]["loops"] == summary["mouse"]["loops"]
    # the mouse user is faster and more accurate on average, as in the paper
    assert summary["mouse"]["mean_loops"] >= summary["wearable"]["mean_loops"]
    assert summary["mouse"]["mean_avg_error"] < summary["wearable"]["mean_avg_error"]
