"""``hsiopt demo``: fill a polygon with agents and drive a swarm there with the controller."""

from __future__ import annotations

from hsiopt.cli._common import (
    add_json_flag,
    emit,
    finite_float,
    nonnegative_int,
    positive_float,
    positive_int,
)

DEFAULT_POLYGON = "0,0;10,0;5,8"  # the paper's triangle, area 40


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="fill a polygon, run the formation controller, print the final errors",
        description=(
            "A small end-to-end run of Problems 2 and 4: fill POLYGON with M agents, scatter the "
            "swarm at random around the origin, and run the second-order JOR + dynamic-consensus "
            "controller until it holds the formation s*R(theta)*z + c."
        ),
    )
    parser.add_argument("--polygon", default=DEFAULT_POLYGON, help='vertices "x1,y1;x2,y2;..."')
    parser.add_argument("--agents", type=positive_int, default=50, help="number of agents M")
    parser.add_argument("--scale", type=positive_float, default=2.0, help="scaling s")
    parser.add_argument("--theta-deg", type=finite_float, default=30.0, help="rotation (degrees)")
    parser.add_argument("--centroid", default="20,10", help="commanded centroid 'x,y'")
    parser.add_argument("--radius", type=positive_float, default=None,
                        help="communication radius nu (default: 2.5 x the scaled agent spacing)")
    parser.add_argument("--alpha", type=positive_float, default=0.15, help="JOR gain alpha")
    parser.add_argument("--kp", type=positive_float, default=0.03, help="centroid gain k_p")
    parser.add_argument("--steps", type=positive_int, default=600, help="controller steps")
    parser.add_argument("--spread", type=positive_float, default=10.0,
                        help="side of the square the initial positions are drawn from")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the initial positions")
    add_json_flag(parser)
    parser.set_defaults(handler=run)


def run(args) -> int:
    import numpy as np

    from hsiopt.hid.formation import fill_polygon, validate_polygon
    from hsiopt.io import parse_pair, parse_polygon
    from hsiopt.swarm.controller import ControllerGains, FormationGoal, execute_goal, initial_state

    vertices = validate_polygon(parse_polygon(args.polygon))
    centroid = parse_pair(args.centroid, name="--centroid")
    fill = fill_polygon(vertices, args.agents)
    radius = args.radius if args.radius is not None else 2.5 * args.scale * fill.spacing
    rng = np.random.default_rng(args.seed)
    p0 = rng.uniform(-args.spread / 2, args.spread / 2, size=(args.agents, 2))
    goal = FormationGoal(
        shape=fill.points, scale=args.scale, theta=np.deg2rad(args.theta_deg),
        centroid=centroid, radius=radius,
    )
    _, trace = execute_goal(
        initial_state(p0), goal, ControllerGains(alpha=args.alpha, kp=args.kp), steps=args.steps,
    )
    ef, ec = trace.formation_error, trace.centroid_error
    size = args.scale * float(np.linalg.norm(fill.points))
    payload = {
        "agents": args.agents,
        "spacing": fill.spacing,
        "radius": radius,
        "steps": args.steps,
        "initial_formation_error": float(ef[0]),
        "final_formation_error": float(ef[-1]),
        "initial_centroid_error": float(ec[0]),
        "final_centroid_error": float(ec[-1]),
        "relative_formation_error": float(ef[-1] / size) if size > 0 else 0.0,
    }
    text = (
        f"filled {args.polygon!r} with {args.agents} agents (spacing {fill.spacing:.3g}); "
        f"radius nu = {radius:.3g}; alpha = {args.alpha}, k_p = {args.kp}\n"
        f"after {args.steps} steps:\n"
        f"  formation error e^f: {ef[0]:.4g} -> {ef[-1]:.3e}  "
        f"({payload['relative_formation_error']:.2e} of the formation size)\n"
        f"  centroid error  e^c: {ec[0]:.4g} -> {ec[-1]:.3e}"
    )
    return emit(args, payload, text)
