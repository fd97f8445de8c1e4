"""The workbench's runs: chosen, queued, stepped on worker threads, watched and kept.

A :class:`Session` is one run the page started: its scenario (a shipped name or an uploaded
file, the environment, the controller, parameters), a Steering observer (pause, resume,
stop, overrides, decimated samples) and, once done, the normal run files (CSV, JSON, PNG)
in OUT/<run id>/. The :class:`Runs` pool steps at most as many runs at once as the machine
has cores; the others wait in its queue. The run loop is the public API's (cosim.api.run).

The samples are appended by the run's thread and read by each page's sender at its own
pace: a slow page only gets fewer, coarser messages, the run never waits for it.
"""
from __future__ import annotations

import itertools
import os
import re
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional

from cosim import api
from cosim.engine.steering import Steering

__all__ = ["Runs", "Session", "Choice", "with_controller", "controller_files",
           "parameters_of", "geometry_of"]

# the plant's outputs the mechanism is drawn from, watched beside the recorded ports
MECHANISM = ("plant.theta1", "plant.theta2", "plant.theta3", "plant.theta4", "plant.tip_x",
             "plant.tip_y", "plant.contact_force_x", "plant.contact_force_y",
             "environment.force_normal", "environment.normal_x", "environment.normal_y",
             "environment.penetration", "environment.groove_depth")
MAX_STOP_S = 600.0     # a page's run: ten minutes of simulated time at most
MAX_FACTOR = 1000.0


def controller_files(folders) -> Dict[str, Path]:
    """name -> FMU of the controllers in the folders the server was given (their *.fmu
    files, not below: the page names one by its file name only)."""
    out: Dict[str, Path] = {}
    for d in folders:
        for p in sorted(Path(d).glob("*.fmu")):
            out.setdefault(p.name, p.resolve())
    return out


def with_controller(sc, path: Optional[Path]):
    """The scenario with its controller instance replaced by the FMU at `path` (None: the
    scenario's own), as `cosim run --controller` does it."""
    if path is None:
        return sc
    return api.vary(sc, controller=str(path))


@dataclass
class Choice:
    """What the page chose, checked: the scenario varied as asked."""
    scenario: Any
    real_time: Optional[float]
    steer_force: bool
    on_close: str           # "stop" or "finish": what a closed page does to its run


