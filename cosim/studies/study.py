"""Study files (TOML): a base scenario, the parameters to vary, what each point runs.

A study is plain data, read and checked here before any point runs; every problem is a
:class:`StudyError` whose one-line message names the file and the key::

    name = "force-stiffness"           # default: the file name; names DIR/NAME.csv
    description = "one line"
    scenario = "deformable-15s"        # a shipped scenario, or a .toml path relative to this file
    mode = "run"                       # "run", "check" ([expect] bounds) or "compare"
                                       # (co-simulation against the monolithic reference)
    metrics = ["max_position_error", "max_force_error"]   # the columns of DIR/NAME.csv;
                                       # also "max:X", "min:X", "final:X" of a variable X
    stop = 15.0                        # optional: every point's stop time (window clipped)

    [parameters]                       # axis name -> its values
    "controller.force_max" = [0.1, 0.2, 0.3]                   # a list
    "environment.youngs_modulus" = { start = 2e3, stop = 2e4, num = 3, scale = "log" }  # a grid
    "controller.kp_p" = { min = 1.0, max = 8.0, scale = "log" }   # a range (random, lhs)
    environment = ["rigid", "deformable"]                      # also algorithm, coupling, stop
    speed = [{ "controller.duration" = 30.0, stop = 30.0 },    # cases: assignments that go
             { "controller.duration" = 15.0, stop = 15.0 }]    # together, one value of the axis

    [sampling]
    method = "grid"                    # "grid": every combination of the axes (the last
                                       # varies fastest); "random" or "lhs" (Latin hypercube,
                                       # scipy.stats.qmc): `samples` draws of the ranges, each
                                       # crossed with every combination of the discrete axes
    samples = 8
    seed = 0

    [compare]                          # mode = "compare" only (cosim compare's options)
    quantised = false
    method = "LSODA"
    rtol = 1e-6
    atol = 1e-9

    [output]
    points = false                     # also each point's CSV and JSON (DIR/NAME/points/)
    figure = true                      # DIR/NAME.png: lines for one axis, heat maps for two
    x = "environment.youngs_modulus"   # optional: the figure's axes (default: the first
    y = "controller.force_max"         # two numeric axes)
    metrics = ["max_position_error"]   # optional: the metrics drawn (default: all)

A parameter name is any ``--set`` name (``INSTANCE.PARAMETER``) or one of the options
``environment`` (rigid, deformable, nonuniform or a .fmu path, relative to this file),
``algorithm``, ``coupling``, ``stop``. Applied in the order of ``cosim run``'s options: the
environment first (its parameters go with the FMU it replaces), then the parameters, then
the simulation options.
"""
from __future__ import annotations

import difflib
import itertools
import math
import re
import sys
from collections.abc import Sequence as _Seq
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from cosim.formats.scenario import FILE_NAME_RULE, file_name_safe, read_text, resolve_file

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["StudyError", "Axis", "Point", "Points", "Grid", "Study", "MAX_POINTS", "load", "loads", "MODES", "METHODS",
           "OPTIONS", "metric_names", "SIGNAL_METRIC", "shipped", "STUDY_DIR"]

STUDY_DIR = Path(__file__).resolve().parent / "shipped"
MODES = ("run", "check", "compare")
METHODS = ("grid", "random", "lhs")
#: the most points a study may have unless told otherwise (cosim sweep --max-points)
MAX_POINTS = 100_000
#: axis names that are options of `cosim run`, not --set names
OPTIONS = ("environment", "algorithm", "coupling", "stop")
_TOP = ("name", "description", "scenario", "mode", "metrics", "stop", "parameters", "sampling",
        "compare", "output")
_SCALES = ("linear", "log")
#: metrics of every run (cosim.results.metrics.compute) and, in compare mode, of the comparison
_RUN_METRICS = ("max_force_error", "rms_force_error", "max_position_error",
                "rms_position_error", "max_deflection", "max_penetration", "max_force_actual",
                "max_force_desired", "wall_time_s", "real_time_factor", "contact_lost_at",
                "t_end")
_COMPARE_METRICS = ("max_force_difference", "max_position_difference",
                    "max_deflection_difference", "whole_run_max_force_difference",
                    "whole_run_max_position_difference", "whole_run_max_deflection_difference",
                    "force_bound", "position_bound", "reference_wall_time_s",
                    "reference_rhs_per_step")


