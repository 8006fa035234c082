"""hsiopt: gesture-based human-swarm interaction for formation control.

After Suresh & Martinez, "Gesture based Human-Swarm Interactions for Formation Control using
interpreters" (IFAC-PapersOnLine 51(34), 2018).

``import hsiopt as hs`` gives the curated API below; every name is loaded when first used (PEP 562),
so ``import hsiopt`` itself imports nothing heavy. ``dir(hs)`` lists it; docs/api.md describes it and
docs/glossary.md fixes the name of every quantity (the paper's symbols, units where ambiguous).

Shapes and formations (Problem 2)
    validate_polygon, polygon_problem, polygon_area, rotation_matrix, rotate, formation_positions,
    fill_polygon, FormationFill, match_polygons, PolygonMatch
Graphs and costs
    DiskGraph, disk_graph, graph_from_edges, lambda2_normalized, lambda2_metropolis,
    algebraic_connectivity, logdet_G, connectivity_cost, communication_cost, operating_cost
Scenario, plan and execution (Problem 3, Fig. 1)
    Scenario, load_scenario, scenario_from_dict, HIDState, HIDTrajectory, hid_trajectory,
    plan_formation, Plan, PlanStep, execute_plan, interpret, PlanExecution, ExecutionResult,
    fit_swarm_shape, ShapeFit
Switched LQR
    SwitchedLQRProblem, SwitchedLQRSolution, load_problem (and :mod:`hsiopt.dslqr` for ``solve``,
    ``Mode``, ``random_problem``, certificates)
Controller and stability (Problem 4)
    FormationGoal, ControllerGains, SwarmState, initial_state, execute_goal, ExecutionTrace,
    analyze_stability, StabilityReport, theorem_bound, spectral_radius, kp_stability_scan;
    the per-agent runtime AgentController, AgentNode, AgentConfig (:mod:`hsiopt.swarm` for the
    Zenoh workers and ``launch``)
Decoder (Problem 1)
    GestureHMM, GestureDecoder, IntentionDecoder, FeatureSettings, emg_features, SyntheticArmband,
    calibration_schedule, split_blocks, ReplaySource, MyoBleSource, read_recording, decode_session,
    decode_recording, ArmDecoder, PointerEvent (and :mod:`hsiopt.myo` for the rest)
GUI (Problem 5)
    run_gui
Defaults, errors
    defaults, set_defaults, reset_defaults, HsioptError, InputError, FileFormatError, PolygonError,
    ProblemError, SolverError, DisconnectedGraphError, DeviceError, OutputError, ResourceLimitError

Subpackages (also loaded on first use): :mod:`hsiopt.graphs`, :mod:`hsiopt.swarm`,
:mod:`hsiopt.hid`, :mod:`hsiopt.dslqr`, :mod:`hsiopt.myo`, :mod:`hsiopt.gui`.
"""

__version__ = "0.1.0"

