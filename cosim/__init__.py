"""Co-simulation master for the flexible parallel manipulator FMUs (Madani & Moallem 2011).

Layers (each usable alone): ``cosim.fmi`` (the one wrapper around FMPy's FMI calls),
``cosim.scenario`` (TOML files -> dataclasses), ``cosim.system`` (instances and connections
checked against the model descriptions), ``cosim.master`` (the stepping algorithm,
couplings and observers), ``cosim.metrics`` (scores and [expect] checks),
``cosim.results`` / ``cosim.plots`` (files), ``cosim.cli`` (the ``cosim`` command, one module
per subcommand group) and ``cosim.build`` (the FMUs). Packages by role: ``cosim.ssp`` (SSP
archives), ``cosim.sweep`` (parameter studies on Dask), ``cosim.interop`` (other masters),
``cosim.testing`` (scenario tests: the pytest plugin, JUnit). README.md, "The master as a
library", maps every module to its role.
"""
