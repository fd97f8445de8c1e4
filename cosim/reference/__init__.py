"""The monolithic reference (:mod:`model`: plant, controller and environment as one ODE,
solved to tolerance) and the co-simulation's fidelity against it (:mod:`fidelity`).
"""
