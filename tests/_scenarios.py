"""The small scenarios the tests share: 12 agents, a triangle to a rectangle, three radii.

``small_scenario``: the GUI, interpreter and GUI-safety tests; ``swarm_scenario``: the
decentralized agents' tests (a square target, explicit HID weights and gains, every step recorded).
"""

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


_SWARM = {
    "format_version": 1, "agents": 12,
    "current": {"vertices": [[0, 0], [4, 0], [2, 3]], "scale": 1.0, "theta_deg": 0.0,
                "centroid": [0.0, 0.0]},
    "desired": {"vertices": [[0, 0], [4, 0], [4, 4], [0, 4]], "scale": 2.0, "theta_deg": 40.0,
                "centroid": [6.0, 3.0]},
    "horizon": 3, "hid": {"Q": 1.0, "R": 100.0, "Qf": 1500.0}, "radii": [1.5, 3.0, 30.0],
    "kappa": [1e6, 0.05, 2e4], "alpha": 0.15, "kp": 0.03, "steps_per_goal": 30,
    "seed": 2, "initial_spread": 0.2, "record_every": 1,
}


def swarm_scenario(**overrides) -> dict:
    """A fresh copy of the agents' tests' scenario dict (file format 1), with ``overrides``."""
    return {**copy.deepcopy(_SWARM), **overrides}
