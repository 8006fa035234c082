"""The small scenario the GUI and interpreter tests run: 12 agents, triangle to rectangle, three radii."""

import copy

_SMALL = {
    "format_version": 1,
    "agents": 12,
    "current": {"vertices": [[0, 0], [4, 0], [2, 3]], "scale": 1.0, "theta_deg": 0.0,
                "centroid": [0.0, 0.0]},
    "desired": {"vertices": [[0, 0], [4, 0], [4, 3], [0, 3]], "scale": 2.0, "theta_deg": 30.0,
                "centroid": [6.0, 2.0]},
    "horizon": 3,
    "radii": [1.6, 3.0, 30.0],
    "kappa": [1e6, 0.05, 2e4],
    "steps_per_goal": 40,
    "record_every": 10,
}


def small_scenario(**overrides) -> dict:
    """A fresh copy of the scenario dict (file format 1, still read), with ``overrides`` applied."""
    return {**copy.deepcopy(_SMALL), **overrides}
