"""`cosim export`: the whole system of a scenario as one SSP 1.0 archive.

    cosim export NAME|FILE [--out DIR] [--set INSTANCE.PARAM=VALUE ...] [--environment ENV]
                 [--stop T] [--algorithm A] [--coupling C] [--fmus DIR]

Writes DIR/NAME.ssp: SystemStructure.ssd (components, typed connectors, every connection,
the parameters and constant inputs as a parameter set, units, the default experiment with
the step size in libcosim's annotation), the FMUs under resources/, and the scenario's
metrics, record and expectations in extra/cosim-scenario.toml. libcosim, FMPy and
`cosim run/check/compare/bench NAME.ssp` read it. Exit status: 0 written, 2 bad input.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    from cosim.cli import _scenario_options
    p = subparsers.add_parser(
        "export", help="the whole system as one SSP 1.0 file: DIR/NAME.ssp",
        description=__doc__.split("\n\n")[1])
    p.add_argument("scenario", metavar="NAME|FILE",
                   help="a shipped scenario (cosim list), a .toml or an .ssp file")
    _scenario_options(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from cosim import api
    from cosim.cli import EXIT_OK, _load
    sc = _load(args, args.scenario)
    path = api.export(sc, Path(args.out), fmus=args.fmu_dir)
    print(f"{sc.name}: wrote {path}")
    return EXIT_OK
