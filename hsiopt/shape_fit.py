"""The swarm's positions turned back into an intention (S, s, theta, c): the loop of Fig. 1 closes.

:func:`fit_swarm_shape` is what the GUI shows as the current shape (panel 1) and what the next
plan starts from (:class:`hsiopt.interpreter.PlanExecution.current_shape`). hsiopt's construction;
the paper says only that the swarm's shape becomes the next current intention.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hsiopt.errors import InputError

__all__ = ["ShapeFit", "fit_swarm_shape"]


@dataclass(frozen=True)
class ShapeFit:
    """An intention fitted to the swarm's positions: what the swarm *is* (panel 1 of the GUI).

    Attributes
    ----------
    state : hsiopt.hid.dynamics.HIDState
        Polygon S (drawn units, placed so that the mean of its fill is the origin, as the
        planner's ``PlanStep.outline`` places it), scale s, rotation theta (radians) and
        centroid c (world units): the agents fill ``c + s R(theta) S``.
    residual : float
        RMS distance of the agents from the fitted formation ``c + s R(theta) z`` (world units);
        NaN when no reference slots were given.
    spacing : float
        Agent spacing of the shape in drawn units (of the reference slots, or the median
        nearest-neighbour distance of the normalised positions).
    polygon_from : {"reference", "hull"}
        Whether S is the reference polygon (the agents are where it puts them) or the convex
        hull of the normalised positions grown by half a spacing.
    """

    state: object
    residual: float
    spacing: float
    polygon_from: str

    def __repr__(self) -> str:
        from hsiopt._repr import short_repr

        return short_repr(self, state=self.state, residual=self.residual, spacing=self.spacing,
                          polygon_from=self.polygon_from)

    def to_dict(self) -> dict:
        return {
            "vertices": self.state.vertices.tolist(),
            "scale": self.state.scale,
            "theta_deg": float(np.degrees(self.state.theta)),
            "centroid": self.state.centroid.tolist(),
            "residual": self.residual,
            "spacing": self.spacing,
            "polygon_from": self.polygon_from,
        }


def fit_swarm_shape(positions, slots=None, polygon=None, tolerance: float = 0.5) -> ShapeFit:
    """Fit the intention (S, s, theta, c) that the swarm's positions stand for.

    Method (hsiopt's; the paper only says that the swarm's shape is shown back to the person):

    1. ``c`` is the mean of the positions (the formation is ``c + s R(theta) z`` with z centred).
    2. With reference ``slots`` z (agent i's slot of the formation it was last sent to),
       ``s`` and ``theta`` minimise ``sum_i ||p_i - c - s R(theta) z_i||^2``: the closed-form 2-D
       Procrustes similarity without reflection, ``theta = atan2(sum z_i x p_i, sum z_i . p_i)``
       and ``s = sum p_i . R(theta) z_i / sum ||z_i||^2`` (p_i centred).
    3. If the agents are that formation to within ``tolerance`` spacings (RMS residual
       ``<= tolerance * s * spacing``), S is the reference ``polygon``. Otherwise (the swarm is
       between two shapes) S is the convex hull of the normalised positions
       ``R(theta)^T (p_i - c) / s``, grown by half a spacing (the fill keeps the agents about half a
       spacing inside the boundary) and simplified to a quarter spacing (shapely).
    4. Without reference slots, ``s = 1`` and ``theta = 0`` and S is that hull.

    Parameters
    ----------
    positions : array_like, shape (M, 2)
        Agent positions p_i (world units), M >= 3.
    slots : array_like, shape (M, 2), optional
        Reference slots z, centred, row i for agent i (drawn units).
    polygon : array_like, shape (V, 2), optional
        The reference polygon in the frame of ``slots`` (required with ``slots``).
    tolerance : float
        Residual allowed for keeping the reference polygon, in agent spacings.

    Returns
    -------
    ShapeFit

    Raises
    ------
    InputError
        NaN/inf or wrong shapes; :class:`~hsiopt.errors.PolygonError` if the positions do not
        span a polygon (all agents on a line).
    """
    from hsiopt.errors import PolygonError
    from hsiopt.geometry import formation_positions, polygon_problem, rotation_matrix
    from hsiopt.hid.dynamics import HIDState
    from hsiopt.io import require_finite

    p = require_finite(positions, "swarm positions", (None, 2))
    if p.shape[0] < 3:
        raise InputError(f"a swarm shape needs at least 3 agents, got {p.shape[0]}")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise InputError(f"tolerance must be >= 0, got {tolerance!r}")
    c = p.mean(axis=0)
    pc = p - c
    if slots is not None:
        z = require_finite(slots, "reference slots", p.shape)
        z = z - z.mean(axis=0)
        if polygon is None:
            raise InputError("a reference polygon is needed with the reference slots")
        polygon = require_finite(polygon, "reference polygon", (None, 2))
        norm = float(np.sum(z * z))
        if norm == 0:
            raise InputError("the reference slots all coincide")
        dot = float(np.sum(z * pc))                                   # sum z_i . p_i
        cross = float(np.sum(z[:, 0] * pc[:, 1] - z[:, 1] * pc[:, 0]))  # sum z_i x p_i
        theta = float(np.arctan2(cross, dot))
        scale = float(np.hypot(dot, cross) / norm)
        if scale <= 0:
            raise PolygonError("the swarm's positions do not fit the reference formation")
        fitted = formation_positions(z, scale, theta)
        residual = float(np.sqrt(np.mean(np.sum((pc - fitted) ** 2, axis=1))))
        spacing = _median_spacing(z)
        if residual <= tolerance * scale * spacing:
            return ShapeFit(HIDState(polygon, scale, theta, c), residual, spacing, "reference")
    else:
        theta, scale, residual = 0.0, 1.0, float("nan")
        spacing = None
    normalised = pc @ rotation_matrix(theta) / scale  # R(theta)^T (p - c) / s, row-wise
    if spacing is None:
        spacing = _median_spacing(normalised)
    vertices = _hull_polygon(normalised, spacing)
    if vertices is None or polygon_problem(vertices) is not None:
        raise PolygonError("the swarm's positions do not span a polygon (the agents are on a line)")
    return ShapeFit(HIDState(vertices, scale, theta, c), residual, spacing, "hull")


def _median_spacing(points: np.ndarray) -> float:
    """Median nearest-neighbour distance (scipy's KD-tree)."""
    from scipy.spatial import cKDTree

    distances, _ = cKDTree(points).query(points, k=2)
    positive = distances[:, 1][distances[:, 1] > 0]
    return float(np.median(positive)) if positive.size else 0.0


def _hull_polygon(points: np.ndarray, spacing: float):
    """Convex hull of ``points`` grown by spacing / 2 and simplified; vertices (V, 2) or None."""
    from shapely import MultiPoint

    hull = MultiPoint([tuple(q) for q in points]).convex_hull
    if hull.geom_type != "Polygon" or spacing <= 0:
        return None
    grown = hull.buffer(spacing / 2, join_style="mitre").simplify(spacing / 4)
    if grown.geom_type != "Polygon" or grown.is_empty:
        return None
    return np.asarray(grown.exterior.coords, dtype=float)[:-1]