#: public name -> the module that defines it (``hsiopt.X`` is ``module.X``)
_EXPORTS = {
    # shapes and formations
    "validate_polygon": "hsiopt.geometry",
    "polygon_area": "hsiopt.geometry",
    "polygon_problem": "hsiopt.geometry",
    "fill_polygon": "hsiopt.hid.formation",
    "FormationFill": "hsiopt.hid.formation",
    "rotation_matrix": "hsiopt.geometry",
    "rotate": "hsiopt.geometry",
    "formation_positions": "hsiopt.geometry",
    "match_polygons": "hsiopt.hid.shapes",
    "PolygonMatch": "hsiopt.hid.shapes",
    # graphs and costs
    "DiskGraph": "hsiopt.graphs.disk",
    "disk_graph": "hsiopt.graphs.disk",
    "graph_from_edges": "hsiopt.graphs.disk",
    "lambda2_normalized": "hsiopt.graphs.spectral",
    "lambda2_metropolis": "hsiopt.graphs.spectral",
    "algebraic_connectivity": "hsiopt.graphs.spectral",
    "logdet_G": "hsiopt.graphs.costs",
    "connectivity_cost": "hsiopt.graphs.costs",
    "communication_cost": "hsiopt.graphs.costs",
    "operating_cost": "hsiopt.graphs.costs",
    # scenario, plan, execution
    "Scenario": "hsiopt.scenario",
    "load_scenario": "hsiopt.scenario",
    "scenario_from_dict": "hsiopt.scenario",
    "HIDState": "hsiopt.hid.dynamics",
    "HIDTrajectory": "hsiopt.hid.dynamics",
    "hid_trajectory": "hsiopt.hid.dynamics",
    "plan_formation": "hsiopt.hid.planner",
    "Plan": "hsiopt.hid.planner",
    "PlanStep": "hsiopt.hid.planner",
    "execute_plan": "hsiopt.interpreter",
    "interpret": "hsiopt.interpreter",
    "PlanExecution": "hsiopt.interpreter",
    "ExecutionResult": "hsiopt.interpreter",
    "fit_swarm_shape": "hsiopt.shape_fit",
    "ShapeFit": "hsiopt.shape_fit",
    # switched LQR
    "SwitchedLQRProblem": "hsiopt.dslqr.problem",
    "SwitchedLQRSolution": "hsiopt.dslqr.solve",
    "load_problem": "hsiopt.dslqr.problem",
    # controller and stability
    "FormationGoal": "hsiopt.swarm.controller",
    "ControllerGains": "hsiopt.swarm.controller",
    "SwarmState": "hsiopt.swarm.controller",
    "initial_state": "hsiopt.swarm.controller",
    "execute_goal": "hsiopt.swarm.controller",
    "ExecutionTrace": "hsiopt.swarm.controller",
    "analyze_stability": "hsiopt.swarm.stability",
    "StabilityReport": "hsiopt.swarm.stability",
    "theorem_bound": "hsiopt.swarm.stability",
    "spectral_radius": "hsiopt.swarm.stability",
    "kp_stability_scan": "hsiopt.swarm.stability",
    "AgentController": "hsiopt.swarm.agent",
    "AgentNode": "hsiopt.swarm.agent",
    "AgentConfig": "hsiopt.swarm.agent",
    # decoder
    "GestureHMM": "hsiopt.myo.gestures",
    "GestureDecoder": "hsiopt.myo.gesture_decoder",
    "IntentionDecoder": "hsiopt.myo.intention",
    "FeatureSettings": "hsiopt.myo.features",
    "emg_features": "hsiopt.myo.features",
    "SyntheticArmband": "hsiopt.myo.synthetic",
    "calibration_schedule": "hsiopt.myo.synthetic",
    "split_blocks": "hsiopt.myo.samples",
    "ReplaySource": "hsiopt.myo.replay",
    "MyoBleSource": "hsiopt.myo.ble",
    "read_recording": "hsiopt.myo.recording",
    "decode_session": "hsiopt.myo.pipeline",
    "decode_recording": "hsiopt.myo.pipeline",
    "ArmDecoder": "hsiopt.myo.kalman",
    "PointerEvent": "hsiopt.myo.events",
    # GUI
    "run_gui": "hsiopt.gui.app",
    # defaults
    "defaults": "hsiopt.config",
    "set_defaults": "hsiopt.config",
    "reset_defaults": "hsiopt.config",
    # errors
    "HsioptError": "hsiopt.errors",
    "InputError": "hsiopt.errors",
    "FileFormatError": "hsiopt.errors",
    "PolygonError": "hsiopt.errors",
    "ProblemError": "hsiopt.errors",
    "SolverError": "hsiopt.errors",
    "DisconnectedGraphError": "hsiopt.errors",
    "DeviceError": "hsiopt.errors",
    "OutputError": "hsiopt.errors",
    "ResourceLimitError": "hsiopt.errors",
}

_SUBPACKAGES = ("dslqr", "graphs", "gui", "hid", "myo", "swarm")

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    import importlib

    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    if name in _SUBPACKAGES:
        return importlib.import_module(f"hsiopt.{name}")
    raise AttributeError(f"module 'hsiopt' has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *_EXPORTS, *_SUBPACKAGES})
