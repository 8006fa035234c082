"""Default values and limits of hsiopt: one home, one value each (after python-control's config).

:data:`defaults` maps ``"<module>.<name>"`` to a value. Functions whose parameter defaults to
``None`` read the entry when they run (:func:`get_param`), so :func:`set_defaults` changes them
everywhere at once, and the command line shows the same numbers in its ``--help``::

    >>> import hsiopt as hs
    >>> hs.defaults["controller.alpha"]
    0.15
    >>> hs.set_defaults("controller", alpha=0.2)
    >>> hs.defaults["controller.alpha"]
    0.2
    >>> hs.reset_defaults()
    >>> hs.defaults["controller.alpha"]
    0.15

Groups
------
``controller``  gains alpha, k_p of eq. (sc_ind), steps T per goal, recording interval
``hid``         the HID weights Q, R, Q_f (scalars mean multiples of I)
``costs``       kappa = (kappa1, kappa2, kappa3) of J_CON and J_COM
``planner``     planner, DSLQR method, slot assignment, joint planner's scale grid
``formation``   the fill's search budget
``limits``      the largest (smallest) input each computation accepts: beyond them it would take
                hours, exhaust memory, or lose its digits to rounding. Each says why at its entry.

The values marked *paper* are the paper's (Section "Simulation results"); the others are hsiopt's
choices, and :data:`SOURCES` says which is which. Every value is checked when it is set
(:mod:`hsiopt._validation`), so a default can never be NaN or of the wrong kind.

This module imports only the standard library.
"""

from __future__ import annotations

__all__ = ["defaults", "SOURCES", "DESCRIPTIONS", "set_defaults", "reset_defaults", "get_param",
           "constraint"]

# The constraints are written as short tags and built (hsiopt._validation) only when a default is
# set, so that reading a default -- as ``hsiopt --help`` does -- loads nothing but this table:
# "positive", "nonnegative", "count" (integer >= 1), "kappa" (three positive numbers), "weight"
# (a positive multiple of I), "fraction" (in (0, 1]), ("int", low, high), ("options", ...).
_POSITIVE, _NONNEGATIVE, _COUNT = "positive", "nonnegative", "count"

