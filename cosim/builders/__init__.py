"""Builders of the FMUs: the PythonFMU builds (:mod:`pyfmu`) and the native C builds
(:mod:`native`).
"""
