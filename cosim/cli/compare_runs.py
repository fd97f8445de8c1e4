"""`cosim compare-runs`: two or more runs overlaid in one figure, their metrics side by side.

    cosim compare-runs A.json B.json [C.json ...] [--out FIG.png] [--label NAME ...]

Each run is the JSON that `cosim run --out DIR` writes (DIR/NAME.json, its record DIR/NAME.csv
beside it); the first is the reference the others are read against, as the reference of
FMPy's plot_result. Prints the metrics in one column per run; with --out, writes the
figure: force, position, position error and deflection of every run, one colour each.
Exit status: 0 written, 2 a file that is not a run's results.
"""
from __future__ import annotations

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser(
        "compare-runs", help="overlay two or more runs (their DIR/NAME.json) in one figure, "
                             "metrics side by side", description=__doc__.split("\n\n")[1])
    p.add_argument("runs", nargs="+", metavar="RUN.json",
                   help="results of cosim run (DIR/NAME.json, the CSV beside it)")
    p.add_argument("--out", "-o", metavar="FIG.png", help="write the overlaid figure here")
    p.add_argument("--label", "-l", action="append", metavar="NAME",
                   help="a label per run, in order (default: the scenario and the FMUs "
                        "swapped in)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from cosim import api
    from cosim.cli import EXIT_OK
    cmp = api.compare_runs(args.runs, out=args.out, labels=args.label)
    print(cmp.table())
    if cmp.path is not None:
        print(f"figure: {cmp.path}")
    return EXIT_OK