# key: (value, constraint, source, description)
_SPEC: dict[str, tuple] = {
    # ------------------------------------------------------------------ controller (Problem 4)
    "controller.alpha": (0.15, _POSITIVE, "paper", "JOR gain alpha of eq. (sc_ind)"),
    "controller.kp": (0.03, _NONNEGATIVE, "paper", "centroid feedback gain k_p"),
    "controller.steps_per_goal": (150, _COUNT, "hsiopt",
                                  "controller steps T per intermediate goal"),
    "controller.record_every": (10, _COUNT, "hsiopt", "keep positions every this many steps"),
    "controller.graph_from": ("target", ("options", "target", "current"), "hsiopt",
                              "graph of a mode from the target formation or the current positions"),
    # ------------------------------------------------------------------ HID (Problem 3)
    "hid.Q": (1.0, "weight", "paper", "state weight Q (multiple of I)"),
    "hid.R": (100.0, "weight", "paper", "input weight R (multiple of I)"),
    "hid.Qf": (1500.0, "weight", "paper", "terminal weight Q_f (multiple of I)"),
    # ------------------------------------------------------------------ graph costs
    "costs.kappa": ((1e6, 0.05, 2e4), "kappa", "paper",
                    "(kappa1, kappa2, kappa3) of J_CON = -kappa1 log det(kappa2 G), J_COM"),
    # ------------------------------------------------------------------ planner
    "planner.planner": ("sequential", ("options", "sequential", "joint"), "paper",
                        "'sequential' (the paper) or 'joint' (scale and modes together, hsiopt)"),
    "planner.dslqr_method": ("pruned", ("options", "brute", "exact", "pruned", "miqp"), "hsiopt",
                             "DSLQR method of the sequential mode selection"),
    "planner.assignment": ("squared", ("options", "distance", "squared"), "hsiopt",
                           "slot assignment metric: squared travel or total travel"),
    "planner.cost_index": ("target", ("options", "target", "paper"), "hsiopt",
                           "charge a mode on its target goal ('paper': on the goal it leaves)"),
    "planner.connectivity": ("logdet", ("options", "logdet", "lambda2", "kirchhoff"), "paper",
                             "J_CON's connectivity measure ('logdet' is the paper's)"),
    "planner.scale_grid": (160, ("int", 2, "limits.max_scale_grid"), "hsiopt",
                           "scale grid points per step of the joint planner"),
    # ------------------------------------------------------------------ formation fill
    "formation.max_evaluations": (200, _COUNT, "hsiopt",
                                  "grid counts the fill may evaluate before its tie-break rule"),
    # ------------------------------------------------------------------ limits
    "limits.max_coordinate": (1e150, _POSITIVE, "hsiopt",
                              "largest |x|, |y| of a vertex or position: squares stay finite"),
    "limits.min_extent": (1e-100, _POSITIVE, "hsiopt",
                          "smallest polygon extent: below it areas underflow"),
    "limits.min_relative_extent": (1e-9, _POSITIVE, "hsiopt",
                                   "smallest polygon extent / |coordinates| (float resolution)"),
    "limits.max_fill_agents": (10_000_000, _COUNT, "hsiopt",
                               "most slots of one polygon fill (memory of a few (M, 2) arrays)"),
    "limits.max_edges": (50_000_000, _COUNT, "hsiopt",
                         "most edges of a disk graph (about 1.2 GB of index arrays)"),
    "limits.max_scenario_agents": (10_000, _COUNT, "hsiopt",
                                   "most agents of a planned scenario (2000 plan in ~1 min)"),
    "limits.max_plan_horizon": (1000, _COUNT, "hsiopt", "longest planner horizon N"),
    "limits.max_radii": (100, _COUNT, "hsiopt", "most communication radii (modes) of a plan"),
    "limits.max_magnitude": (1e50, _POSITIVE, "hsiopt",
                             "largest |value| of a scenario's positions, scales, angles, weights"),
    "limits.max_joint_agents": (1000, _COUNT, "hsiopt",
                                "most agents of the joint planner (a graph per scale cell)"),
    "limits.max_spectral_agents": (3000, _COUNT, "hsiopt",
                                   "most agents of the dense 'lambda2'/'kirchhoff' J_CON"),
    "limits.max_scale_grid": (10_000, _COUNT, "hsiopt", "largest joint-planner scale grid"),
    "limits.max_controller_steps": (10_000_000, _COUNT, "hsiopt",
                                    "most controller steps of one execute_goal call"),
    "limits.max_frame_bytes": (2 * 1024**3, _COUNT, "hsiopt",
                               "most memory of the position frames one execution keeps"),
    "limits.max_centroid_ratio": (1e12, _POSITIVE, "hsiopt",
                                  "largest |centroid| / formation size (shape kept to ~4 digits)"),
    "limits.max_matrix_entry": (1e150, _POSITIVE, "hsiopt",
                                "largest |entry| of a DSLQR matrix or x0 (products overflow)"),
    "limits.max_dslqr_horizon": (1_000_000, _COUNT, "hsiopt", "longest DSLQR horizon N"),
    "limits.max_stack_entries": (250_000_000, _COUNT, "hsiopt",
                                 "most entries of a DSLQR per-step matrix stack (2 GB)"),
    "limits.max_set_size": (2 * 10**6, _COUNT, "hsiopt",
                            "most matrices of one exact switched Riccati set"),
    "limits.max_set_entries": (2 * 10**7, _COUNT, "hsiopt",
                               "most matrix entries of one exact Riccati set (160 MB)"),
    "dslqr.max_sequences": (10**6, _COUNT, "hsiopt",
                            "most mode sequences the brute-force solver enumerates"),
    "limits.max_stability_agents": (5000, _COUNT, "hsiopt",
                                    "most agents of the exact stability analysis (ARPACK)"),
    "limits.max_scan_points": (10_000, _COUNT, "hsiopt", "most k_p values of a stability scan"),
    "limits.max_gain": (1e100, _POSITIVE, "hsiopt", "largest controller gain of a scan"),
    "limits.max_scale_steps": (72, _COUNT, "hsiopt",
                               "most scroll steps of the GUI's scaling panel either way"),
    "limits.max_sweep_points": (1_000_000, _COUNT, "hsiopt", "most points of one sweep"),
    "limits.max_recorded_points": (50_000_000, _COUNT, "hsiopt",
                                   "most positions the swarm coordinator records"),
    "limits.max_session_seconds": (24 * 3600.0, _POSITIVE, "hsiopt", "longest GUI session, s"),
    "limits.max_session_events": (1_000_000, _COUNT, "hsiopt", "most events of a GUI session"),
    "limits.max_synthetic_seconds": (86400.0, _POSITIVE, "hsiopt",
                                     "longest synthetic recording made at once, s"),
    "limits.min_replay_speed": (1e-3, _POSITIVE, "hsiopt", "slowest replay, x real time"),
    "limits.max_replay_speed": (1e6, _POSITIVE, "hsiopt", "fastest replay, x real time"),
    "limits.max_replay_wall_seconds": (86400.0, _POSITIVE, "hsiopt",
                                       "longest wall-clock time of one replay, s"),
    "limits.max_text_bytes": (256 * 1024**2, _COUNT, "hsiopt", "largest text file read, bytes"),
    "limits.max_line_chars": (1024**2, _COUNT, "hsiopt", "longest line of a text file read"),
    "limits.max_number_chars": (4300, _COUNT, "hsiopt",
                                "most characters (digits) of a number in a file (Python's "
                                "int_max_str_digits)"),
    "limits.time_limit_s": (600.0, _NONNEGATIVE, "hsiopt",
                            "longest estimated run time, s (0 = none; HSIOPT_TIME_LIMIT_S "
                            "overrides)"),
    "limits.memory_fraction": (0.8, "fraction", "hsiopt",
                               "largest share of the available memory an estimate may claim"),
}

