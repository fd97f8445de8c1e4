"""`cosim sweep`: a parameter study on Dask workers.

    cosim sweep STUDY.toml|NAME [--out DIR] [--workers N | --scheduler ADDRESS [--timeout S]]
                [--stop T] [--fmus DIR | --native] [--controller PATH.fmu]
                [--fmu INSTANCE=PATH.fmu ...] [--points] [--fresh] [--max-points N]
                [--no-plot] [--quiet]

Runs every point of the study (cosim.studies.study) on a LocalCluster of N worker processes
(default: one per core) or on the cluster of a running `dask scheduler`, and writes
DIR/NAME.csv (one row per point, as they finish), DIR/NAME.json and DIR/NAME.png. Running
it again resumes: points whose inputs did not change keep their rows. Ctrl-C keeps every
finished row, so does SIGTERM and a lost scheduler. Exit status: 0 every point completed;
1 some point failed, broke its bounds or could not be set up (its row says why), or the
scheduler was lost; 2 a problem with the study, its inputs or the scheduler address;
130 interrupted (143 by SIGTERM).
"""
from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser(
        "sweep", help="run a parameter study on Dask workers: DIR/NAME.csv, .json, .png",
        description=__doc__.split("\n\n")[1])
    p.add_argument("study", metavar="STUDY", help="a study file (.toml) or a shipped study "
                   "(cosim/studies/shipped/)")
    p.add_argument("--out", "-o", default="results", metavar="DIR",
                   help="results folder (default: %(default)s)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", "-n", type=int, metavar="N",
                       help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing cluster: its scheduler, e.g. tcp://host:8786")
    p.add_argument("--timeout", type=float, default=20.0, metavar="S",
                   help="seconds to wait for the scheduler to answer (default: %(default)g)")
    p.add_argument("--max-points", type=int, default=None, metavar="N",
                   help="refuse a study of more than N points (default: 100000)")
    p.add_argument("--native", action="store_true",
                   help="run the FMUs' native (C) builds where they exist")
    p.add_argument("--stop", type=float, metavar="T",
                   help="every point's stop time [s] instead of the study's (a shortened study)")
    p.add_argument("--fmus", metavar="DIR", dest="fmu_dir",
                   help="take the project FMUs from DIR/<model>.fmu instead of building them")
    p.add_argument("--controller", "-c", metavar="PATH.fmu",
                   help="every point with this controller FMU in place of the scenario's")
    p.add_argument("--fmu", action="append", dest="replace", metavar="INSTANCE=PATH.fmu",
                   help="every point with this FMU for INSTANCE (repeatable)")
    p.add_argument("--points", action="store_true",
                   help="also write each point's CSV and JSON (DIR/NAME/points/)")
    p.add_argument("--fresh", action="store_true",
                   help="run every point again, ignoring the rows of an earlier run")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    import cosim
    from cosim.cli import EXIT_FAILED, EXIT_OK, EXIT_USAGE
    if args.workers is not None and args.workers < 1:
        print(f"cosim sweep: error: --workers {args.workers}: expected at least 1",
              file=sys.stderr)
        return EXIT_USAGE
    if args.stop is not None and not args.stop > 0:
        print(f"cosim sweep: error: --stop {args.stop:g}: expected a time > 0 s", file=sys.stderr)
        return EXIT_USAGE
    if not args.timeout > 0:
        print(f"cosim sweep: error: --timeout {args.timeout:g}: expected seconds > 0",
              file=sys.stderr)
        return EXIT_USAGE
    if args.max_points is not None and args.max_points < 1:
        print(f"cosim sweep: error: --max-points {args.max_points}: expected at least 1",
              file=sys.stderr)
        return EXIT_USAGE
    limit = {} if args.max_points is None else {"max_points": args.max_points}
    try:
        study = cosim.load_study(args.study)
        outcome = cosim.sweep(study, Path(args.out), workers=args.workers,
                              scheduler=args.scheduler, stop=args.stop, fmus=args.fmu_dir,
                              fresh=args.fresh, progress=not args.quiet,
                              plot=not args.no_plot, points=True if args.points else None,
                              timeout=args.timeout, native=args.native,
                              controller=args.controller, replace=args.replace, **limit)
    except (cosim.StudyError, cosim.ScenarioError) as exc:
        print(f"cosim sweep: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:   # e.g. no scheduler at the address
        print(f"cosim sweep: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:    # before the first row: nothing written
        print("cosim sweep: interrupted before any point ran; nothing written",
              file=sys.stderr)
        return 130
    if outcome.scheduler_lost:
        kept = outcome.n_rows
        where = f" in {outcome.paths[0]}" if outcome.paths else ""
        print(f"cosim sweep: error: lost the scheduler at {outcome.scheduler_lost}: {kept} of "
              f"{outcome.total} points kept{where}; rerun to resume", file=sys.stderr)
        return EXIT_FAILED
    n = outcome.n_rows
    counts = {s: outcome.count(s) for s in ("completed", "failed", "outside-bounds", "error")}
    text = ", ".join(f"{v} {k}" for k, v in counts.items() if v)
    of = f"{n} of {outcome.total}" if n != outcome.total else f"{n}"
    where = (f"{outcome.ran} run in {outcome.elapsed_s:.1f} s on {outcome.workers} worker"
             f"{'s' * (outcome.workers != 1)}") if outcome.ran else "nothing to run"
    print(f"{study.name}: {of} points ({text}); {outcome.reused} kept from an earlier run; "
          f"{where}")
    for r in outcome.iter_rows():
        if r.get("status") != "completed" and r.get("error"):
            print(f"  point {r['index']}: {r['status']}: {r['error'][:300]}")
    print("results: " + ", ".join(str(p) for p in outcome.paths))
    if outcome.interrupted:
        by = " by SIGTERM" if outcome.interrupted_by == "SIGTERM" else ""
        print(f"cosim sweep: interrupted{by}; {n} finished rows kept in {outcome.paths[0]}; "
              f"run it again to resume", file=sys.stderr)
        return 143 if by else 130
    return EXIT_OK if counts["completed"] == n else EXIT_FAILED
