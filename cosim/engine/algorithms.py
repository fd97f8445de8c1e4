"""The couplings (libcosim's algorithm role): how one macro step exchanges values between
the instances. This is the extension point: subclass :class:`Coupling`, implement its
:meth:`~Coupling.step`, and :func:`register_coupling` it so that ``[simulation] coupling =
"name"`` selects it.

Shipped: :class:`GaussSeidel` and :class:`Jacobi` (the explicit local-impedance coupling,
by ``[simulation] algorithm``) and :class:`Iterative` (repeated steps with FMU state
rollback). All of them step through the one routine :func:`sweep`.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Dict, List

import numpy as np

from cosim.engine.fmu_host import FmuError
from cosim.engine.system import System

if TYPE_CHECKING:
    from cosim.engine.master import Master

__all__ = ["Coupling", "GaussSeidel", "Jacobi", "Iterative", "COUPLINGS", "register_coupling",
           "sweep"]


class Coupling:
    """How one macro step from t over h is taken. The extension point for
    coupling schemes: subclass, implement :meth:`step`, and register it with
    :func:`register_coupling` so that ``[simulation] coupling = "name"`` selects it."""

    name = "coupling"

    def prepare(self, master: "Master") -> None:
        """Once, after initialisation."""

    def step(self, master: "Master", t: float, h: float) -> None:
        raise NotImplementedError


class GaussSeidel(Coupling):
    """Each instance, in stepping order, gets the newest values of its sources."""

    name = "gauss-seidel"

    def step(self, master, t, h):
        sweep(master, master.units, t, h, False)


class Jacobi(Coupling):
    """Every instance gets its sources' values at t: all inputs first, then all steps."""

    name = "jacobi"

    def step(self, master, t, h):
        sweep(master, master.units, t, h, True)


class Iterative(Coupling):
    """Repeat each macro step with FMU state rollback until the exchanged values converge
    (relative change <= tolerance, at most max_iterations sweeps): the inputs of each
    repetition are the previous sweep's values at t + h, so the fixed point is the
    implicit (end-of-step) coupling. Each sweep is Gauss-Seidel or Jacobi.

    Which instances are repeated: those that exchange values in both directions
    with an instance whose outputs depend directly on its inputs (an algebraic loop at the
    communication points: here plant <-> environment), or every instance when there is no
    such loop. The others are stepped once per macro step, in their place in the stepping
    order: before the loop if they come before all its instances, after it has converged
    otherwise. That keeps a sampled controller a sampled controller: its inputs are the
    samples at the communication point and its held outputs act over the step to come;
    repeating it with values from the end of the step would make it act on measurements it
    has not taken yet (a non-causal controller, not the one the scenario describes).

    A repeated step hands the plant the law the environment reported at the previous sweep's
    END tip, with that tip as its law point (law_x, law_y): the plant re-bases it to its own
    start tip (port contract), so the fixed point is the law linearised at the end of the
    step (a linear surface reports the same law: converged at the second sweep).
    """

    name = "iterative"

    def __init__(self, sweep: Coupling, max_iterations: int = 10, tolerance: float = 1e-9):
        self.sweep = sweep
        self.jacobi = isinstance(sweep, Jacobi)
        self.max_iterations = max_iterations
        self.tolerance = tolerance
        self.iterations: List[int] = []
        self.unconverged = 0

    @staticmethod
    def loop_instances(system: System) -> List[str]:
        """Instance names in a direct-feedthrough exchange loop (class docstring), in
        stepping order; all instances if there is none."""
        from cosim.engine.system import _dependencies
        feeds: Dict[str, set] = {n: set() for n in system.order}     # target -> sources
        for c in system.connections:
            feeds[c.target.instance].add(c.source.instance)
        loop = set()
        for n in system.order:
            deps = _dependencies(system.fmus[n])
            through = set()
            for d in deps.values():
                through |= set(system.fmus[n].variables) if d is None else d
            if not through:
                continue
            senders = {c.source.instance for c in system.connections
                       if c.target.instance == n and c.target.name in through}
            receivers = {m for m in system.order if n in feeds[m]}
            both = (senders & receivers) - {n}
            if both:
                loop |= both | {n}
        return [n for n in system.order if n in loop] or list(system.order)

    def prepare(self, master):
        names = self.loop_instances(master.system)
        units = master.units
        self.group = [u for u in units if u.name in names]
        first = units.index(self.group[0])
        self.before = [u for u in units[:first] if u.name not in names]
        self.after = [u for u in units[first:] if u.name not in names]
        for u in self.group:
            if not u.fmu.can_get_set_state:
                raise FmuError(u.name, "fmi2GetFMUstate", None,
                               detail=f"{u.fmu.model_identifier} cannot get and set its FMU "
                                      "state (canGetAndSetFMUstate is false), which iterative "
                                      "coupling needs")
        self.states = [None] * len(self.group)
        group_keys = {n for n in names}
        src = [master.index[c.source.key] for c in master.system.connections
               if c.target.instance in group_keys and c.target.type == "Real"
               and c.source.instance in group_keys]
        self.exchanged = np.unique(np.array(src, dtype=np.intp))
        self.previous = np.empty(len(self.exchanged))

    def step(self, master, t, h):
        y = master.y
        jacobi = self.jacobi
        if self.before:
            sweep(master, self.before, t, h, False)
        for i, u in enumerate(self.group):
            self.states[i] = u.fmu.get_state(self.states[i])
        for it in range(1, self.max_iterations + 1):
            y.take(self.exchanged, out=self.previous, mode="clip")
            sweep(master, self.group, t, h, jacobi)
            now = y[self.exchanged]
            if it > 1 and np.all(np.abs(now - self.previous)
                                 <= self.tolerance * np.maximum(1.0, np.abs(now))):
                break
            if it == self.max_iterations:
                self.unconverged += 1
                break
            for i, u in enumerate(self.group):
                u.fmu.set_state(self.states[i])
        self.iterations.append(it)
        if self.after:
            sweep(master, self.after, t, h, False)

    def finish(self, master):
        for i, u in enumerate(getattr(self, "group", ())):
            if self.states[i] is not None:
                try:
                    u.fmu.free_state(self.states[i])
                except FmuError:
                    pass


