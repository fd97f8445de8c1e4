"""The exporters: a scenario's checked system written out for other tools, as one SSP 1.0
archive (:mod:`ssp`) or as one FMU, an FMU container (:mod:`container`).

They sit above the engine, whose checked system (cosim.engine.system) they write, and
below the public API (cosim.api.export calls them); the formats they write are read back
by cosim.formats (cosim.formats.ssp, cosim.formats.one_fmu). Not named ``cosim.export``:
that is the API's function, and a subpackage of that name would shadow it once imported.
"""