#: a statistic of one recorded signal over the whole run (the co-simulation's in compare
#: mode): "max:controller.cond22b", "min:...", "final:..." (recorded for the study if the
#: scenario's [record] leaves it out)
SIGNAL_METRIC = re.compile(r"^(max|min|final):([A-Za-z_][A-Za-z0-9_]*\.[A-Za-z_][A-Za-z0-9_.\[\]]*)\Z")


def metric_names(mode: str) -> Tuple[str, ...]:
    """The metrics a point of `mode` reports (the names `metrics` may list, besides the
    statistics of signals, SIGNAL_METRIC)."""
    return _RUN_METRICS + (_COMPARE_METRICS if mode == "compare" else ())


from cosim.errors import StudyError  # noqa: E402,F401 - re-exported


@dataclass(frozen=True)
class Axis:
    """One varied parameter: discrete `values`, or a continuous range (min, max, scale)
    sampled by the random and Latin hypercube methods. A cases axis has tables of
    assignments as its values."""
    name: str
    values: Optional[Tuple[Any, ...]] = None
    min: Optional[float] = None
    max: Optional[float] = None
    scale: str = "linear"

    @property
    def is_range(self) -> bool:
        return self.values is None

    @property
    def is_cases(self) -> bool:
        return self.values is not None and isinstance(self.values[0], dict)

    def draw(self, u: float) -> float:
        """The range's value at the unit coordinate u in [0, 1)."""
        if self.scale == "log":
            return float(math.exp(math.log(self.min) + u * (math.log(self.max) - math.log(self.min))))
        return float(self.min + u * (self.max - self.min))


@dataclass(frozen=True)
class Point:
    """One point of a study: its index and the value of every axis."""
    index: int
    values: Tuple[Tuple[str, Any], ...]

    def assignments(self) -> Dict[str, Any]:
        """Parameter name -> value, cases flattened into their assignments."""
        out: Dict[str, Any] = {}
        for name, v in self.values:
            if isinstance(v, dict):
                out.update(v)
            else:
                out[name] = v
        return out


@dataclass(frozen=True)
class Study:
    """A study file as frozen data: the base ``scenario``, the ``mode`` each point runs, the
    ``metrics`` to tabulate, the varied parameters (``axes``) and the sampling (``method``,
    ``samples``, ``seed``). ``points()`` lists every point."""
    name: str
    source: Optional[Path]
    scenario: str                      # shipped name or resolved path
    mode: str = "run"
    metrics: Tuple[str, ...] = ()
    description: str = ""
    stop: Optional[float] = None
    axes: Tuple[Axis, ...] = ()
    method: str = "grid"
    samples: Optional[int] = None
    seed: int = 0
    compare: Tuple[Tuple[str, Any], ...] = ()
    write_points: bool = False
    figure: bool = True
    figure_axes: Tuple[Optional[str], Optional[str]] = (None, None)
    figure_metrics: Tuple[str, ...] = ()     # default: every metric

    @property
    def where(self) -> str:
        return str(self.source) if self.source else f"<study {self.name}>"

    @property
    def signals(self) -> Tuple[str, ...]:
        """The recorded variables that signal metrics (max:X, min:X, final:X) need."""
        out = []
        for m in self.metrics:
            hit = SIGNAL_METRIC.match(m)
            if hit and hit.group(2) not in out:
                out.append(hit.group(2))
        return tuple(out)

    def points(self) -> "Points":
        """Every point, in a fixed order (the same file and seed give the same points): a
        sequence that makes each point when it is asked for (its length is known at once)."""
        return Points(self)

    def size(self) -> int:
        """The number of points, counted without making them."""
        return len(Points(self))

    def check_size(self, limit: Optional[int] = MAX_POINTS) -> int:
        """The number of points; StudyError if it is over `limit` (None: no limit)."""
        n = self.size()
        if limit is not None and n > limit:
            shape = [f"{a.name}: {len(a.values)}" for a in self.axes if not a.is_range]
            if any(a.is_range for a in self.axes):
                shape.append(f"sampling.samples: {self.samples}")
            shape = " x ".join(shape)
            raise StudyError(f"{self.where}: parameters: {n:,} points ({shape}) is over the "
                             f"limit of {limit:,} points; raise it with max_points "
                             f"(cosim sweep --max-points N) if that is meant")
        return n

    def parameter_columns(self) -> List[str]:
        """The flattened parameter names, in axis order (cases give their assignments)."""
        cols: List[str] = []
        for a in self.axes:
            names = [a.name] if not a.is_cases else [k for case in a.values for k in case]
            for n in names:
                if n not in cols:
                    cols.append(n)
        return cols


