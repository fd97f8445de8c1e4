"""The file formats of a scenario: TOML (:mod:`~cosim.formats.scenario`, the dataclasses and
their checks), SSP 1.0 archives (:mod:`~cosim.formats.ssp`), the one-FMU export
(:mod:`~cosim.formats.one_fmu`) and unit strings (:mod:`~cosim.formats.units`). :func:`load`
reads each of them, by the file's suffix; cosim.exporters writes the archive and the FMU.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Union

if TYPE_CHECKING:
    from cosim.formats.scenario import Scenario

__all__ = ["load"]


def load(name_or_path: Union[str, Path]) -> "Scenario":
    """A scenario from a shipped name, a ``.toml`` file, an ``.ssp`` archive (``NAME.ssp``
    its default SSD, ``NAME.ssp/OTHER.ssd`` another SSD inside it) or a ``.fmu``
    written by ``cosim export --fmu`` (a scenario of one instance). Raise ScenarioError (an
    SspError for a bad archive) naming the file and the key."""
    from cosim.formats.archives import file_problem
    p = Path(str(name_or_path))
    in_archive = p.suffix == ".ssd" and p.parent.suffix == ".ssp"
    file = p
    if in_archive:  # NAME.ssp/OTHER.ssd: the file to check is the archive NAME.ssp
        from cosim.formats.ssp.reader import split
        file = split(p)[0]
    problem = file_problem(file)
    if problem and problem != "not found":  # /dev/zero, a FIFO, a folder: never opened
        from cosim.formats.scenario import ScenarioError
        raise ScenarioError(f"{file if in_archive else name_or_path}: {problem}")
    if p.suffix == ".fmu":
        from cosim.formats.one_fmu import read as read_fmu
        return read_fmu(Path(name_or_path))
    if p.suffix == ".ssp" or in_archive:
        # NAME.ssp, or NAME.ssp/OTHER.ssd: another SSD in the archive (ssp.reader.split)
        from cosim.formats.ssp import read
        return read(Path(name_or_path))
    from cosim.formats.scenario import resolve
    return resolve(str(name_or_path))
