"""Benchmark the controller's cost per sample against one Pinocchio regressor call.

Usage::

    PYTHONPATH=. python benchmarks/bench.py [--robots planar_elbow ur5 panda] [--repeats 15] [--binding]
        [--default-only] [--kernel numba|numpy] [--scaling] [--json FILE]

Prints the tables of :func:`elbowsat.bench.table.format_table` (and, with ``--scaling``, of
:func:`elbowsat.bench.scaling.format_scaling`); ``--json`` also writes the records and the versions
and machine they were measured on. Timings depend on the machine; nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from elbowsat.bench import DEFAULT_ROBOTS, environment, format_scaling, format_table, run_benchmark, run_scaling


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(DEFAULT_ROBOTS), help="robot names or URDF paths")
    parser.add_argument("--repeats", type=int, default=15, help="timed passes per figure (default 15)")
    parser.add_argument("--batch", type=int, default=50, help="calls per batch of Y and (16) (default 50)")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the records as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")
    parser.add_argument("--binding", action="store_true", help="replay only the <robot>_binding scenarios")
    parser.add_argument("--default-only", action="store_true", help="replay only the default scenarios")
    parser.add_argument("--kernel", choices=("auto", "numba", "numpy"), help="proposed's kernel")
    parser.add_argument("--scaling", action="store_true", help="also time generated chains of 2-30 joints")
    args = parser.parse_args(argv)

    def progress(message: str) -> None:
        if not args.quiet:
            print(message, file=sys.stderr, flush=True)

    binding = True if args.binding else (False if args.default_only else None)
    records = run_benchmark(
        args.robots, args.repeats, batch=args.batch, progress=progress, binding=binding, kernel=args.kernel
    )
    print(format_table(records))
    content = {"environment": environment(), "records": [r._asdict() for r in records]}
    if args.scaling:
        kernels = None if args.kernel in (None, "auto") else (args.kernel,)
        scaling = run_scaling(kernels=kernels, repeats=args.repeats, progress=progress)
        print()
        print(format_scaling(scaling))
        content["scaling"] = [r._asdict() for r in scaling]
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(content, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