def _number(value, what: str, lo: float, hi: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise api.ScenarioError(f"{what}: {value!r} is not a number") from None
    if not (lo < x <= hi):
        raise api.ScenarioError(f"{what}: {x:g} is out of range ({lo:g}, {hi:g}]")
    return x


def choose(form: Dict[str, Any], controllers: Dict[str, Path], uploads: Dict[str, Path],
           native: bool) -> Choice:
    """The page's form as a checked choice; raise an input error naming the field."""
    name = str(form.get("scenario") or "")
    if name in uploads:
        source = uploads[name]
    elif name in api.shipped_scenarios():
        source = name
    else:
        raise api.ScenarioError(f"scenario: {name!r} is not a shipped scenario "
                                f"({', '.join(api.shipped_scenarios())}) or an uploaded file")
    sc = api.load(source)
    ctl = form.get("controller") or ""
    if ctl:
        if ctl not in controllers:
            raise api.ScenarioError(f"controller: {ctl!r} is not in the controller folders "
                                    f"given to the server")
        sc = with_controller(sc, controllers[ctl])
    sets = {}
    for key, value in (form.get("parameters") or {}).items():
        if value in ("", None):
            continue
        sets[str(key)] = value
    _only_allowed_fmus(sc, controllers)
    stop = form.get("stop")
    stop = _number(stop, "stop", 0.0, MAX_STOP_S) if stop not in (None, "") else None
    env = form.get("environment") or None
    if env is not None and env not in api.ENVIRONMENTS:  # a name, never a path from a page
        raise api.ScenarioError(f"environment: {env!r} is not one of "
                                f"{', '.join(api.ENVIRONMENTS)}")
    sets_str = [f"{k}={v}" for k, v in sets.items()]
    sc = _absolute(api.vary(sc, environment=env, set=sets_str or None, stop=stop,
                            native=native))
    rt = form.get("real_time")
    rt = _number(rt, "real-time factor", 0.0, MAX_FACTOR) if rt not in (None, "", 0, "0") \
        else None
    on_close = form.get("on_close") or "stop"
    if on_close not in ("stop", "finish"):
        raise api.ScenarioError(f"on_close: {on_close!r} is not 'stop' or 'finish'")
    return Choice(sc, rt, bool(form.get("steer_force", True)), on_close)


def _only_allowed_fmus(sc, controllers: Dict[str, Path]) -> None:
    """A page loads no FMU but the project's (by model identifier) and those of the
    folders the server was given: an uploaded scenario naming any other file is refused
    (an FMU is code that runs here)."""
    allowed = {p.resolve() for p in controllers.values()}
    for inst in sc.instances:
        fmu = inst.fmu
        if not inst.is_path:  # a model identifier: the project's (or an error when built)
            continue
        path = Path(fmu)
        if not path.is_absolute() and sc.source is not None:
            path = Path(sc.source).parent / path
        if path.resolve() not in allowed:
            raise api.ScenarioError(f"fmus.{inst.name}.fmu: {fmu}: the workbench loads only "
                                    f"the project's FMUs and those of the folders it was "
                                    f"given (--controllers)")


def _absolute(sc):
    """The scenario with every FMU path made absolute now: FMPy changes the working
    directory while it loads a binary (fmpy.fmi1), which a run on another thread would
    see in the middle of resolving a relative path."""
    import dataclasses
    insts = tuple(dataclasses.replace(i, fmu=str(Path(i.fmu).resolve()))
                  if i.fmu.endswith(".fmu") and not Path(i.fmu).is_absolute() else i
                  for i in sc.instances)
    return dataclasses.replace(sc, instances=insts)


def parameters_of(system) -> Dict[str, List[Dict[str, Any]]]:
    """instance -> its parameters as the model description gives them (name, type, unit,
    description, start, min, max, variability) and the scenario's value."""
    out = {}
    for inst in system.scenario.instances:
        fmu = system.fmus[inst.name]
        given = dict(inst.parameters)
        rows = []
        for v in fmu.md.modelVariables:
            if v.causality != "parameter":
                continue
            unit = getattr(v, "unit", None) or getattr(getattr(v, "declaredType", None),
                                                       "unit", None)
            rows.append({"name": v.name, "type": v.type, "unit": unit,
                         "description": v.description, "start": v.start,
                         "min": getattr(v, "min", None), "max": getattr(v, "max", None),
                         "variability": v.variability, "value": given.get(v.name)})
        out[inst.name] = rows
    return out


def _start(fmu, name, default):
    v = fmu.variables.get(name)
    if v is None or v.start is None:
        return default
    try:
        return float(v.start)
    except ValueError:
        return default


def geometry_of(system) -> Dict[str, Any]:
    """What the page draws the mechanism from: the plant's link lengths and clamp angle,
    and the environment's surface (a point, an angle) and kind."""
    sc = system.scenario
    values = {i.name: dict(i.parameters) for i in sc.instances}
    plant = system.fmus.get("plant")
    geo: Dict[str, Any] = {}
    if plant is not None:
        for k, d in (("L0", 0.05), ("L1", 0.2), ("L4", 0.18), ("L9", 0.2), ("psi", -0.18),
                     ("L10", 0.29)):
            geo[k] = float(values.get("plant", {}).get(k, _start(plant, k, d)))
    env = system.fmus.get("environment")
    if env is not None:
        ev = values.get("environment", {})
        geo["surface"] = {k: float(ev.get(k, _start(env, k, 0.0)))
                          for k in ("surface_x", "surface_y", "surface_angle")}
        geo["environment"] = env.model_identifier
    return geo


def _force_table(system, n_steps: int, h: float, start: float):
    """The controller's own desired-force profile, one value per communication point: the
    fed input that a live override of the desired force rewrites."""
    import numpy as np

    from fmus.controller.reference import Profile, default_force_profile, parse_waypoints
    fmu = system.fmus["controller"]
    given = dict(system.scenario.instance("controller").parameters)

    def p(name, default):
        return given.get(name, _start(fmu, name, default))
    waypoints = str(given.get("force_waypoints", "") or "")
    if waypoints.strip():
        t, v = parse_waypoints(waypoints, "parameter force_waypoints")
        prof = Profile(t, v, "linear")
    else:
        prof = default_force_profile(float(p("force_max", 0.3)), float(p("duration", 30.0)),
                                     float(p("force_start_fraction", 0.15)),
                                     int(p("force_levels", 3)), float(p("force_ramp_time", 1.0)))
    return np.array([prof(start + k * h)[0] for k in range(n_steps + 1)])


def steerable_force(system) -> bool:
    fmu = system.fmus.get("controller")
    return fmu is not None and {"use_external_force_ref", "force_ref"} <= set(fmu.variables) \
        and "controller.force_ref" in {p.key for p in system.unconnected_inputs()}


_ids = itertools.count(1)


@dataclass
class Session:
    id: str
    choice: Choice
    out: Path
    status: str = "queued"           # queued, running, paused, completed, failed, stopped
    error: Optional[str] = None
    names: List[str] = field(default_factory=list)
    samples: List[tuple] = field(default_factory=list)   # (t, values) at each hook
    steering: Optional[Steering] = None
    files: Dict[str, Path] = field(default_factory=dict)
    summary: Dict[str, Any] = field(default_factory=dict)
    meta: Dict[str, Any] = field(default_factory=dict)
    clients: int = 0
    started_at: float = 0.0
    done: threading.Event = field(default_factory=threading.Event)
    ready: threading.Event = field(default_factory=threading.Event)

    def describe(self) -> Dict[str, Any]:
        return {"id": self.id, "scenario": self.choice.scenario.name, "status": self.status,
                "error": self.error, "files": sorted(self.files),
                "t": self.samples[-1][0] if self.samples else None,
                "real_time": self.choice.real_time, "summary": self.summary}


class Runs:
    """The server's runs: at most `workers` step at once (default: the cores), the rest
    are queued; each kept in OUT/<id>/."""

    def __init__(self, out: Path, workers: Optional[int] = None):
        self.out = Path(out).resolve()
        self.workers = workers or os.cpu_count() or 1
        self.pool = ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="cosim-run")
        self.sessions: Dict[str, Session] = {}
        self.lock = threading.Lock()

    def start(self, choice: Choice) -> Session:
        slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", choice.scenario.name)[:40]
        sid = f"{slug}-{next(_ids)}"
        s = Session(sid, choice, self.out / sid)
        s.steering = Steering(stride=10 if choice.real_time else 50)
        with self.lock:
            self.sessions[sid] = s
        self.pool.submit(self._run, s)
        return s

    def active(self) -> int:
        return sum(1 for s in self.sessions.values() if s.status in ("running", "paused"))

    def _run(self, s: Session) -> None:
        sc = s.choice.scenario
        s.status = "running"
        s.started_at = time.time()
        try:
            feeds = None
            system = api.prepare(sc)
            sim = sc.simulation
            if s.choice.steer_force and steerable_force(system):
                sc = _absolute(api.vary(sc, set={"controller.use_external_force_ref": True}))
                system = api.prepare(sc)
                feeds = {"controller.force_ref": _force_table(system, sim.n_steps, sim.step,
                                                              sim.start)}
            s.meta = self._meta(system, s)
            steering = s.steering
            steering.watch = [k for k in MECHANISM]

            def sample(t, values):
                s.samples.append((t, values.tolist()))
                s.ready.set()  # the first one: started, the names are known
            steering.on_sample = sample
            r = api.run(sc, out=s.out, system=system, real_time=s.choice.real_time,
                        observers=[steering], feeds=feeds, plot=True)
            s.files = {p.name: p for p in r.paths}
            s.summary = {"headline": r.headline(), "metrics": r.metrics, "failed": r.failed,
                         "real_time": r.result.real_time, "overrides": r.result.overrides,
                         "warnings": r.warnings[:10]}
            if r.completed:
                s.status = "completed"
            elif r.error and "(by request)" in r.error:
                s.status, s.error = "stopped", r.error
            else:
                s.status, s.error = "failed", r.error
        except api.INPUT_ERRORS as exc:
            s.status, s.error = "failed", api.one_line(exc)
        except Exception as exc:  # noqa: BLE001 - a page must hear of it, the server go on
            s.status, s.error = "failed", f"{type(exc).__name__}: {api.one_line(exc)}"
        finally:
            s.ready.set()
            s.done.set()

    @staticmethod
    def _meta(system, s: Session) -> Dict[str, Any]:
        sc = system.scenario
        ports = {role: p.key for role, p in system.metric_ports.items()}
        bounds = {b.metric: {"min": b.min, "max": b.max} for b in sc.expect.bounds}
        return {"id": s.id, "scenario": sc.name, "description": sc.description,
                "stop": sc.simulation.stop, "step": sc.simulation.step,
                "window": sc.metrics.window, "ports": ports, "bounds": bounds,
                "geometry": geometry_of(system), "real_time": s.choice.real_time,
                "targets": (["controller.force_ref"] if s.choice.steer_force
                            and steerable_force(system) else []) + [
                    f"{i}.{p['name']}" for i, ps in parameters_of(system).items()
                    for p in ps if p["variability"] == "tunable" and p["type"] == "Real"]}

    def shutdown(self) -> None:
        for s in list(self.sessions.values()):
            if s.steering is not None and s.status in ("queued", "running", "paused"):
                s.steering.stop()
        self.pool.shutdown(wait=True, cancel_futures=True)
