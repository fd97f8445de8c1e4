"""`cosim compare`: the co-simulation of a scenario against its monolithic reference (docs/fidelity.md).

    cosim compare NAME|FILE [--out DIR] [--set INSTANCE.PARAM=VALUE ...] [--environment ENV]
                  [--stop T] [--algorithm A] [--coupling C] [--fmus DIR] [--quantised]
                  [--method LSODA] [--rtol 1e-6] [--atol 1e-9] [--no-plot] [--quiet]

Runs the scenario as the co-simulation of its FMUs and as one simulation of the same model
code (cosim.reference.model), and writes DIR/NAME.compare.json (max_force_difference [N],
max_position_difference [m], max_deflection_difference [rad] over the scenario's error
window, the same over the whole run, the bounds and the run facts) and DIR/NAME.compare.png
(both runs and their difference). The sensors are exact in both runs unless --quantised
(see cosim.reference.fidelity for why). Exit status: 0 within the bounds, 1 outside them or a run
failed, 2 a problem with the inputs.
"""
from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    from cosim.cli import _scenario_options
    p = subparsers.add_parser(
        "compare", help="co-simulation against the monolithic reference: "
                        "DIR/NAME.compare.json and .png", description=__doc__.split("\n\n")[1])
    p.add_argument("scenario", metavar="NAME|FILE",
                   help="a shipped scenario (cosim list) or a .toml file")
    _scenario_options(p)
    p.add_argument("--quantised", action="store_true",
                   help="keep the plant's encoder quantisation and F/T noise as the scenario "
                        "sets them (default: exact sensors in both runs)")
    p.add_argument("--method", default="LSODA", help="reference solver (solve_ivp method; "
                                                      "default %(default)s)")
    p.add_argument("--rtol", type=float, default=1e-6, help="reference relative tolerance "
                                                            "(default %(default)g)")
    p.add_argument("--atol", type=float, default=1e-9, help="reference absolute tolerance on "
                                                            "the state (default %(default)g)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def _mm(v):
    return "-" if v is None else f"{v * 1e3:.4g} mm"


def _n(v):
    return "-" if v is None else f"{v * 1e3:.4g} mN"


def run(args) -> int:
    from cosim import api
    from cosim.cli import EXIT_FAILED, EXIT_OK, _load
    sc = _load(args, args.scenario)
    cmp = api.compare(sc, exact=not args.quantised, method=args.method, rtol=args.rtol,
                      atol=args.atol, fmus=args.fmu_dir, progress=not args.quiet,
                      out=Path(args.out), plot=not args.no_plot)
    paths = cmp.paths
    w, b, whole = cmp.window, cmp.bounds, cmp.whole_run
    win = w.get("window")
    span = f"t = {win[0]:g} .. {win[1]:g} s" if win else "-"
    print(f"{sc.name}: co-simulation ({cmp.cosim.coupling}, {cmp.cosim.wall_time_s:.2f} s) vs "
          f"monolithic reference ({cmp.reference.algorithm}, {cmp.reference.wall_time_s:.1f} s), "
          f"{cmp.sensors} sensors")
    rows = [("", f"over {span}", "whole run", "bound"),
            ("max force difference", _n(w.get("max_force_difference")),
             _n(whole.get("max_force_difference")), _n(b["max_force_difference"])),
            ("max position difference", _mm(w.get("max_position_difference")),
             _mm(whole.get("max_position_difference")), _mm(b["max_position_difference"])),
            ("max deflection difference",
             "-" if w.get("max_deflection_difference") is None
             else f"{w['max_deflection_difference'] * 1e3:.4g} mrad",
             "-" if whole.get("max_deflection_difference") is None
             else f"{whole['max_deflection_difference'] * 1e3:.4g} mrad", "-")]
    width = [max(len(r[i]) for r in rows) for i in range(4)]
    for r in rows:
        print("  " + "  ".join(c.ljust(width[i]) for i, c in enumerate(r)).rstrip())
    failures = cmp.failures()
    for f in failures:
        print(f"  - {f}")
    print("results: " + ", ".join(str(p) for p in paths))
    for n in cmp.notes:
        print(f"warning: {n}", file=sys.stderr)
    if not cmp.cosim.completed or not cmp.reference.completed:
        bad = cmp.cosim if not cmp.cosim.completed else cmp.reference
        print(f"error: {bad.error}", file=sys.stderr)
    return EXIT_OK if not failures else EXIT_FAILED
