"""The file formats of a scenario: TOML (:mod:`scenario`, the dataclasses and their
checks) and SSP 1.0 archives (:mod:`ssp`).
"""