class _Lazy(_Seq):
    """A sequence whose items are made when asked for (`_item(i)`, 0 <= i < len)."""

    def __getitem__(self, i):
        n = len(self)
        if isinstance(i, slice):
            return [self._item(k) for k in range(*i.indices(n))]
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(i)
        return self._item(i)


class Grid(_Lazy):
    """`num` values from `start` to `stop` (both included), evenly spaced on a linear or
    log scale, each made when asked for. A value is the shortest decimal within 12
    significant digits of the exact one (of the span's magnitude, on a linear scale), so
    a row's value pasted into --set is the value that ran, and 5e3 is 5000.0, not
    4999.999999999999."""

    def __init__(self, start: float, stop: float, num: int, scale: str = "linear"):
        self.start, self.stop, self.num, self.scale = start, stop, num, scale
        mag = max(abs(start), abs(stop))
        self._digits = 11 - math.floor(math.log10(mag)) if mag > 0 else 0

    def __len__(self) -> int:
        return self.num

    def _item(self, i: int) -> float:
        if i == 0 or self.num == 1:
            return self.start
        if i == self.num - 1:
            return self.stop
        u = i / (self.num - 1)
        if self.scale == "log":
            a, b = math.log(self.start), math.log(self.stop)
            return float(f"{math.exp(a + u * (b - a)):.12g}")
        return float(round(self.start + u * (self.stop - self.start), self._digits)) + 0.0

    def __eq__(self, other):
        return isinstance(other, Grid) and (self.start, self.stop, self.num, self.scale) == \
            (other.start, other.stop, other.num, other.scale)

    def __hash__(self):
        return hash((self.start, self.stop, self.num, self.scale))

    def __repr__(self):
        return f"Grid({self.start!r}, {self.stop!r}, {self.num}, {self.scale!r})"


class Points(_Lazy):
    """A study's points, in order, made one at a time: the discrete axes' combinations
    (the last axis varies fastest), each crossed with every draw of the ranges. Its length
    is arithmetic, so a study's size is known before anything is allocated; the draws of
    the ranges (samples x ranges numbers) are made the first time a point needs them."""

    def __init__(self, study: "Study"):
        self.study = study
        self._discrete = [a for a in study.axes if not a.is_range]
        self._ranges = [a for a in study.axes if a.is_range]
        self._sizes = [len(a.values) for a in self._discrete]
        self._draws = study.samples if self._ranges else 1
        self._n = math.prod(self._sizes) * self._draws
        self._u = None

    def __len__(self) -> int:
        return self._n

    def _item(self, i: int) -> Point:
        combo, draw = divmod(i, self._draws)
        by_name: Dict[str, Any] = {}
        for a, n in zip(reversed(self._discrete), reversed(self._sizes)):
            combo, k = divmod(combo, n)
            by_name[a.name] = a.values[k]
        if self._ranges:
            if self._u is None:
                self._u = _unit_samples(self.study.method, len(self._ranges),
                                        self.study.samples, self.study.seed)
            by_name.update((a.name, a.draw(x)) for a, x in zip(self._ranges, self._u[draw]))
        return Point(i, tuple((a.name, by_name[a.name]) for a in self.study.axes))

    def __iter__(self):
        # in order, as __getitem__ makes them, at a fraction of its cost: the product is
        # lazy (only the axes' values are held, not their combinations)
        names = [a.name for a in self.study.axes]
        discrete = [a.name for a in self._discrete]
        ranges = [a.name for a in self._ranges]
        i = 0
        for combo in itertools.product(*[a.values for a in self._discrete]):
            by_name = dict(zip(discrete, combo))
            for d in range(self._draws):
                if ranges:
                    if self._u is None:
                        self._u = _unit_samples(self.study.method, len(ranges),
                                                self.study.samples, self.study.seed)
                    by_name.update(zip(ranges, (a.draw(x) for a, x in
                                                zip(self._ranges, self._u[d]))))
                yield Point(i, tuple((n, by_name[n]) for n in names))
                i += 1


