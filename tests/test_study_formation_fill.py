"""The formation_fill study (paper's "Formation Specifier" figure) runs in quick mode."""

import csv
import json

import numpy as np
import shapely
from shapely.geometry import Polygon

from hsiopt.io import read_points_csv
from studies import formation_fill


def test_formation_fill_quick(tmp_path):
    summary = formation_fill.main(str(tmp_path), seed=3, quick=True)
    for name in ("formation_fill.png", "fill_spacing.png", "fill_spacing.csv", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    assert summary["format_version"] == 1
    m = summary["agents"]
    for shape, info in summary["shapes"].items():
        vertices = read_points_csv(tmp_path / f"formation_fill_{shape}_vertices.csv")
        points = read_points_csv(tmp_path / f"formation_fill_{shape}_points.csv")
        polygon = Polygon(vertices)
        assert points.shape == (m, 2)
        assert bool(np.all(shapely.covers(polygon, shapely.points(points))))
        assert info["area"] == polygon.area
        assert 0.7 < info["spacing"] / np.sqrt(polygon.area / m) < 1.3
    assert summary["shapes"]["triangle"]["area"] == 40.0
    with (tmp_path / "fill_spacing.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 3 * len(summary["sweep_agents"])
    for row in rows:
        assert int(row["grid_count"]) - int(row["dropped"]) == int(row["agents"])
