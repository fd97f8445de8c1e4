"""Co-simulation master for the flexible parallel manipulator FMUs (Madani & Moallem 2011).

Layers (each usable alone): ``cosim.engine.fmi`` (the one wrapper around FMPy's FMI calls),
``cosim.formats.scenario`` (TOML files -> dataclasses), ``cosim.engine.system`` (instances and connections
checked against the model descriptions), ``cosim.engine.master`` (the stepping algorithm,
couplings and observers), ``cosim.results.metrics`` (scores and [expect] checks),
``cosim.results.files`` / ``cosim.results.plots`` (files), ``cosim.cli`` (the ``cosim`` command, one module
per subcommand group) and ``cosim.builders.pyfmu`` (the FMUs). Packages by role: ``cosim.formats.ssp`` (SSP
archives), ``cosim.studies`` (parameter studies on Dask), ``cosim.interop`` (other masters),
``cosim.testing`` (scenario tests: the pytest plugin, JUnit). README.md, "The master as a
library", maps every module to its role.
"""