#: The current defaults, ``"<module>.<name>" -> value``. Change them with :func:`set_defaults`.
defaults: dict = {key: spec[0] for key, spec in _SPEC.items()}

#: Where each default comes from: ``"paper"`` (Suresh & Martinez 2018) or ``"hsiopt"``.
SOURCES: dict[str, str] = {key: spec[2] for key, spec in _SPEC.items()}

#: One line per default saying what it is (the glossary's table is generated from it).
DESCRIPTIONS: dict[str, str] = {key: spec[3] for key, spec in _SPEC.items()}


def set_defaults(module: str, **keywords) -> None:
    """Set default values of one group, e.g. ``set_defaults("controller", alpha=0.2)``.

    Parameters
    ----------
    module : str
        The group (``"controller"``, ``"hid"``, ``"costs"``, ``"planner"``, ``"formation"``,
        ``"limits"``).
    **keywords
        New values; each is checked like the parameter it stands for.

    Raises
    ------
    hsiopt.errors.InputError
        An unknown group or name, or a value the parameter does not accept (nothing is changed).
    """
    from hsiopt.errors import InputError

    groups = sorted({key.split(".")[0] for key in _SPEC})
    if module not in groups:
        raise InputError(f"unknown defaults group {module!r}; use one of {', '.join(groups)}")
    checked = {}
    for name, value in keywords.items():
        key = f"{module}.{name}"
        if key not in _SPEC:
            names = sorted(k.split(".", 1)[1] for k in _SPEC if k.startswith(module + "."))
            raise InputError(f"unknown default {key!r}; {module} has {', '.join(names)}")
        from hsiopt._validation import check_param

        value = check_param(value, key, constraint(key))
        checked[key] = tuple(value) if isinstance(value, list) else value
    defaults.update(checked)


def reset_defaults() -> None:
    """Restore every default to its initial value."""
    defaults.update({key: spec[0] for key, spec in _SPEC.items()})


def constraint(key: str):
    """The constraint of ``defaults[key]`` (:mod:`hsiopt._validation`), built from its tag."""
    from numbers import Integral, Real

    from hsiopt import _validation as v

    tag = _SPEC[key][1]
    if isinstance(tag, tuple):
        return v.Options(*tag[1:]) if tag[0] == "options" else v.Interval(Integral, *tag[1:])
    if tag == "kappa":
        return _kappa
    if tag == "weight":
        return _weight
    if tag == "fraction":
        return v.Interval(Real, 0, 1, closed="right")
    return {"positive": v.POSITIVE, "nonnegative": v.NONNEGATIVE, "count": v.COUNT}[tag]


def _kappa(value) -> bool:
    """three positive finite numbers (kappa1, kappa2, kappa3)"""
    from hsiopt._validation import POSITIVE

    return (isinstance(value, (tuple, list)) and len(value) == 3
            and all(POSITIVE.is_satisfied_by(k) for k in value))


def _weight(value) -> bool:
    """a positive finite number (a multiple of I)"""
    from hsiopt._validation import POSITIVE

    return POSITIVE.is_satisfied_by(value)


def get_param(module: str, name: str, value=None):
    """``value`` unless it is None, else the default ``defaults["<module>.<name>"]``."""
    return defaults[f"{module}.{name}"] if value is None else value
