"""``hsiopt formation``: fill a polygon with exactly M agent slots (the behaviour specifier)."""

from __future__ import annotations

import argparse

from hsiopt.cli._common import add_agents_option, add_json_flag, emit

DESCRIPTION = """\
Fill a polygon with exactly M agent slots on a uniform square grid (Problem 2 of the paper) and
print the centred slots z (sum z_i = 0), the grid spacing and the offset (raw = z + offset).
The polygon keeps its units. Slots lie strictly inside (grid points on the boundary are not used).
"""

EPILOG = """\
examples:
  hsiopt formation --polygon "0,0;10,0;5,8" --agents 50 --json
  hsiopt formation --polygon-file S.csv --agents 500 --out Z.csv
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "formation",
        help="fill a polygon with exactly M agent slots (behaviour specifier)",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--polygon", metavar='"x1,y1;x2,y2;..."',
        help="polygon vertices in drawing order (any orientation, >= 3 vertices)",
    )
    source.add_argument(
        "--polygon-file", metavar="S.csv",
        help="CSV of polygon vertices, columns x, y (header row optional)",
    )
    add_agents_option(parser, "-M", required=True, help="number of agents M (integer >= 1)")
    parser.add_argument("--out", metavar="Z.csv",
                        help="write the centred slots as CSV (header x,y)")
    parser.add_argument("--raw", action="store_true",
                        help="with --out: write the uncentred slots (in the polygon's coordinates)")
    add_json_flag(parser)
    parser.set_defaults(handler=run, command_path="formation")


def run(args: argparse.Namespace) -> int:
    from hsiopt.cli._common import check_output_path
    from hsiopt.hid.formation import fill_polygon
    from hsiopt.io import parse_polygon, read_points_csv, write_points_csv

    if args.out:
        check_output_path(args.out, [args.polygon_file])
    if args.polygon is not None:
        vertices = parse_polygon(args.polygon)
    else:
        vertices = read_points_csv(args.polygon_file, columns=2, name="polygon vertices")
    fill = fill_polygon(vertices, args.n_agents)
    if args.out:
        write_points_csv(args.out, fill.raw_points if args.raw else fill.slots)
    payload = {
        "n_agents": fill.n_agents,
        "spacing": fill.spacing,
        "slots": fill.slots,
        "offset": fill.offset,
        "area": fill.area,
        "grid_count": fill.grid_count,
        "dropped": fill.dropped,
        "vertices": fill.vertices,
        # the pre-0.2 keys, kept beside the glossary's names
        "agents": fill.n_agents,
        "points": fill.slots,
        "grid_points": fill.grid_count,
    }
    if args.out:
        payload["out"] = args.out
        payload["raw"] = bool(args.raw)
    lines = [
        f"agents: {fill.n_agents}",
        f"spacing: {fill.spacing:.6g}  (sqrt(area/M) = {(fill.area / fill.n_agents) ** 0.5:.6g})",
        f"area: {fill.area:.6g}",
        f"offset: {fill.offset[0]:.6g}, {fill.offset[1]:.6g}",
        f"grid points inside: {fill.grid_count} ({fill.dropped} dropped nearest the boundary)"
        if fill.dropped else f"grid points inside: {fill.grid_count} (exact fit)",
    ]
    if args.out:
        lines.append(f"wrote {fill.n_agents} {'raw' if args.raw else 'centred'} points to {args.out}")
    elif fill.n_agents <= 20:
        lines.append("points (centred):")
        lines.extend(f"  {x:.6g}, {y:.6g}" for x, y in fill.slots)
    else:
        lines.append("points: use --out Z.csv or --json to get them")
    return emit(args, payload, text="\n".join(lines))
