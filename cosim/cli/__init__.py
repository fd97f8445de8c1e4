"""The ``cosim`` command: build, run, check, list, bench.

Only argument parsing and printing live here; the work is in cosim.formats.scenario (files),
cosim.engine.system (checks), cosim.engine.master (stepping), cosim.results.metrics (scores), cosim.results.files and
cosim.results.plots (files). A problem with the inputs (scenario, FMU, variable, unit, parameter)
is one line on stderr naming the file and the variable, exit status 2, no traceback; a run
that fails (an FMU error, a non-finite output) writes what it has, shows the FMU's message
and exits 1; `cosim check` exits 1 when a bound of [expect] fails.
"""
from __future__ import annotations

import argparse
import ast
import math
import sys
import time
from pathlib import Path
from typing import List, Optional, Sequence

from cosim.formats import scenario as scenario_mod
from cosim.engine.fmi import FmuError
from cosim.results.files import OutDirError
from cosim.formats.scenario import ScenarioError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports Ctrl-C
DEFAULT_OUT = "results"
# optional command modules: add_parser(subparsers) registers a subcommand with func=run(args)
EXTENSIONS = ("cosim.cli.design", "cosim.cli.compare", "cosim.cli.export", "cosim.cli.sweep")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage errors: one line, exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


# ---------------------------------------------------------------------------- helpers
def _load(args, name: str):
    sc = vary(scenario_mod.resolve(name), environment=getattr(args, "environment", None),
              sets=getattr(args, "set", None) or (), stop=getattr(args, "stop", None),
              algorithm=getattr(args, "algorithm", None),
              coupling=getattr(args, "coupling", None),
              record_interval=getattr(args, "record_interval", None))
    if getattr(args, "native", False):
        sc = _native(sc, getattr(args, "fmu_dir", None))
    return sc


def _native(sc, fmu_dir):
    """--native: the project FMUs that have a native build swapped in (cosim.builders.native),
    the others named on stderr. Raise ScenarioError."""
    if fmu_dir:
        raise ScenarioError("--native and --fmus DIR both choose the FMUs: give one")
    from cosim.builders.native import use_native
    try:
        sc, python = use_native(sc)
    except _build_error() as exc:
        raise ScenarioError(f"--native: {_one_line(str(exc).splitlines()[0])}") from None
    if python:
        print(f"note: --native: no native build yet for {', '.join(python)}; "
              f"running its PythonFMU build", file=sys.stderr)
    return sc


def vary(sc, *, environment=None, sets=(), assignments=None, stop=None, algorithm=None,
         coupling=None, record_interval=None):
    """The scenario with the command-line variations applied (the options of run and
    check: --environment, --set, --stop, --algorithm, --coupling, --record-interval), in
    that order: the environment's parameters go with the FMU it replaces; `assignments`
    ({'instance.param': value}, typed: a point of `cosim sweep`) after `sets`; a shorter
    stop clips the error window to it. Raise ScenarioError."""
    env = environment
    if env:
        from cosim.engine.system import ENVIRONMENTS
        if env in ENVIRONMENTS:
            sc = sc.with_fmu("environment", ENVIRONMENTS[env], f"--environment {env}")
        elif env.endswith(".fmu") or "/" in env:
            p = Path(env).expanduser().resolve()
            if not p.is_file():
                raise ScenarioError(f"command line: --environment {env}: FMU file {p} not found")
            sc = sc.with_fmu("environment", str(p), f"--environment {env}")
        else:
            raise ScenarioError(f"command line: --environment {env}: expected one of "
                                f"{', '.join(ENVIRONMENTS)} or the path of a .fmu file")
    if sets:
        sc = sc.with_parameters(dict(scenario_mod.parse_assignment(s) for s in sets))
    if assignments:
        sc = sc.with_parameters(assignments)
    changes = {}
    if stop is not None:
        changes["stop"] = stop
    if algorithm:
        changes["algorithm"] = algorithm
    if coupling:
        changes["coupling"] = coupling
    if changes:
        sc = sc.with_simulation(**changes)
        if sc.metrics.window and sc.metrics.window[1] > sc.simulation.stop:
            import dataclasses
            a = min(sc.metrics.window[0], sc.simulation.stop)
            sc = dataclasses.replace(sc, metrics=dataclasses.replace(
                sc.metrics, window=(a, sc.simulation.stop) if a < sc.simulation.stop else None))
    if record_interval is not None:
        sc = sc.with_record_interval(record_interval)
    elif changes and sc.record_interval is not None:
        sc = sc.with_record_interval(sc.record_interval)  # still a whole number of steps?
    return sc


