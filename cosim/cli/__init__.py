"""The ``cosim`` command: build, run, check, list, bench (and the commands of the modules in
EXTENSIONS).

Only argument parsing and printing live here; the work is the public API's (cosim.api), and
nothing heavy is imported before a command needs it, so that ``cosim --help`` starts fast. A problem with the inputs (scenario, FMU, variable, unit, parameter)
is one line on stderr naming the file and the variable, exit status 2, no traceback; a run
that fails (an FMU error, a non-finite output) writes what it has, shows the FMU's message
and exits 1 (so does a run whose results could not be written where asked: disk full, folder
deleted; they are in a fallback folder); `cosim check` exits 1 when a bound of [expect]
fails. Ctrl-C exits 130 and SIGTERM 143, at any moment, with one line and no traceback; a
run stops after the step in progress and writes its results first.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Optional, Sequence


EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports Ctrl-C
EXIT_TERMINATED = 143   # 128 + SIGTERM
DEFAULT_OUT = "results"
# optional command modules: add_parser(subparsers) registers a subcommand with func=run(args)
EXTENSIONS = ("cosim.cli.design", "cosim.cli.compare", "cosim.cli.compare_runs",
              "cosim.cli.export", "cosim.cli.sweep", "cosim.cli.new", "cosim.cli.serve")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage errors: one line, exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")

    def parse_args(self, args=None, namespace=None):
        """As argparse's, with the closest option named for an unknown one (`--sett`:
        did you mean --set?), from the chosen command's options."""
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}"
                       + _option_hint(self, ns, extras))
        return ns


def _option_hint(ap: argparse.ArgumentParser, ns, extras) -> str:
    import difflib
    options = set(ap._option_string_actions)
    for action in ap._subparsers._group_actions if ap._subparsers else ():
        sub = action.choices.get(getattr(ns, "command", None) or "")
        if sub is not None:
            options |= set(sub._option_string_actions)
    for word in extras:
        if word.startswith("--"):
            close = difflib.get_close_matches(word.split("=")[0], sorted(options), n=1)
            if close:
                return f" (did you mean {close[0]}?)"
    return ""


class _Version(argparse.Action):
    """--version from the package metadata, read only when asked (cosim --help stays
    fast)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib.metadata import PackageNotFoundError, version
        try:
            v = version("flexpm-cosim")
        except PackageNotFoundError:  # a source tree on sys.path, not installed
            v = "unknown (not installed)"
        print(f"cosim (flexpm-cosim) {v}")
        parser.exit(EXIT_OK)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


# ---------------------------------------------------------------------------- helpers
def _variations(args) -> dict:
    """The scenario options of run, check, bench, export and compare, as cosim.api takes
    them."""
    return dict(environment=getattr(args, "environment", None),
                set=getattr(args, "set", None) or None, stop=getattr(args, "stop", None),
                algorithm=getattr(args, "algorithm", None),
                coupling=getattr(args, "coupling", None),
                record_interval=getattr(args, "record_interval", None),
                native=getattr(args, "native", False), fmus=getattr(args, "fmu_dir", None),
                controller=getattr(args, "controller", None),
                replace=getattr(args, "replace", None) or None)


def _load(args, name: str):
    """The scenario `name` with the command line's variations (cosim.api.vary)."""
    from cosim import api
    return api.vary(name, **_variations(args))


# ---------------------------------------------------------------------------- commands
def cmd_build(args) -> int:
    from cosim import api
    out = Path(args.out) if args.out else None
    before = {f.resolve(): f.stat().st_mtime for f in out.glob("*.fmu")} if out else {}
    # a line per FMU and platform compiled, to stderr (minutes when the cache is cold)
    built = api.build(args.names or None, native=args.native, out=out, force=args.force,
                      fmi=args.fmi, platforms=args.platforms,
                      report=(lambda line: print(line, file=sys.stderr, flush=True))
                      if args.native else None)
    if not built:
        print("cosim build: no slave scripts found under fmus/", file=sys.stderr)
        return EXIT_USAGE
    for n, p in built.items():
        fresh = before.get(p) is None or p.stat().st_mtime != before.get(p)
        print(f"{n:24s} {p}  ({'built' if fresh or args.force else 'up to date'})")
    return EXIT_OK


def cmd_run(args) -> int:
    from cosim import api
    sc = _load(args, args.scenario)
    r = api.run(sc, out=Path(args.out), plot=not args.no_plot, progress=not args.quiet,
                fmus=args.fmu_dir, real_time=args.real_time)
    text = r.report().split("\n", 1)
    print(text[0])
    if not r.completed:
        print(f"error: {r.error}", file=sys.stderr)
    if len(text) > 1:
        print(text[1])
    for n in r.notes:
        print(f"warning: {n}", file=sys.stderr)
    return _run_status(r)


def _run_status(r) -> int:
    """0 for a completed run, 1 for a failed one, 128 + the signal for an interrupted one."""
    if r.interrupted:
        return 128 + int(r.signal or 2)
    return EXIT_OK if r.completed else EXIT_FAILED


