"""Shared ``python -m studies.<name>`` entry point: ``run_module_main(main)``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def run_module_main(main, name: str) -> None:
    """Parse ``--out/--seed/--quick`` and call ``main(out_dir, seed, quick)``; print its summary."""
    parser = argparse.ArgumentParser(prog=f"python -m studies.{name}")
    parser.add_argument("--out", default=str(Path("paper_figs") / name))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    Path(args.out).mkdir(parents=True, exist_ok=True)
    summary = main(args.out, seed=args.seed, quick=args.quick)
    print(json.dumps(summary, indent=2, default=str))


def write_csv(path, header, rows) -> None:
    """Write ``rows`` under a ``header`` row to the CSV file ``path`` (the numbers behind a figure)."""
    import csv

    with Path(path).open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)