def execute(sc, out: Optional[Path], *, plot=True, progress=True, profile=False,
            fmu_dir=None, system=None):
    """Check, run, score and write one scenario (`system`: its checked system, if built
    already). Returns (result, metrics, failed, paths). The results folder is checked
    before the run; the record is streamed to NAME.csv as the run goes; a file that cannot
    be written at the end goes to a fallback folder instead, named in result.notes."""
    from cosim.results import metrics as metrics_mod
    from cosim.engine.master import run_system
    from cosim.results.files import check_out_dir, fallback_dir, write_csv, write_json
    from cosim.engine.system import build_system

    if system is None:
        system = build_system(sc, fmu_dir=Path(fmu_dir) if fmu_dir else None)
    if out is not None:  # after the scenario's checks (a bad scenario writes nothing)
        check_out_dir(out)
    csv = out / f"{sc.name}.csv" if out is not None else None
    try:
        result = run_system(system, progress=progress, profile=profile, csv=csv)
    except OSError as exc:  # the CSV could not be created after all
        raise ScenarioError(f"--out {out}: cannot write {csv}: {exc.strerror or exc}") from None
    m = metrics_mod.compute(result)
    failed = metrics_mod.check_expectations(result, m) if not sc.expect.empty or not result.completed else []
    paths = []
    if out is None:
        return result, m, failed, paths
    fallback = []

    def write(fn, name, error=None):
        if error is None:
            try:
                return fn(out / name)
            except OSError as exc:
                error = exc
        if not fallback:
            fallback.append(fallback_dir())
        p = fn(fallback[0] / name)
        result.notes.append(f"could not write {out / name} ({error.strerror or error}); "
                            f"wrote {p} instead")
        return p

    if result.record_error is None:
        paths.append(csv)
    else:
        paths.append(write(lambda p: write_csv(result, p), csv.name, result.record_error))
    paths.append(write(lambda p: write_json(result, m, p, failed), f"{sc.name}.json"))
    if plot:
        from cosim.results.plots import plot_run
        paths.append(write(lambda p: plot_run(result, p, m), f"{sc.name}.png"))
    return result, m, failed, paths


def _fmt(v, unit):
    if v is None:
        return "-"
    if unit == "m":
        return f"{v * 1e3:.3g} mm"
    if unit == "1":
        return f"{v:.3g}"
    return f"{v:.3g} {unit}"


def _table(result, m) -> str:
    return run_table(result.scenario, m)


def run_table(sc, m) -> str:
    """The run's errors beside the paper's and the scenario's bounds (`m`: its metrics)."""
    from cosim.results.metrics import UNITS
    paper = sc.paper_dict
    bounds = {b.metric: b for b in sc.expect.bounds}
    rows = [("", "this run", "paper", "expected")]
    for key in ("max_force_error", "rms_force_error", "max_position_error",
                "rms_position_error", "max_deflection", "max_penetration"):
        if m.get(key) is None and key not in paper and key not in bounds:
            continue
        unit = UNITS[key]
        b = bounds.get(key)
        exp = "-"
        if b is not None:
            parts = []
            if b.min is not None:
                parts.append(f">= {_fmt(b.min, unit)}")
            if b.max is not None:
                parts.append(f"<= {_fmt(b.max, unit)}")
            exp = ", ".join(parts)
        rows.append((key.replace("_", " "), _fmt(m.get(key), unit),
                     _fmt(paper.get(key), unit), exp))
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  " + "  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in rows]
    win = m.get("window")
    if win:
        lines.append(f"  errors over t = {win[0]:g} .. {win[1]:g} s"
                     + (f"; paper: {paper['source']}" if "source" in paper else ""))
    return "\n".join(lines)


def _headline(result) -> str:
    sim = result.scenario.simulation
    rtf = result.real_time_factor
    return headline({"scenario": result.scenario.name, "status": result.status,
                     "t_end": result.t_end, "order": result.order,
                     "simulation": {"start": sim.start, "stop": sim.stop,
                                    "algorithm": sim.algorithm},
                     "metrics": {"wall_time_s": result.wall_time_s,
                                 "real_time_factor": rtf if math.isfinite(rtf) else None}})