def cmd_check(args) -> int:
    from cosim import api
    files = args.scenarios or [str(p) for p in api.shipped_scenarios().values()]
    out = Path(args.out)
    status = EXIT_OK
    checks = []
    for f in files:
        t0 = time.perf_counter()
        try:   # --stop is the check's: a part of a run is judged on what it must keep
            sc = api.vary(f, **dict(_variations(args), stop=None))
        except api.INPUT_ERRORS as exc:
            c = api.Check(f, error=api.one_line(exc), time_s=time.perf_counter() - t0)
        else:
            c = api.check(sc, source=f, out=out, fmus=args.fmu_dir, plot=args.plots,
                          progress=not args.quiet, stop=args.stop)
            c.time_s = time.perf_counter() - t0  # the load counts too
        checks.append(c)
        if c.run is not None and c.run.interrupted:  # Ctrl-C or SIGTERM: no more scenarios
            print("\n".join(c.lines()))
            print(f"error: {c.run.error}", file=sys.stderr)
            return _run_status(c.run)
        if c.error is not None:
            print(c.line(), file=sys.stderr)
            status = max(status, EXIT_USAGE)
            continue
        print("\n".join(c.lines()))
        if c.failed:
            status = max(status, EXIT_FAILED)
    n = len(files)
    print(f"{n} scenario{'s' * (n != 1)} checked; results in {out}")
    if args.junit:
        try:
            print(f"JUnit report: {api.write_junit(checks, args.junit)}")
        except OSError as exc:
            print(f"cosim check: error: --junit {args.junit}: {_one_line(exc)}", file=sys.stderr)
            return EXIT_USAGE
    return status


def cmd_list(args) -> int:
    import cosim as api
    print("scenarios:")
    for name, path in api.shipped_scenarios().items():
        try:
            sc = api.load(path)
            env = next((i.fmu for i in sc.instances if i.name == "environment"), "")
            print(f"  {name:18s} {sc.description}" + (f" [{env}]" if env else ""))
        except api.ScenarioError as exc:
            print(f"  {name:18s} (invalid: {_one_line(exc)})")
    shipped = api.shipped_studies()
    if shipped:
        print("studies (cosim sweep NAME):")
    for name, path in shipped.items():
        try:
            print(f"  {name:24s} {api.load_study(path).description}")
        except api.StudyError as exc:
            print(f"  {name:24s} (invalid: {_one_line(exc)})")
    print("FMUs:")
    for ident, description, state in api.fmus():
        if state == "no source":
            print(f"  {ident:24s} (no source yet: {description})")
        else:
            print(f"  {ident:24s} {description} ({state})")
    return EXIT_OK


def cmd_bench(args) -> int:
    from cosim import api
    sc = _load(args, args.scenario)
    r = api.run(sc, out=Path(args.out) if args.out else None, plot=False, progress=False,
                profile=True, fmus=args.fmu_dir)
    if r.result.profile is not None:
        print(r.bench_report(), end="")
    else:  # failed before the first step was timed
        print(r.headline())
    if not r.completed:
        print(f"error: {r.error}", file=sys.stderr)
    if r.paths:
        print("results: " + ", ".join(str(x) for x in r.paths))
    for n in r.notes:
        print(f"warning: {n}", file=sys.stderr)
    return _run_status(r)


# ---------------------------------------------------------------------------- parser
def _scenario_options(p, out_default=DEFAULT_OUT, fmu_option=True):
    from cosim.formats.scenario import ALGORITHMS
    p.add_argument("--environment", "-e", metavar="ENV",
                   help="swap the environment: rigid, deformable, nonuniform or PATH.fmu")
    p.add_argument("--controller", "-c", metavar="PATH.fmu",
                   help="swap the controller for this FMU (relative to the current folder); "
                        "its ports connect by the contract's names, or by the scenario's "
                        "[connections]")
    # `cosim export --fmu` writes one FMU: there the general swap is --replace only
    names = ("--fmu", "--replace") if fmu_option else ("--replace",)
    p.add_argument(*names, action="append", dest="replace", metavar="INSTANCE=PATH.fmu",
                   help="swap the FMU of any instance (repeatable): a .fmu path or a project "
                        "model identifier" + ("" if fmu_option else " (as --fmu of cosim run)"))
    p.add_argument("--set", "-s", action="append", metavar="INSTANCE.PARAM=VALUE",
                   help="override a parameter (repeatable)")
    p.add_argument("--stop", type=float, metavar="T", help="stop time [s] instead of the scenario's")
    p.add_argument("--algorithm", choices=ALGORITHMS,
                   help="master algorithm instead of the scenario's")
    p.add_argument("--coupling", metavar="NAME",
                   help="coupling scheme instead of the scenario's: local-impedance, iterative "
                        "(or one registered by cosim.engine.algorithms.register_coupling)")
    p.add_argument("--out", "-o", default=out_default, metavar="DIR",
                   help="results folder (default: %(default)s)")
    p.add_argument("--fmus", metavar="DIR", dest="fmu_dir",
                   help="take the project FMUs from DIR/<model>.fmu instead of building them")
    p.add_argument("--native", action="store_true",
                   help="use the native (C, no Python) builds of the project FMUs, built into "
                        "build/fmus-native/ on demand (cosim build --native)")
    p.add_argument("--record-interval", type=float, metavar="DT",
                   help="record every DT seconds (a whole number of steps) instead of every "
                        "step, as [record] interval; the last point is always recorded")


def parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="cosim", description="FMI 2.0 co-simulation of the flexible parallel "
                 "manipulator under hybrid position/force control (Madani & Moallem 2011)")
    ap.add_argument("--version", action=_Version, nargs=0,
                    help="print the installed version of flexpm-cosim and exit")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    FMU_OUT = "build/fmus/"
    p = sub.add_parser("build", help=f"build the FMUs into {FMU_OUT}")
    p.add_argument("names", nargs="*", help="model identifiers (default: all)")
    p.add_argument("--force", action="store_true", help="rebuild even when up to date")
    p.add_argument("--out", default=None, help=f"output folder (default: {FMU_OUT}, with "
                   "--native build/fmus-native/)")
    p.add_argument("--native", action="store_true", help="build plain C FMUs that need no "
                   "Python at run time (cosim/builders/native.py)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="with --native: the FMI version of the FMUs (default %(default)s; "
                        "3 writes FMI 3.0 FMUs into build/fmus-native-fmi3/)")
    p.add_argument("--platforms", metavar="LIST", default=None,
                   help="with --native: the binaries, comma-separated from linux64, win64, "
                        "darwin64, aarch64-linux (default: all)")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("run", help="run a scenario, write DIR/NAME.csv, .json, .png")
    p.add_argument("scenario", metavar="NAME|FILE", help="a shipped scenario (cosim list) or a .toml file")
    _scenario_options(p)
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.add_argument("--real-time", nargs="?", const=1.0, type=float, metavar="FACTOR",
                   help="pace the steps to the wall clock, FACTOR times real time (default "
                        "1); the JSON gets the steps' lateness")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("check", help="run scenarios and check their [expect] bounds")
    p.add_argument("scenarios", nargs="*", metavar="FILE", help="default: every shipped scenario")
    _scenario_options(p, out_default="results/check")
    p.add_argument("--plots", action="store_true", help="also write the figures")
    p.add_argument("--junit", metavar="FILE",
                   help="also write a JUnit XML report: a testcase per scenario, a failure "
                        "per failed bound")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("list", help="list the shipped scenarios and the FMUs")
    p.set_defaults(func=cmd_list)

    # commands of other issues, each a module with add_parser(subparsers) setting func
    import importlib
    for mod in EXTENSIONS:
        try:
            module = importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:  # the module exists but its own import failed: say so
                raise
            continue
        module.add_parser(sub)

    p = sub.add_parser("bench", help="time a scenario: wall time, real-time factor, "
                                     "per-step time in the master and in each FMU")
    p.add_argument("scenario", nargs="?", default="rigid-30s", metavar="NAME|FILE")
    _scenario_options(p, out_default=None)
    p.set_defaults(func=cmd_bench)
    return ap


def _terminate(signum, frame):
    from cosim.errors import Terminated
    raise Terminated()


def main(argv: Optional[Sequence[str]] = None) -> int:
    import signal
    from cosim.errors import Terminated
    prog = "cosim"
    # SIGTERM as Ctrl-C: an exception in the main thread, so that files are closed and
    # temporary folders removed on the way out (a run notes either signal itself, and
    # stops after its step in progress)
    try:
        old_term = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread
        old_term = None
    try:
        args = parser().parse_args(argv)
        prog = f"cosim {args.command}"
        from cosim.errors import INPUT_ERRORS
        try:
            return args.func(args)
        except INPUT_ERRORS as exc:  # a scenario, FMU set-up, build or results folder
            lines = str(exc).strip().splitlines() or [type(exc).__name__]
            print(f"{prog}: error: {_one_line(lines[0])}", file=sys.stderr)
            return EXIT_USAGE
    except Terminated:
        print(f"{prog}: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `cosim list | head`: the reader left; nothing more to say
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_FAILED
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


def entry() -> None:
    """The ``cosim`` command's entry point: :func:`main`, then leave without the
    interpreter's teardown. Once an FMU built with PythonFMU has been loaded, unloading its
    binary at interpreter exit can abort the process after its work is done ("corrupted
    double-linked list", exit 134), turning a finished run into a crash; so the exit
    handlers (temporary folders) run here, the streams are flushed, and the process ends
    with main's status."""
    import atexit
    import os
    try:
        code = main()
    except SystemExit as exc:  # argparse's --help and usage errors
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        if not isinstance(exc.code, (int, type(None))):
            print(exc.code, file=sys.stderr)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed pipe: nothing more to say
            pass
    os._exit(code if isinstance(code, int) else 1)
