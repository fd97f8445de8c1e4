"""The co-simulation engine: the one wrapper around the FMUs' FMI calls (:mod:`fmi`),
the system of instances and connections checked against the model descriptions
(:mod:`system`), and the stepping algorithms, couplings and observers (:mod:`master`).
"""