def _unit_samples(method: str, d: int, n: int, seed: int):
    """(n, d) coordinates in [0, 1): independent uniform draws, or a Latin hypercube."""
    import numpy as np
    if method == "lhs":
        from scipy.stats import qmc
        return qmc.LatinHypercube(d=d, seed=seed).random(n)
    return np.random.default_rng(seed).random((n, d))


# ---------------------------------------------------------------------------- reading
class _Reader:
    def __init__(self, where: str):
        self.where = where

    def fail(self, key: str, message: str) -> StudyError:
        return StudyError(f"{self.where}: {key}: {message}")

    def unknown(self, table: Mapping, known: Sequence[str], path: str) -> None:
        for key in table:
            if key not in known:
                close = difflib.get_close_matches(key, known, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f"; known keys: {', '.join(known)}"
                raise self.fail(f"{path}.{key}" if path else key, "unknown key" + hint)

    def table(self, doc: Mapping, key: str) -> Dict:
        v = doc.get(key, {})
        if not isinstance(v, dict):
            raise self.fail(key, f"expected a table, got {v!r}")
        return v

    def number(self, t: Mapping, key: str, path: str, default=None, positive=False):
        if key not in t:
            return default
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(path, f"expected a finite number, got {v!r}")
        if positive and not v > 0:
            raise self.fail(path, f"must be > 0, got {v!r}")
        return v

    def boolean(self, t: Mapping, key: str, path: str, default: bool) -> bool:
        v = t.get(key, default)
        if not isinstance(v, bool):
            raise self.fail(path, f"expected true or false, got {v!r}")
        return v


_SET_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\.[A-Za-z_][A-Za-z0-9_.\[\]]*\Z")


def _check_name(r: _Reader, name: str, path: str) -> None:
    if name in OPTIONS or _SET_NAME.match(name):
        return
    close = difflib.get_close_matches(name, OPTIONS, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    raise r.fail(path, f"{hint}a parameter is INSTANCE.PARAMETER (a --set name) or one of "
                 f"{', '.join(OPTIONS)}")


def _check_value(r: _Reader, name: str, v: Any, path: str, base_dir: Optional[Path]) -> Any:
    """One value of parameter `name` (a scalar; an environment path made absolute)."""
    if isinstance(v, (dict, list)) or (isinstance(v, float) and not math.isfinite(v)):
        raise r.fail(path, f"expected a number, boolean or string, got {v!r}")
    if name == "stop" and (isinstance(v, bool) or not isinstance(v, (int, float)) or v <= 0):
        raise r.fail(path, f"stop: expected a time > 0 s, got {v!r}")
    if name in ("algorithm", "coupling", "environment") and not isinstance(v, str):
        raise r.fail(path, f"{name}: expected a string, got {v!r}")
    if name == "algorithm":
        from cosim.formats.scenario import ALGORITHMS
        if v not in ALGORITHMS:
            raise r.fail(path, f"{v!r} is not one of {', '.join(ALGORITHMS)}")
    if name == "environment":
        from cosim.engine.system import ENVIRONMENTS
        if v not in ENVIRONMENTS:
            if not (v.endswith(".fmu") or "/" in v):
                raise r.fail(path, f"{v!r}: expected one of {', '.join(ENVIRONMENTS)} or the "
                             f"path of a .fmu file")
            p = Path(v).expanduser()
            if not p.is_absolute() and base_dir is not None:
                p = base_dir / p
            if not p.is_file():
                raise r.fail(path, f"FMU file {p} not found")
            v = str(p.resolve())
    return v


def _axis(r: _Reader, name: str, spec: Any, base_dir: Optional[Path]) -> Axis:
    path = f"parameters.{name}"
    if isinstance(spec, list):
        if not spec:
            raise r.fail(path, "an empty list of values")
        if all(isinstance(v, dict) for v in spec):
            cases = []
            for i, case in enumerate(spec):
                if not case:
                    raise r.fail(f"{path}[{i}]", "an empty case")
                for k, v in case.items():
                    _check_name(r, k, f"{path}[{i}].{k}")
                    case = dict(case, **{k: _check_value(r, k, v, f"{path}[{i}].{k}", base_dir)})
                cases.append(case)
            return Axis(name, tuple(cases))
        if any(isinstance(v, dict) for v in spec):
            raise r.fail(path, "mixes cases (tables) and plain values")
        _check_name(r, name, path)
        return Axis(name, tuple(_check_value(r, name, v, f"{path}[{i}]", base_dir)
                                for i, v in enumerate(spec)))
    _check_name(r, name, path)
    if isinstance(spec, dict):
        scale = spec.get("scale", "linear")
        if scale not in _SCALES:
            raise r.fail(f"{path}.scale", f"{scale!r} is not one of {', '.join(_SCALES)}")
        if "num" in spec or "start" in spec:
            r.unknown(spec, ("start", "stop", "num", "scale"), path)
            a = r.number(spec, "start", f"{path}.start")
            b = r.number(spec, "stop", f"{path}.stop")
            n = spec.get("num")
            if a is None or b is None:
                raise r.fail(path, "a grid needs start, stop and num")
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise r.fail(f"{path}.num", f"expected an integer >= 1, got {n!r}")
            if scale == "log" and not (a > 0 and b > 0):
                raise r.fail(path, "a log grid needs start > 0 and stop > 0")
            return Axis(name, Grid(float(a), float(b), n, scale), scale=scale)
        r.unknown(spec, ("min", "max", "scale"), path)
        lo, hi = r.number(spec, "min", f"{path}.min"), r.number(spec, "max", f"{path}.max")
        if lo is None or hi is None or not lo < hi:
            raise r.fail(path, f"a range needs min < max, got min = {lo!r}, max = {hi!r}")
        if scale == "log" and not lo > 0:
            raise r.fail(path, "a log range needs min > 0")
        return Axis(name, None, float(lo), float(hi), scale)
    return Axis(name, (_check_value(r, name, spec, path, base_dir),))


def loads(text: str, source: Optional[Union[str, Path]] = None, name: Optional[str] = None) -> Study:
    """Parse study TOML text; `source` is used in messages and to resolve relative paths."""
    src = Path(source).resolve() if source is not None else None
    where = str(source) if source is not None else f"<study {name or 'text'}>"
    r = _Reader(where)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{where}: malformed TOML: {exc}") from None
    except RecursionError:  # tables or arrays nested a thousand deep: tomllib recurses
        raise StudyError(f"{where}: malformed TOML: nested too deeply") from None
    r.unknown(doc, _TOP, "")
    base_dir = src.parent if src else None

    st_name = doc.get("name", name or (src.stem if src else "study"))
    if not file_name_safe(st_name):
        raise r.fail("name", f"expected {FILE_NAME_RULE}, got {st_name!r}")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise r.fail("description", f"expected a string, got {description!r}")

    scen = doc.get("scenario")
    if not isinstance(scen, str) or not scen:
        raise r.fail("scenario", "missing: a shipped scenario name (cosim list) or a .toml path")
    from cosim.formats.scenario import shipped as shipped_scenarios
    if scen not in shipped_scenarios():
        p = Path(scen).expanduser()
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        if p.suffix != ".toml" and "/" not in scen:
            close = difflib.get_close_matches(scen, list(shipped_scenarios()), n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise r.fail("scenario", f"{scen!r}: unknown scenario; {hint}shipped: "
                         f"{', '.join(shipped_scenarios())} (or a .toml path)")
        if not p.is_file():
            raise r.fail("scenario", f"no scenario file {p}")
        scen = str(p.resolve())

    mode = doc.get("mode", "run")
    if mode not in MODES:
        raise r.fail("mode", f"{mode!r} is not one of {', '.join(MODES)}")
    known = metric_names(mode)
    metrics = doc.get("metrics", ["max_force_error", "max_position_error"])
    if not isinstance(metrics, list) or not metrics or not all(isinstance(m, str) for m in metrics):
        raise r.fail("metrics", f"expected a non-empty array of metric names, got {metrics!r}")
    for i, m in enumerate(metrics):
        if m not in known and not SIGNAL_METRIC.match(m):
            close = difflib.get_close_matches(m, known, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise r.fail(f"metrics[{i}]", f"{m!r} is not a metric of mode {mode!r}; {hint}"
                         f"metrics: {', '.join(known)}, or max:, min:, final: INSTANCE.VARIABLE")
    stop = r.number(doc, "stop", "stop", positive=True)

    pt = r.table(doc, "parameters")
    if not pt:
        raise r.fail("parameters", "missing: at least one parameter to vary")
    axes = tuple(_axis(r, n, spec, base_dir) for n, spec in pt.items())

    sp = r.table(doc, "sampling")
    r.unknown(sp, ("method", "samples", "seed"), "sampling")
    method = sp.get("method", "grid")
    if method not in METHODS:
        raise r.fail("sampling.method", f"{method!r} is not one of {', '.join(METHODS)}")
    samples = sp.get("samples")
    seed = sp.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise r.fail("sampling.seed", f"expected an integer >= 0, got {seed!r}")
    ranges = [a.name for a in axes if a.is_range]
    if method == "grid":
        if ranges:
            raise r.fail(f"parameters.{ranges[0]}", "a range (min, max) needs sampling.method "
                         "= \"random\" or \"lhs\"; a grid takes a list or start, stop, num")
        if samples is not None:
            raise r.fail("sampling.samples", "only for sampling.method = \"random\" or \"lhs\"")
    else:
        if not ranges:
            raise r.fail("sampling.method", f"{method!r} samples ranges: give at least one "
                         "parameter as { min = ..., max = ... }")
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise r.fail("sampling.samples", f"expected an integer >= 1, got {samples!r}")

    ct = r.table(doc, "compare")
    if ct and mode != "compare":
        raise r.fail("compare", "only for mode = \"compare\"")
    r.unknown(ct, ("quantised", "method", "rtol", "atol"), "compare")
    if ct:
        from cosim.reference.model import SolverOptions
        try:
            SolverOptions(ct.get("method", "LSODA"), ct.get("rtol", 1e-6), ct.get("atol", 1e-9))
        except ValueError as exc:
            raise r.fail("compare", str(exc)) from None
        r.boolean(ct, "quantised", "compare.quantised", False)

    ot = r.table(doc, "output")
    r.unknown(ot, ("points", "figure", "x", "y", "metrics"), "output")
    fig_metrics = ot.get("metrics", list(metrics))
    if not isinstance(fig_metrics, list) or not fig_metrics or any(
            m not in metrics for m in fig_metrics):
        raise r.fail("output.metrics", f"expected a non-empty array of the study's metrics "
                     f"({', '.join(metrics)}), got {fig_metrics!r}")
    columns = [a.name for a in axes]
    fig_axes = []
    for k in ("x", "y"):
        v = ot.get(k)
        if v is not None and v not in columns:
            raise r.fail(f"output.{k}", f"{v!r} is not a varied parameter; parameters: "
                         f"{', '.join(columns)}")
        fig_axes.append(v)

    study = Study(name=st_name, source=src, scenario=scen, mode=mode, metrics=tuple(metrics),
                  description=description, stop=stop, axes=axes, method=method,
                  samples=samples, seed=seed, compare=tuple(ct.items()),
                  write_points=r.boolean(ot, "points", "output.points", False),
                  figure=r.boolean(ot, "figure", "output.figure", True),
                  figure_axes=tuple(fig_axes), figure_metrics=tuple(fig_metrics))
    return study


def load(path: Union[str, Path]) -> Study:
    path = Path(path)
    return loads(read_text(path, StudyError, "study"), source=path)


def shipped() -> Dict[str, Path]:
    """Name -> file of the studies that ship with the package (cosim/studies/shipped/)."""
    return {p.stem: p for p in sorted(STUDY_DIR.glob("*.toml"))}


def resolve(name_or_file: str) -> Study:
    """A shipped study by name, or a study file by path."""
    return load(resolve_file(name_or_file, shipped(), StudyError, "study", "studies"))
