"""The whole system as one SSP 1.0 archive (System Structure and Parameterization,
Modelica Association, 1.0): export a scenario, read an archive back into a Scenario.

:func:`cosim.api.export` writes (through :mod:`cosim.exporters.ssp`) ``NAME.ssp``: ``SystemStructure.ssd`` (SSP 1.0 namespaces under the
literal prefixes ``ssd:``, ``ssc:``, ``ssv:`` that libcosim's parser matches), every FMU
under ``resources/``, one ``ssd:Component`` per instance with typed connectors, every
connection (the automatic ones written out), the parameters and constant inputs as an
inline parameter set, ``ssd:Units`` and a ``DefaultExperiment`` carrying the step in
libcosim's ``osp:FixedStepAlgorithm`` annotation; beside it ``CONNECTORS_SSD``, the same
system with connectors of its own. What SSP has no place for (metrics,
record, expectations, the paper's figures, master algorithm and coupling) travels as the
scenario's own TOML in ``extra/cosim-scenario.toml``.

:func:`read` turns an archive (this project's or another tool's, within what the master
supports) back into the :class:`cosim.formats.scenario.Scenario` the TOML gives. Bad archives
raise :class:`SspError`, a :class:`cosim.formats.scenario.ScenarioError`, with a one-line message
naming the file and the element.
"""
from __future__ import annotations

from cosim.formats.scenario import ScenarioError

__all__ = ["SspError", "read", "SSD_NAME", "CONNECTORS_SSD", "PARAMETER_SET",
           "SCENARIO_ENTRY"]

# the default SSD: the system without connectors of its own, which libcosim, Ecos and FMPy
# load as it is (see cosim.exporters.ssp)
SSD_NAME = "SystemStructure.ssd"
# the variant beside it: the same system with its own connectors (the record as outputs, the
# inputs nothing drives as inputs), for tools that treat the archive as one block
CONNECTORS_SSD = "SystemStructure-system-connectors.ssd"
# the one name of every component's parameter set: Ecos applies a set only when its name is
# passed (init(parameter_set=...)) and gathers the components' sets by name
PARAMETER_SET = "scenario"
SCENARIO_ENTRY = "extra/cosim-scenario.toml"

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
# the annotation type libcosim reads the step size from (ssp_parser.cpp)
OSP_ANNOTATION = "com.opensimulationplatform"
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class SspError(ScenarioError):
    """An archive that cannot be exported or run; the message names the file and the element.

    A ScenarioError (itself a ValueError), so every command reports it as bad input (exit 2)."""


def read(*args, **kwargs):
    from cosim.formats.ssp.reader import read as _read
    return _read(*args, **kwargs)
