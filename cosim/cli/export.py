"""`cosim export`: the whole system of a scenario as one SSP 1.0 archive.

    cosim export NAME|FILE [--out DIR] [--set INSTANCE.PARAM=VALUE ...] [--environment ENV]
                 [--stop T] [--algorithm A] [--coupling C] [--fmus DIR] [--native]
                 [--fmu [--pythonfmu]]

Writes DIR/NAME.ssp: SystemStructure.ssd (components, typed connectors, every connection,
the parameters and constant inputs as a parameter set, units, the default experiment with
the step size in libcosim's annotation), the FMUs under resources/, and the scenario's
metrics, record and expectations in extra/cosim-scenario.toml; beside the default SSD,
SystemStructure-system-connectors.ssd, the same system with connectors of its own (`cosim
run NAME.ssp/SystemStructure-system-connectors.ssd`). libcosim, Ecos, FMPy and `cosim
run/check/compare/bench NAME.ssp` read it. With --fmu, also DIR/NAME.fmu: the same
system as one FMI 2.0 co-simulation FMU (an FMU container, the native FMUs inside unless
--pythonfmu or --fmus DIR), for tools that import single FMUs; `cosim run NAME.fmu` scores it
against the scenario's [expect]. Exit status: 0 written, 2 bad input.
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
    _scenario_options(p, fmu_option=False)
    p.add_argument("--fmu", action="store_true",
                   help="also write DIR/NAME.fmu: the whole system as one FMU (the native "
                        "FMUs inside, built on demand)")
    p.add_argument("--pythonfmu", action="store_true",
                   help="with --fmu: embed the PythonFMU builds instead of the native ones "
                        "(the host then needs Python with pythonfmu's runtime)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="3: the SSP's components are the FMI 3.0 native FMUs (built on "
                        "demand into build/fmus-native-fmi3/)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from cosim import api
    from cosim.cli import EXIT_OK, _load
    if args.fmu and not (args.pythonfmu or args.fmu_dir):
        args.native = True   # the one FMU embeds the native FMUs (cosim.api.export)
    sc = _load(args, args.scenario)
    path = api.export(sc, Path(args.out), fmus=args.fmu_dir, native=args.native,
                      fmu=args.fmu, pythonfmu=args.pythonfmu, fmi=args.fmi)
    if args.fmu:
        print(f"{sc.name}: wrote {path.with_suffix('.ssp')}")
    print(f"{sc.name}: wrote {path}")
    return EXIT_OK
