"""The intention being specified: desired shape S^d, rotation theta^d, scale s^d, centroid c^d.

This is the state behind the four interaction panels of the paper's Problem 5 (desired shape,
rotation, scaling, environment), without any drawing: the GUI's handlers call these methods and
the view draws what they hold, so everything here is testable without a figure.

Coordinates (hsiopt's choices; the paper gives no numbers):

- Panel positions are *fractions* ``(fx, fy)`` of a panel's axes, from its lower-left corner,
  each in [0, 1] (what SESSION.json holds).
- The desired-shape panel spans :data:`DESIRED_EXTENT` = x 0..10, y 0..10 drawn units, so a
  vertex clicked at ``(fx, fy)`` is ``(10 fx, 10 fy)``: an axis-aligned affine image of the
  fractions. hsiopt's example triangle ``(0,0), (10,0), (5,8)`` (area 40; the paper gives no
  vertices) fills the panel's width.
- theta^d = theta0 + (net scroll steps) x ``theta_step_deg`` (default 5 degrees per step).
- s^d = s0 x ``scale_step`` ** (net scroll steps) (default 1.1; a step down divides).
- The environment's fractions map linearly onto ``environment_limits`` = [xmin, xmax, ymin, ymax]
  (world units): ``c^d = (xmin + fx (xmax - xmin), ymin + fy (ymax - ymin))``.

Drawing rules (the paper's: fist = left click adds a vertex, spread = right click closes):
a left click adds a vertex to the drawing in progress (the last valid shape stays until the new
one closes); a right click closes the drawing, or clears the shape when nothing is being drawn.
A drawing with fewer than 3 vertices or one that crosses itself is refused with the reason in
:attr:`IntentionEditor.messages` and the last valid shape is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hsiopt.config import defaults
from hsiopt.errors import InputError

__all__ = ["DESIRED_EXTENT", "IntentionEditor", "IntentionSettings"]

#: Drawn units of the desired-shape panel: (xmin, xmax, ymin, ymax).
DESIRED_EXTENT = (0.0, 10.0, 0.0, 10.0)
# Net scale steps allowed either way: ``hs.defaults["limits.max_scale_steps"]`` (72; 1.1 ** 72 ~
# 1e3): beyond it the formation would vanish or leave the environment by orders of magnitude.


@dataclass(frozen=True)
class IntentionSettings:
    """Fixed parameters of the intention panels.

    Attributes
    ----------
    theta0_deg, scale0 : float
        theta^d and s^d before any scroll (the scenario's desired values by default).
    theta_step_deg : float
        Degrees per scroll step of the rotation panel.
    scale_step : float
        Factor per scroll step of the scaling panel (> 1).
    environment_limits : tuple of 4 floats
        (xmin, xmax, ymin, ymax) of the environment panel, world units.
    desired_extent : tuple of 4 floats
        (xmin, xmax, ymin, ymax) of the desired-shape panel, drawn units.
    """

    theta0_deg: float = 0.0
    scale0: float = 1.0
    theta_step_deg: float = 5.0
    scale_step: float = 1.1
    environment_limits: tuple[float, float, float, float] = (0.0, 100.0, 0.0, 100.0)
    desired_extent: tuple[float, float, float, float] = DESIRED_EXTENT

    def __post_init__(self):
        for name in ("theta0_deg", "scale0", "theta_step_deg", "scale_step"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) \
                    or not math.isfinite(value):
                raise InputError(f"{name} must be a finite number, got {value!r}")
        if self.scale0 <= 0:
            raise InputError(f"scale0 must be > 0, got {self.scale0!r}")
        if self.scale_step <= 1:
            raise InputError(f"scale_step must be > 1, got {self.scale_step!r}")
        if not 0 < self.theta_step_deg <= 180:
            raise InputError(f"theta_step_deg must be in (0, 180], got {self.theta_step_deg!r}")
        for name in ("environment_limits", "desired_extent"):
            box = tuple(float(v) for v in getattr(self, name))
            if len(box) != 4 or not all(map(math.isfinite, box)) or box[1] <= box[0] \
                    or box[3] <= box[2]:
                raise InputError(f"{name} must be [xmin, xmax, ymin, ymax] with xmin < xmax and "
                                 f"ymin < ymax, got {getattr(self, name)!r}")
            object.__setattr__(self, name, box)


def _fraction(fx: float, fy: float) -> tuple[float, float]:
    fx, fy = float(fx), float(fy)
    if not (0.0 <= fx <= 1.0 and 0.0 <= fy <= 1.0):
        raise InputError(f"panel fractions must be in [0, 1], got ({fx!r}, {fy!r})")
    return fx, fy


def _affine(points, box) -> np.ndarray:
    xmin, xmax, ymin, ymax = box
    f = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.column_stack([xmin + f[:, 0] * (xmax - xmin), ymin + f[:, 1] * (ymax - ymin)])


class IntentionEditor:
    """The intention panels' state (see the module docstring).

    Parameters
    ----------
    settings : IntentionSettings

    Attributes
    ----------
    drawing : list of (fx, fy)
        Vertices of the drawing in progress (panel fractions); empty when not drawing.
    panel_points : list of (fx, fy) or None
        The last valid closed shape (panel fractions), or None.
    theta_steps, scale_steps : int
        Net scroll steps of the rotation and scaling panels.
    centroid_point : (fx, fy) or None
        Last environment click (fractions).
    messages : dict
        Panel name -> the latest explanation shown in that panel ("" when none).
    """

    def __init__(self, settings: IntentionSettings | None = None):
        self.settings = settings if settings is not None else IntentionSettings()
        self.drawing: list[tuple[float, float]] = []
        self.panel_points: list[tuple[float, float]] | None = None
        self.theta_steps = 0
        self.scale_steps = 0
        self.centroid_point: tuple[float, float] | None = None
        self.messages = {"desired": "", "rotation": "", "scaling": "", "environment": ""}

    # ------------------------------------------------------------------ the desired shape
    def add_vertex(self, fx: float, fy: float) -> None:
        """Left click (fist) in the desired panel: add a vertex to the drawing."""
        point = _fraction(fx, fy)
        if self.drawing and self.drawing[-1] == point:
            return  # a double click on the same spot adds nothing
        self.drawing.append(point)
        self.messages["desired"] = ""

    def right_click(self) -> str:
        """Right click (spread): close the drawing, or clear the closed shape.

        Returns
        -------
        str
            ``"closed"`` (a new valid shape), ``"refused"`` (the drawing was invalid; the last
            valid shape is kept), ``"cleared"`` (the shape was removed) or ``"nothing"``.
        """
        from hsiopt.geometry import polygon_problem

        if self.drawing:
            points, self.drawing = self.drawing, []
            if len(points) < 3:
                why = f"needs at least 3 vertices (got {len(points)})"
            else:
                why = polygon_problem(_affine(points, self.settings.desired_extent))
            if why is not None:
                kept = "; kept the last shape" if self.panel_points else ""
                self.messages["desired"] = f"shape refused: {why}{kept}"
                return "refused"
            self.panel_points = points
            self.messages["desired"] = ""
            return "closed"
        if self.panel_points is not None:
            self.panel_points = None
            self.messages["desired"] = "shape cleared"
            return "cleared"
        self.messages["desired"] = "nothing to close: left click to add vertices"
        return "nothing"

    @property
    def vertices(self) -> np.ndarray | None:
        """S^d in drawn units (world units at scale 1), shape (V, 2), or None."""
        if self.panel_points is None:
            return None
        return _affine(self.panel_points, self.settings.desired_extent)

    @property
    def drawing_vertices(self) -> np.ndarray:
        """The drawing in progress in drawn units, shape (k, 2)."""
        return _affine(self.drawing, self.settings.desired_extent)

    # ------------------------------------------------------------------ rotation and scale
    def rotate(self, step: int) -> None:
        """Scroll in the rotation panel: theta^d += step x theta_step_deg."""
        self.theta_steps += _step(step)

    def rescale(self, step: int) -> None:
        """Scroll in the scaling panel: s^d *= scale_step ** step (within ``limits.max_scale_steps``)."""
        new = self.scale_steps + _step(step)
        most = defaults["limits.max_scale_steps"]
        if abs(new) > most:
            self.messages["scaling"] = f"limit reached ({most} steps either way)"
            return
        self.scale_steps = new
        self.messages["scaling"] = ""

    @property
    def theta_deg(self) -> float:
        """theta^d in degrees."""
        return self.settings.theta0_deg + self.theta_steps * self.settings.theta_step_deg

    @property
    def scale(self) -> float:
        """s^d."""
        return self.settings.scale0 * self.settings.scale_step ** self.scale_steps

    # ------------------------------------------------------------------ the centroid
    def set_centroid(self, fx: float, fy: float) -> bool:
        """Left click in the environment: c^d there. Returns whether a valid shape exists (only
        then can the interpreter start); otherwise the environment panel says so."""
        self.centroid_point = _fraction(fx, fy)
        if self.panel_points is None:
            self.messages["environment"] = ("no desired shape yet: draw one in panel 2 "
                                            "(left clicks, then a right click to close it)")
            return False
        self.messages["environment"] = ""
        return True

    @property
    def centroid(self) -> np.ndarray | None:
        """c^d in world units, shape (2,), or None."""
        if self.centroid_point is None:
            return None
        return _affine(self.centroid_point, self.settings.environment_limits)[0]

    def world_of(self, fx: float, fy: float) -> np.ndarray:
        """World point of an environment fraction (no state change)."""
        return _affine((fx, fy), self.settings.environment_limits)[0]

    # ------------------------------------------------------------------ outputs
    def desired_state(self):
        """The intention as a :class:`hsiopt.hid.dynamics.HIDState` (needs a shape and c^d)."""
        from hsiopt.hid.dynamics import HIDState

        if self.vertices is None or self.centroid is None:
            raise InputError("the intention needs a closed desired shape and a centroid")
        return HIDState(self.vertices, self.scale, math.radians(self.theta_deg), self.centroid)

    def desired_dict(self) -> dict:
        """The scenario's ``"desired"`` entry (JSON numbers)."""
        return {
            "vertices": self.vertices.tolist(),
            "scale": self.scale,
            "theta_deg": self.theta_deg,
            "centroid": self.centroid.tolist(),
        }

    def to_dict(self) -> dict:
        """RESULT.json's ``"intention"``."""
        s = self.settings
        return {
            "vertices": None if self.vertices is None else self.vertices.tolist(),
            "panel_points": None if self.panel_points is None else [list(p) for p in self.panel_points],
            "theta_deg": self.theta_deg,
            "theta0_deg": s.theta0_deg,
            "theta_step_deg": s.theta_step_deg,
            "theta_steps": self.theta_steps,
            "scale": self.scale,
            "scale0": s.scale0,
            "scale_step": s.scale_step,
            "scale_steps": self.scale_steps,
            "centroid": None if self.centroid is None else self.centroid.tolist(),
            "centroid_point": None if self.centroid_point is None else list(self.centroid_point),
            "environment_limits": list(s.environment_limits),
            "desired_extent": list(s.desired_extent),
        }


def _step(step) -> int:
    if step not in (1, -1) or isinstance(step, bool):
        raise InputError(f"a scroll step is +1 or -1, got {step!r}")
    return int(step)