def headline(doc) -> str:
    """The first line `cosim run` prints, from the run's JSON document."""
    sim, m = doc["simulation"], doc["metrics"]
    rtf = m.get("real_time_factor")
    speed = f"{rtf:.1f}x real time" if rtf is not None else "instant"
    state = "completed" if doc["status"] == "completed" else "FAILED"
    return (f"{doc['scenario']}: {state} {doc['t_end'] - sim['start']:.4g} of "
            f"{sim['stop'] - sim['start']:.4g} s in {m['wall_time_s']:.2f} s ({speed}); "
            f"{sim['algorithm']}, order {' -> '.join(doc['order'])}")


# ---------------------------------------------------------------------------- commands
def cmd_build(args) -> int:
    from cosim.builders import pyfmu as build
    if args.native:
        from cosim.builders import native as native_build
        argv = list(args.names) + (["--force"] if args.force else []) + (["--out", args.out] if args.out else [])
        return native_build.main(argv)
    argv = list(args.names) + (["--force"] if args.force else []) + (["--out", args.out] if args.out else [])
    return build.main(argv)


def cmd_run(args) -> int:
    sc = _load(args, args.scenario)
    out = Path(args.out)
    result, m, failed, paths = execute(sc, out, plot=not args.no_plot,
                                       progress=not args.quiet, fmu_dir=args.fmu_dir)
    print(_headline(result))
    if not result.completed:
        print(f"error: {result.error}", file=sys.stderr)
    print(_table(result, m))
    for w in result.warnings[:10]:
        print(f"  warning: {w}")
    if failed and result.completed:
        print("expectations not met:")
        for f in failed:
            print(f"  - {f}")
    print("results: " + ", ".join(str(p) for p in paths))
    for n in result.notes:
        print(f"warning: {n}", file=sys.stderr)
    if result.interrupted:
        return EXIT_INTERRUPTED
    return EXIT_OK if result.completed else EXIT_FAILED


def cmd_check(args) -> int:
    from cosim import testing
    files = args.scenarios or [str(p) for p in scenario_mod.shipped().values()]
    out = Path(args.out)
    status = EXIT_OK
    outcomes = []
    for f in files:
        t0 = time.perf_counter()
        try:
            sc = _load(args, f)
        except testing.input_errors() as exc:
            o = testing.Outcome(f, error=testing.one_line(exc), time_s=time.perf_counter() - t0)
        else:
            o = testing.check(sc, f, out=out, fmu_dir=args.fmu_dir, plot=args.plots,
                              progress=not args.quiet)
            o.time_s = time.perf_counter() - t0  # the load counts too
        outcomes.append(o)
        if o.error is not None:
            print(o.line(), file=sys.stderr)
            status = max(status, EXIT_USAGE)
            continue
        print("\n".join(o.lines()))
        if o.failed:
            status = max(status, EXIT_FAILED)
    n = len(files)
    print(f"{n} scenario{'s' * (n != 1)} checked; results in {out}")
    if args.junit:
        from cosim.testing import junit
        try:
            print(f"JUnit report: {junit.write(outcomes, args.junit)}")
        except OSError as exc:
            print(f"cosim check: error: --junit {args.junit}: {_one_line(exc)}", file=sys.stderr)
            return EXIT_USAGE
    return status


def _slave_description(script: Path) -> str:
    try:
        tree = ast.parse(script.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "DESCRIPTION"
                                                    for t in node.targets):
                return ast.literal_eval(node.value)
    except Exception:  # noqa: BLE001 - a listing must not fail on one bad file
        pass
    return ""


def cmd_list(args) -> int:
    from cosim.builders import pyfmu as build
    print("scenarios:")
    for name, path in scenario_mod.shipped().items():
        try:
            sc = scenario_mod.load(path)
            env = next((i.fmu for i in sc.instances if i.name == "environment"), "")
            print(f"  {name:18s} {sc.description}" + (f" [{env}]" if env else ""))
        except ScenarioError as exc:
            print(f"  {name:18s} (invalid: {_one_line(exc)})")
    try:
        from cosim.studies import study as study_mod
        studies = study_mod.shipped()
    except ImportError:   # cosim sweep needs dask; the rest does not
        studies = {}
    if studies:
        print("studies (cosim sweep NAME):")
    for name, path in studies.items():
        try:
            print(f"  {name:24s} {study_mod.load(path).description}")
        except study_mod.StudyError as exc:
            print(f"  {name:24s} (invalid: {_one_line(exc)})")
    print("FMUs:")
    have = build.available()
    out = Path(build.DEFAULT_OUT)
    for ident, rel in build.SLAVES.items():
        script = build.FMUS_DIR / rel
        if ident not in have:
            print(f"  {ident:24s} (no source yet: fmus/{rel})")
            continue
        fmu = out / f"{ident}.fmu"
        state = "built" if fmu.is_file() and not build.is_stale(fmu) else "not built"
        print(f"  {ident:24s} {_slave_description(script)} ({state})")
    return EXIT_OK


