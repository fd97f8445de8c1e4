"""A controller of the user's own: the folder `cosim new controller NAME` writes, and its build.

The folder (files from cosim/templates/controller/, ``@NAME@`` replaced by the name):

    NAME/
      NAME.py or NAME.c        the controller: a PythonFMU slave on the project's slave
                               base, or a C model file on the project's FMI glue
      controller.toml          what the build needs: the name, the language (C: the
                               parameters, the only variables beyond the port contract)
      build.py                 rebuilds NAME.fmu (build_controller)
      NAME.fmu                 built here
      scenarios/NAME-rigid-30s.toml   rigid-30s's experiment and bounds with this controller
      pytest.ini               the cosim pytest plugin runs scenarios/ as tests
      .github/workflows/ci.yml the same in GitHub Actions
      README.md                the two commands: rebuild, test

The Python build is the project FMUs' (cosim/builders/pyfmu.py: the `fmus` package bundled
under a name of the FMU's own, the model description completed, the FMI front pyshim.c);
the C build compiles the model file with fmus/glue/ for this machine through
cosim/builders/toolchain.py, as `cosim build --native` does for the project's FMUs, its
model description written here from the port contract and controller.toml.
"""
from __future__ import annotations

import re
import shutil
import tempfile
import tomllib
import uuid
from pathlib import Path
from typing import Dict, List, Optional

from cosim.builders import pyfmu as pybuild
from cosim.errors import BuildError

TEMPLATES = Path(__file__).resolve().parents[1] / "templates" / "controller"
LANGUAGES = ("python", "c")
MANIFEST = "controller.toml"
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,63}")


def check_name(name: str) -> str:
    """`name` if it can be the FMU's model identifier, a Python class and module and a C
    identifier; else BuildError saying why."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise BuildError(f"controller name {name!r}: use a letter then letters, digits or "
                         f"underscores (it names the FMU, its model identifier and source)")
    import importlib.util
    import sys
    taken = name in sys.builtin_module_names or name.lower() in ("fmus", "cosim", "test")
    if not taken:
        try:
            taken = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):
            taken = False
    if taken or name.startswith("fmus_") or name in pybuild.SLAVES:
        raise BuildError(f"controller name {name!r} is already a module or FMU here: an FMU "
                         f"imports its source by its name, so choose a name of its own")
    return name


def _render(text: str, name: str) -> str:
    return text.replace("@NAME@", name)


def new_controller(name: str, language: str = "python", out: Path | str = ".",
                   force: bool = False, build: bool = True) -> Path:
    """Write the folder `out`/`name`/ (module docstring) and build its FMU. An existing
    folder is refused unless `force` (then its template files are written again and the
    FMU rebuilt; other files in it are left alone). Returns the folder."""
    check_name(name)
    if language not in LANGUAGES:
        raise BuildError(f"--language {language!r}: choose one of {', '.join(LANGUAGES)}")
    folder = Path(out) / name
    if folder.exists() and not force:
        raise BuildError(f"{folder} exists already; pass --force to write the template "
                         f"over it (files of the template are replaced)")
    if folder.exists() and not folder.is_dir():
        raise BuildError(f"{folder} exists and is not a folder")
    files: Dict[str, str] = {}
    for src in sorted((TEMPLATES / "common").rglob("*")):
        if src.is_file():
            files[str(src.relative_to(TEMPLATES / "common"))] = src.read_text()
    for src in sorted((TEMPLATES / language).iterdir()):
        if src.is_file():
            files[src.name] = src.read_text()
    renamed = {}
    for rel, text in files.items():
        rel = rel.replace("NAME", name).replace("dot-github", ".github")
        if rel == "scenario.toml":
            rel = f"scenarios/{name}-rigid-30s.toml"
        renamed[rel] = _render(text, name)
    renamed[MANIFEST] = _render(renamed.get(MANIFEST, ""), name)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for rel, text in renamed.items():
            dest = folder / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_text(text)
    except OSError as exc:
        raise BuildError(f"cannot write {folder}: {exc.strerror or exc}") from None
    if build:
        build_controller(folder)
    return folder


def read_manifest(folder: Path | str) -> dict:
    """controller.toml of `folder`, checked: name, language, source."""
    folder = Path(folder)
    path = folder / MANIFEST
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise BuildError(f"{path}: no such file; is {folder} a folder written by "
                         f"`cosim new controller`?") from None
    except tomllib.TOMLDecodeError as exc:
        raise BuildError(f"{path}: {exc}") from None
    name = data.get("name")
    try:
        check_name_syntax(name)
    except BuildError as exc:
        raise BuildError(f"{path}: name: {exc}") from None
    language = data.get("language")
    if language not in LANGUAGES:
        raise BuildError(f"{path}: language = {language!r} must be one of "
                         f"{', '.join(LANGUAGES)}")
    source = folder / (f"{name}.py" if language == "python" else f"{name}.c")
    if not source.is_file():
        raise BuildError(f"{path}: its source {source.name} is not in {folder}")
    return dict(data, folder=folder, source=source)


def check_name_syntax(name) -> None:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise BuildError(f"{name!r} is not a letter followed by letters, digits or underscores")


def build_controller(folder: Path | str) -> Path:
    """Build `folder`/NAME.fmu from its source (controller.toml says which). Returns the FMU."""
    m = read_manifest(folder)
    folder = Path(folder).resolve()
    if m["language"] == "python":
        return pybuild.build_fmu(m["source"], out_dir=folder)
    return _build_c(m, folder)


# ---------------------------------------------------------------------------- C
def _build_c(m: dict, folder: Path) -> Path:
    raise BuildError("the C build is not available yet")
