"""`cosim design`: the GII link-length optimisation, from the shell.

    cosim design [--region x=X0:X1,y=Y0:Y1,zeta=Z0:Z1] [--grid NXxNYxNZ] [--out DIR]
                 [--seed N] [--quick] [--no-figure] [--figure PATH]

Runs ``cosim.design.optimise`` (seeded: the same settings give the same geometry), prints the
geometry, its index and the worst points of the region, writes the parameter file (default:
``fmus/common/default_geometry.json``, the plant's and controller's defaults; with ``--out``:
``DIR/geometry.json``) and a figure of the conditioning over the workspace with the region
marked (``DIR/conditioning.png``, or ``results/design/conditioning.png`` under the current directory
without ``--out``). The region is the paper's task (``Region.from_task(Task.default())``)
unless ``--region`` overrides some of its ranges: x, y in metres, zeta in degrees.

Entry points: ``main(argv) -> int``; ``add_parser(subparsers)`` + ``run(args)`` for the
``cosim`` command; ``python -m cosim.cli.design``.
"""
from __future__ import annotations

import argparse
import math
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy and scipy: imported by the command, not by `cosim --help`
    from fmus.common.geometry import Task
    from cosim.design.gii import Region
    from cosim.design.optimise import Settings

#: The reduced settings of ``--quick`` (tests, a first look): coarse grid, small population.
QUICK = dict(grid=(4, 3, 2), popsize=10, maxiter=120)


def parse_region(text: str, base: Region) -> Region:
    """'x=0.24:0.32,y=0.13:0.175,zeta=-20:-10' (m, m, deg) -> Region; omitted keys keep ``base``."""
    from cosim.design.gii import DesignError
    kw = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, rng = item.partition("=")
        key = key.strip()
        if not sep or key not in ("x", "y", "zeta"):
            raise DesignError(f"--region item {item!r}: expected x=LO:HI, y=LO:HI or zeta=LO:HI "
                              "(x, y in m, zeta in deg)")
        try:
            lo, hi = (float(v) for v in rng.split(":"))
        except ValueError:
            raise DesignError(f"--region item {item!r}: the range must be two numbers LO:HI") from None
        if key == "zeta":
            lo, hi = math.radians(lo), math.radians(hi)
        kw[f"{key}_min"], kw[f"{key}_max"] = lo, hi
    return replace(base, **kw)


def parse_grid(text: str) -> tuple[int, int, int]:
    from cosim.design.gii import DesignError
    try:
        n = tuple(int(v) for v in text.lower().replace(",", "x").split("x"))
    except ValueError:
        n = ()
    if len(n) != 3 or min(n) < 1:
        raise DesignError(f"--grid {text!r}: expected three positive integers NXxNYxNZ, e.g. 7x5x3")
    return n


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("design", help="optimise the link lengths for the task region (GII)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _arguments(p)
    p.set_defaults(func=run)
    return p


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--region", help="task region ranges x=LO:HI,y=LO:HI,zeta=LO:HI (m, m, deg); "
                                    "default: the paper's task around Task.default()'s work point")
    p.add_argument("--grid", help="region samples NXxNYxNZ (default 7x5x3)")
    p.add_argument("--out", type=Path, help="write DIR/geometry.json and DIR/conditioning.png instead "
                                            "of the shipped default geometry file")
    p.add_argument("--seed", type=int, help="differential-evolution seed (default 7)")
    p.add_argument("--quick", action="store_true",
                   help=f"reduced grid and population for a quick look ({QUICK}); not for the shipped file")
    p.add_argument("--figure", type=Path, help="figure path (overrides the default location)")
    p.add_argument("--no-figure", action="store_true", help="skip the figure")


def settings_from_args(args, task: Task) -> Settings:
    from cosim.design.optimise import Settings
    s = Settings.default(task)
    region = s.region
    if args.quick:
        region = region.with_grid(*QUICK["grid"])
        s = replace(s, popsize=QUICK["popsize"], maxiter=QUICK["maxiter"])
    if args.grid:
        region = region.with_grid(*parse_grid(args.grid))
    if args.region:
        region = parse_region(args.region, region)
    s = replace(s, region=region)
    if args.seed is not None:
        s = replace(s, seed=args.seed)
    return s


def run(args) -> int:
    from fmus.common.geometry import DEFAULT_GEOMETRY_FILE, Task
    from cosim.design.gii import PARAMS, DesignError
    from cosim.design.optimise import optimise
    if args.quick and args.out is None:
        print("cosim design: error: --quick results are not written over the shipped default "
              f"geometry ({DEFAULT_GEOMETRY_FILE}); give --out DIR", file=sys.stderr)
        return 2
    if args.out is not None:  # before the optimisation's minutes, not after them
        from cosim import api
        try:
            api.check_out_dir(args.out)
        except api.OutDirError as e:
            print(f"cosim design: error: {e}", file=sys.stderr)
            return 2
    try:
        task = Task.default()
        settings = settings_from_args(args, task)
        t0 = time.perf_counter()
        result = optimise(settings)
        elapsed = time.perf_counter() - t0
    except DesignError as e:
        print(f"cosim design: error: {e}", file=sys.stderr)
        return 2
    from cosim.design import parameter_file
    g, ev = result.geometry, result.evaluation
    print(f"GII design over {settings.region.n_x}x{settings.region.n_y}x{settings.region.n_zeta} region "
          f"poses (x_T {settings.region.x_min:.4f}..{settings.region.x_max:.4f} m, y_T "
          f"{settings.region.y_min:.4f}..{settings.region.y_max:.4f} m, zeta "
          f"{math.degrees(settings.region.zeta_min):.1f}..{math.degrees(settings.region.zeta_max):.1f} deg), "
          f"{elapsed:.1f} s")
    for k in PARAMS:
        v = getattr(g, k)
        print(f"  {k:4s} = {math.degrees(v):9.4f} deg" if k == "psi" else f"  {k:4s} = {v:9.5f} m")
    print(f"  L10  = {g.L10:9.5f} m (fixed)")
    print(f"  GII = {ev.gii:.5f} (kinematic {ev.kinematic:.5f}, tip force {ev.force:.5f})")
    for name, (p, v) in ev.worst.items():
        print(f"  worst {name:14s} sigma = {v:.4g} at x_T = {p[0]:.4f} m, y_T = {p[1]:.4f} m, "
              f"zeta = {math.degrees(p[2]):.2f} deg")
    if args.out is not None:
        out_file, fig_file = Path(args.out) / "geometry.json", Path(args.out) / "conditioning.png"
    else:
        out_file, fig_file = DEFAULT_GEOMETRY_FILE, Path("results") / "design" / "conditioning.png"
    if args.figure is not None:
        fig_file = args.figure
    argv = getattr(args, "argv", None)
    if argv is None and sys.argv[1:2] == ["design"]:  # run through the `cosim` command
        argv = sys.argv[2:]
    command = "cosim design" + ("" if not argv else " " + " ".join(shlex.quote(a) for a in argv))
    try:
        parameter_file.write(result, out_file, task, command)
        print(f"wrote {out_file}")
        if not args.no_figure:
            from cosim.design import figure
            print(f"wrote {figure.plot(result, fig_file, task)}")
    except OSError as e:
        print(f"cosim design: error: cannot write {e.filename or out_file}: "
              f"{e.strerror or e}", file=sys.stderr)
        return 2
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="cosim design", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    _arguments(p)
    args = p.parse_args(argv)
    args.argv = argv
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