def bench_report(doc) -> str:
    """What `cosim bench` prints, from the run's JSON document (cosim.results.files.summary of a
    profiled run): benchmarks/bench_master.py and the README use the same lines."""
    sim, m, p = doc["simulation"], doc["metrics"], doc["profile"]
    rtf = m.get("real_time_factor")
    n = len(doc["order"])
    lines = [
        headline(doc),
        f"  wall time {m['wall_time_s']:.3f} s for {p['steps']} macro steps of "
        f"{sim['step'] * 1e3:g} ms; real-time factor {rtf or math.inf:.1f}",
        f"  per macro step (median): total {p['step_us']:.1f} us; master "
        f"{p['master_us']:.1f} us = {p['master_per_fmu_us']:.2f} us per FMU "
        f"({n} FMUs; 90th percentile {p['master_p90_us']:.1f} us)",
        f"  {'FMU':14s} {'do_step':>10s} {'get+set':>10s} {'total':>10s}"]
    for name, d in p["fmus"].items():
        lines.append(f"  {name:14s} {d['do_step_us']:8.1f} us {d['get_set_us']:7.1f} us "
                     f"{d['total_us']:7.1f} us")
    return "\n".join(lines) + "\n"


def cmd_bench(args) -> int:
    from cosim.results.files import summary
    sc = _load(args, args.scenario)
    result, m, _, paths = execute(sc, Path(args.out) if args.out else None, plot=False,
                                  progress=False, profile=True, fmu_dir=args.fmu_dir)
    print(bench_report(summary(result, m)), end="")
    if not result.completed:
        print(f"error: {result.error}", file=sys.stderr)
    if paths:
        print("results: " + ", ".join(str(x) for x in paths))
    return EXIT_OK if result.completed else EXIT_FAILED


def _build_error():
    try:
        from cosim.builders.pyfmu import BuildError
        return BuildError
    except Exception:  # noqa: BLE001
        class _Never(Exception):
            pass
        return _Never


# ---------------------------------------------------------------------------- parser
def _scenario_options(p, out_default=DEFAULT_OUT):
    p.add_argument("--environment", "-e", metavar="ENV",
                   help="swap the environment: rigid, deformable, nonuniform or PATH.fmu")
    p.add_argument("--set", "-s", action="append", metavar="INSTANCE.PARAM=VALUE",
                   help="override a parameter (repeatable)")
    p.add_argument("--stop", type=float, metavar="T", help="stop time [s] instead of the scenario's")
    p.add_argument("--algorithm", choices=scenario_mod.ALGORITHMS,
                   help="master algorithm instead of the scenario's")
    p.add_argument("--coupling", metavar="NAME",
                   help="coupling scheme instead of the scenario's: local-impedance, iterative "
                        "(or one registered by cosim.engine.master.register_coupling)")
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
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    from cosim.builders.pyfmu import DEFAULT_OUT as FMU_OUT
    p = sub.add_parser("build", help=f"build the FMUs into {FMU_OUT}")
    p.add_argument("names", nargs="*", help="model identifiers (default: all)")
    p.add_argument("--force", action="store_true", help="rebuild even when up to date")
    p.add_argument("--out", default=None, help=f"output folder (default: {FMU_OUT}, with "
                   "--native build/fmus-native/)")
    p.add_argument("--native", action="store_true", help="build plain C FMUs that need no "
                   "Python at run time (cosim/builders/native.py)")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("run", help="run a scenario, write DIR/NAME.csv, .json, .png")
    p.add_argument("scenario", metavar="NAME|FILE", help="a shipped scenario (cosim list) or a .toml file")
    _scenario_options(p)
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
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


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parser().parse_args(argv)
    prog = f"cosim {args.command}"
    try:
        return args.func(args)
    except ScenarioError as exc:
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except FmuError as exc:  # at instantiation or initialisation: the set-up is wrong
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except _build_error() as exc:
        lines = str(exc).strip().splitlines() or ["build failed"]
        print(f"{prog}: error: {_one_line(lines[0])}", file=sys.stderr)
        return EXIT_USAGE
    except OutDirError as exc:
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `cosim list | head`: the reader left; nothing more to say
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_FAILED