def sweep(master, units, t, h, jacobi: bool) -> None:
    """The one step routine of every coupling: `units` (in stepping order) from t over h.
    Gauss-Seidel (jacobi false): each instance takes its inputs from master.y as the
    instances before it left them, then steps and writes its outputs back. Jacobi: every
    instance's inputs are taken first (the values at t), then all step, then all outputs
    are read. Each instance's outputs are checked finite (a dot product with ones: NaN or
    inf in, NaN or inf out) once written to master.y."""
    y = master.y
    take = y.take
    if jacobi:
        for u in units:
            if u.n_in:
                take(u.src, out=u.u, mode="clip")
    for u in units:
        if u.n_in:
            if not jacobi:
                take(u.src, out=u.u, mode="clip")
            u.fmu.set_inputs()
        if u.slow_in:
            u.set_slow_inputs(y)
        u.fmu.do_step(t, h)
        if not jacobi:
            u.fmu.get_outputs()
            if u.slow_out:
                u.get_slow_outputs(y)
            s = u.yview.dot(u.ones)
            if s - s != 0.0:
                master.non_finite(u, t + h)
    if jacobi:
        for u in units:
            u.fmu.get_outputs()
            if u.slow_out:
                u.get_slow_outputs(y)
            s = u.yview.dot(u.ones)
            if s - s != 0.0:
                master.non_finite(u, t + h)


COUPLINGS: Dict[str, Callable] = {}


def register_coupling(name: str, factory: Callable) -> None:
    """factory(master) -> Coupling; selected by [simulation] coupling = name."""
    COUPLINGS[name] = factory


def _explicit(master):
    return Jacobi() if master.algorithm == "jacobi" else GaussSeidel()


def _iterative(master):
    sim = master.system.scenario.simulation
    return Iterative(_explicit(master), sim.max_iterations, sim.tolerance)


# the port contract's local impedance law is exchanged explicitly: nothing more to do here
register_coupling("local-impedance", _explicit)
register_coupling("iterative", _iterative)
