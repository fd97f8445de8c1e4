"""The co-simulation engine: the host side of the FMUs' FMI calls (:mod:`fmu_host`),
the system of instances and connections checked against the model descriptions
(:mod:`system`), and, by role as in libcosim, the master that connects and steps
(:mod:`master`), the couplings it steps by (:mod:`algorithms`, the extension point), the
observers of a run (:mod:`observers`), its result (:mod:`result`) and the bench's
profiler (:mod:`profiler`).
"""
