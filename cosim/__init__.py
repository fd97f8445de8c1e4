"""Co-simulation of the flexible parallel manipulator FMUs (Madani & Moallem 2011): the
public API.

    import cosim
    run = cosim.run("rigid-30s", set=["controller.kp_f=0.3"], stop=2.0)
    print(run.metrics["max_force_error"], run.column("plant.tip_x")[-1])

:func:`load` reads a scenario (a shipped name, a TOML file or an SSP archive); :func:`run`
runs it into a :class:`Run` (records as numpy arrays, metrics, failed bounds, files);
:func:`check` scores it against its ``[expect]`` bounds; :func:`compare` holds it against
the monolithic reference; :func:`export` writes it as one SSP archive; :func:`build` builds
the FMUs; :func:`sweep` runs a parameter study on Dask workers. The errors are in
:mod:`cosim.errors`. The packages by role: ``engine`` (the FMU host, the system, the
master, couplings, observers and result), ``formats`` (TOML, SSP, units), ``exporters`` (the
system as one SSP archive or one FMU), ``results`` (metrics, files, plots, report, JUnit),
``builders`` (PythonFMU and native), ``reference`` (the monolithic reference and
fidelity), ``interop`` (other masters), ``studies`` (sweeps), ``testing``
(the pytest plugin), ``cli`` (the ``cosim`` command), ``design`` (the link-length tool);
:mod:`cosim.kinematics` is the plant's kinematics for controller authors, and
:func:`new_controller` writes a controller of your own (docs/controllers.md).
"""
from typing import TYPE_CHECKING

# The names below are imported on first use (PEP 562), not at ``import cosim``: the
# command line must reach its own signal handling within milliseconds of start-up (a
# Ctrl-C or SIGTERM during half a second of imports was a traceback), and a script that
# needs only cosim.errors or cosim.formats pays for nothing else.
_FROM = {
    "cosim.api": ("ALGORITHMS", "ENVIRONMENTS", "INPUT_ERRORS", "BuildError", "Check",
                  "FmuError", "OutDirError", "Run", "Scenario", "ScenarioError", "build",
                  "check", "compare", "compare_runs", "export", "fmus",
                  "load", "one_line", "prepare", "run", "score", "shipped_scenarios", "vary",
                  "write_junit", "new_controller", "build_controller"),
    "cosim.errors": ("StudyError",),
    "cosim.results.runs": ("RunsComparison",),
    "cosim.studies": ("Study", "load_study", "shipped_studies", "sweep"),
}
_WHERE = {name: module for module, names in _FROM.items() for name in names}

if TYPE_CHECKING:
    from cosim.api import (ALGORITHMS, ENVIRONMENTS, INPUT_ERRORS, BuildError, Check,
                           FmuError, OutDirError, Run, Scenario, ScenarioError, build, check,
                           compare, compare_runs, export, fmus, load, one_line,
                           prepare, run, score, shipped_scenarios, vary, write_junit,
                           new_controller, build_controller)
    from cosim import kinematics
    from cosim.errors import StudyError
    from cosim.results.runs import RunsComparison
    from cosim.studies import Study, load_study, shipped_studies, sweep


def __getattr__(name: str):
    if name == "kinematics":  # the submodule, for controller authors (docs/controllers.md)
        import importlib
        return importlib.import_module("cosim.kinematics")
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'cosim' has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # once: later look-ups are plain attribute reads
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE))


__version__ = "0.1.0"

__all__ = ["load", "vary", "prepare", "run", "score", "check", "compare", "compare_runs",
           "RunsComparison", "export", "build",
           "sweep", "load_study", "shipped_scenarios", "shipped_studies", "fmus", "write_junit",
           "new_controller", "build_controller",
           "one_line", "Run", "Check", "Scenario", "Study", "ALGORITHMS", "ENVIRONMENTS",
           "ScenarioError", "FmuError", "BuildError", "OutDirError", "StudyError",
           "INPUT_ERRORS"]
