"""A scenario back into TOML text, for the part of it that SSP has no place for.

Only what cosim.formats.scenario.loads reads is written (tables of numbers, booleans, strings and
arrays of them), so ``loads(dumps(doc))`` gives ``doc`` back; floats are written with
``repr``, which round-trips exactly.
"""
from __future__ import annotations

import json
import math
import re
from typing import Any, Dict, Mapping

from cosim.formats.scenario import Scenario

__all__ = ["dumps", "scenario_doc"]

_BARE = re.compile(r"^[A-Za-z0-9_-]+\Z")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write the non-finite number {v!r}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise ValueError(f"cannot write {v!r} as TOML")


def dumps(doc: Mapping[str, Any]) -> str:
    """Top-level scalars first, then one [table] per mapping (nested mappings as
    [a.b] tables, so the connections' dotted keys stay readable)."""
    lines = []
    for k, v in doc.items():
        if not isinstance(v, Mapping):
            lines.append(f"{_key(k)} = {_value(v)}")

    def table(path, t):
        scalars = [(k, v) for k, v in t.items() if not (isinstance(v, Mapping) and v
                                                         and _is_table(v))]
        if scalars or not t:
            lines.append("")
            lines.append(f"[{path}]")
            for k, v in scalars:
                lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in t.items():
            if isinstance(v, Mapping) and v and _is_table(v):
                table(f"{path}.{_key(k)}", v)

    for k, v in doc.items():
        if isinstance(v, Mapping):
            table(_key(k), v)
    return "\n".join(lines) + "\n"


def _is_table(v: Mapping) -> bool:
    # a {min, max} bound stays inline; anything holding a mapping becomes a table
    return not set(v) <= {"min", "max"}


def scenario_doc(sc: Scenario, *, with_system: bool = False) -> Dict[str, Any]:
    """The scenario as a TOML document: name, description, paper, simulation, open,
    record, metrics, expect; with_system adds fmus and connections (auto_connect off)."""
    doc: Dict[str, Any] = {"name": sc.name}
    if sc.description:
        doc["description"] = sc.description
    if with_system:
        doc["auto_connect"] = sc.auto_connect
    if sc.paper:
        doc["paper"] = dict(sc.paper)
    s = sc.simulation
    doc["simulation"] = {"start": s.start, "stop": s.stop, "step": s.step,
                         "algorithm": s.algorithm, "coupling": s.coupling,
                         "max_iterations": s.max_iterations, "tolerance": s.tolerance}
    if with_system:
        fm = {}
        for inst in sc.instances:
            spec: Dict[str, Any] = {"fmu": inst.fmu}
            if inst.parameters:
                spec["parameters"] = dict(inst.parameters)
            if inst.inputs:
                spec["inputs"] = dict(inst.inputs)
            fm[inst.name] = spec
        doc["fmus"] = fm
        if sc.connections:
            doc["connections"] = {t: src for t, src in sc.connections}
    if sc.open_inputs:
        doc["open"] = {"inputs": list(sc.open_inputs)}
    if sc.record is not None or sc.record_interval is not None:
        rt: Dict[str, Any] = {}
        if sc.record is not None:
            rt["variables"] = list(sc.record)
        if sc.record_interval is not None:
            rt["interval"] = sc.record_interval
        doc["record"] = rt
    m = sc.metrics
    mt: Dict[str, Any] = {}
    if m.window is not None:
        mt["window"] = list(m.window)
    for role in m.explicit:
        v = getattr(m, role)
        mt[role] = "" if v is None else v
    mt["contact_threshold"] = m.contact_threshold
    doc["metrics"] = mt
    e = sc.expect
    et: Dict[str, Any] = {}
    for b in e.bounds:
        if b.min is None:
            et[b.metric] = b.max
        else:
            et[b.metric] = {k: v for k, v in (("min", b.min), ("max", b.max)) if v is not None}
    if e.contact_after is not None:
        et["contact_after"] = e.contact_after
    if e.stable is not None:
        et["stable"] = e.stable
    et["stable_force_factor"] = e.stable_force_factor
    et["stable_force_limit"] = e.stable_force_limit
    doc["expect"] = et
    return doc
