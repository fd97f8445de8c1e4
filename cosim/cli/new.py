"""`cosim new controller`: a folder for a controller of your own, built and ready to test.

    cosim new controller NAME [--language python|c] [--out DIR] [--force]

Writes DIR/NAME/ (default ./NAME/): the controller's source (NAME.py, a PythonFMU slave, or
with --language c NAME.c on the project's FMI glue), its built NAME.fmu, a scenario of
rigid-30s's task and bounds with it, pytest.ini for the cosim pytest plugin, a GitHub
Actions workflow and a README whose two commands rebuild the FMU and run the tests
(docs/controllers.md). An existing folder is refused unless --force. Exit status: 0
written and built, 2 bad input or a failed build.
"""
from __future__ import annotations

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser("new", help="write a template: cosim new controller NAME",
                              description=__doc__.split("\n\n")[2])
    kinds = p.add_subparsers(dest="kind", metavar="KIND", parser_class=type(p))
    kinds.required = True
    c = kinds.add_parser("controller", help="a controller FMU of your own, with its "
                         "scenario test and CI", description=__doc__.split("\n\n")[2])
    c.add_argument("name", metavar="NAME", help="the controller's name: its folder, FMU "
                   "and model identifier (a letter, then letters, digits or _)")
    c.add_argument("--language", choices=("python", "c"), default="python",
                   help="the source: python (pythonfmu, default) or c (the FMI glue)")
    c.add_argument("--out", default=".", metavar="DIR",
                   help="where NAME/ goes (default: the current folder)")
    c.add_argument("--force", action="store_true",
                   help="write over an existing NAME/ (its template files are replaced)")
    p.set_defaults(func=run)


def run(args) -> int:
    import cosim
    folder = cosim.new_controller(args.name, language=args.language, out=args.out,
                                  force=args.force)
    print(f"wrote {folder}/ and built {folder / (args.name + '.fmu')}")
    print(f"next: cd {folder} && python -m pytest   (README.md)")
    return 0
