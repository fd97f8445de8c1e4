"""The design's parameter file: the geometry the plant and the controller read as their defaults.

Format (``fmus/common/default_geometry.json``, read by ``Geometry.default()`` and
``Task.default()``)::

    {"geometry": {"L0", "L1", "L4", "L9", "psi", "L10"},     # [m], psi [rad]
     "task": {...Task fields...},                          # the task the region came from
     "index": {"gii", "kinematic", "force"},
     "worst_points": {name: {"x_T", "y_T", "zeta", "value"}},
     "provenance": {"command", "settings", "index", "date", "stages"}}

``provenance.settings`` holds everything that determines the optimum (``Settings.as_dict``):
re-running ``optimise(settings_from_file(path))`` reproduces ``geometry``.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
from dataclasses import asdict
from pathlib import Path

from fmus.common.geometry import DEFAULT_GEOMETRY_FILE, Geometry, Task
from cosim.design.gii import PARAMS, DesignError
from cosim.design.optimise import Result, Settings


def to_dict(result: Result, task: Task, command: str) -> dict:
    g, ev = result.geometry, result.evaluation
    index = {"gii": ev.gii, "kinematic": ev.kinematic, "force": ev.force}
    worst = {name: {"x_T": p[0], "y_T": p[1], "zeta": p[2], "value": v}
             for name, (p, v) in ev.worst.items()}
    return {
        "geometry": {**{k: getattr(g, k) for k in PARAMS}, "L10": g.L10},
        "task": asdict(task),
        "index": index,
        "worst_points": worst,
        "provenance": {
            "command": command,
            "settings": result.settings.as_dict(),
            "index": index,
            "date": _dt.date.today().isoformat(),
            "stages": {k: ([{kk: vv for kk, vv in d.items() if kk != "start"} for d in v]
                           if isinstance(v, list) else v) for k, v in result.stages.items()},
            "note": "written by `cosim design` (cosim/design); psi in rad, lengths in m",
        },
    }


def write(result: Result, path: Path | str, task: Task, command: str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = to_dict(result, task, command)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(_clean(data), indent=2) + "\n")
    tmp.replace(path)  # readers (other processes) never see a half-written file
    return path


def read(path: Path | str = DEFAULT_GEOMETRY_FILE) -> dict:
    path = Path(path)
    if not path.exists():
        raise DesignError(f"parameter file {path} does not exist; run `cosim design` to write it")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise DesignError(f"parameter file {path} is not valid JSON: {e}") from None


def settings_from_file(path: Path | str = DEFAULT_GEOMETRY_FILE) -> Settings:
    """The settings that produced a parameter file (its provenance)."""
    data = read(path)
    try:
        return Settings.from_dict(data["provenance"]["settings"])
    except KeyError as e:
        raise DesignError(f"parameter file {path} has no provenance.settings ({e} missing)") from None


def geometry_from_file(path: Path | str = DEFAULT_GEOMETRY_FILE) -> Geometry:
    data = read(path)
    return Geometry(**{k: float(v) for k, v in data["geometry"].items()})


def _clean(x):
    """JSON-safe copy: numpy scalars to float, tuples to lists, non-finite to None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, int):
        return x
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return v if math.isfinite(v) else None
