"""A scenario's whole system as one FMU (``cosim export NAME --fmu``), read back as a scenario.

The FMU (an FMU container, written by :mod:`cosim.exporters.container`) carries the scenario
in ``resources/cosim-scenario.toml``: everything but the FMUs and connections, which are
inside the container, with the record and the scored variables renamed to the container's
own outputs. :func:`read` makes it a scenario of one instance, :data:`INSTANCE`, whose FMU
is the file itself: its record and metrics name ``system.plant.tip_x`` (instance
``system``, variable ``plant.tip_x``), so that ``cosim run NAME.fmu`` records, scores and
checks it against the scenario's ``[expect]`` as it does the scenario.
"""
from __future__ import annotations

import sys
import zipfile
from pathlib import Path
from typing import Union

from cosim.formats.scenario import Scenario, ScenarioError, loads

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["SCENARIO_ENTRY", "INSTANCE", "read"]

# resources/ is the one folder of an FMI 2.0 archive an FMU may fill as it likes
SCENARIO_ENTRY = "resources/cosim-scenario.toml"
INSTANCE = "system"


def read(path: Union[str, Path]) -> Scenario:
    """The scenario carried by the one-FMU export at `path` (raise ScenarioError naming the
    file and the entry)."""
    from cosim.formats.ssp.toml_text import dumps

    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            if SCENARIO_ENTRY not in names:
                raise ScenarioError(f"{path}: {SCENARIO_ENTRY}: missing: not an FMU written "
                                    f"by cosim export --fmu (run it from a scenario that "
                                    f"names it under [fmus])")
            text = z.read(SCENARIO_ENTRY).decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such FMU file") from None
    except (zipfile.BadZipFile, OSError) as exc:
        raise ScenarioError(f"{path}: not an FMU (a zip file): {exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: {SCENARIO_ENTRY}: not UTF-8 text: {exc}") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: {SCENARIO_ENTRY}: malformed TOML: {exc}") from None
    for key in ("fmus", "connections"):
        if key in doc:
            raise ScenarioError(f"{path}: {SCENARIO_ENTRY}: {key}: the system is inside the "
                                f"FMU; the carried scenario names no {key}")
    doc["auto_connect"] = False
    doc["fmus"] = {INSTANCE: {"fmu": str(path.resolve())}}
    # the FMU's inputs are the system's open inputs and its parameters, exposed for an
    # importer to drive: left at their start values on purpose
    doc["open"] = {"inputs": [f"{INSTANCE}.*"]}
    first = ("name", "description", "auto_connect")
    doc = {**{k: doc[k] for k in first if k in doc},
           **{k: v for k, v in doc.items() if k not in first}}
    try:
        return loads(dumps(doc), source=path)
    except ScenarioError as exc:
        raise ScenarioError(f"{exc} (in {SCENARIO_ENTRY})") from None
