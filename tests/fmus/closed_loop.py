"""The PythonFMU slaves of rigid-30s (plant, controller, rigid environment) in one process,
wired by port name and stepped as pythonfmu's C++ side steps them for a Jacobi master:
get_real of every Real output, set_real of every connected Real input, do_step of each.
For the tests that hold a slave's fast do_step equal to SlaveBase.do_step."""
H = 0.002


def slaves(fast_step: dict, logged: list):
    """The three slaves, initialised; fast_step: class name -> FAST_STEP (else the default)."""
    from fmus.controller.fpm_controller_slave import HybridController
    from fmus.environment.fpm_rigid_env_slave import RigidEnvironment
    from fmus.plant.fpm_plant_slave import FlexibleManipulator
    out = []
    for cls, name in ((FlexibleManipulator, "plant"), (HybridController, "controller"),
                      (RigidEnvironment, "environment")):
        s = cls(instance_name=name, resources=None)
        if cls.__name__ in fast_step:
            s.FAST_STEP = fast_step[cls.__name__]
        s.log = lambda msg, status=None, *a, **k: logged.append(msg)
        s.enter_initialization_mode()
        s.exit_initialization_mode()
        out.append(s)
    return out


def _reals(s, causality):
    return [(v.name, vr) for vr, v in s.vars.items()
            if v.causality.name == causality and type(v).__name__ == "Real"]


def stepper(sl):
    """step(t) -> the Real outputs of every slave read before the step, and each do_step's
    result."""
    outs = [[vr for _n, vr in _reals(s, "output")] for s in sl]
    source = {}
    for i, s in enumerate(sl):
        for j, (name, _vr) in enumerate(_reals(s, "output")):
            source.setdefault(name, (i, j))
    plan = []
    for i, s in enumerate(sl):
        ins = [(n, vr) for n, vr in _reals(s, "input") if n in source and source[n][0] != i]
        plan.append(([vr for _n, vr in ins], [source[n] for n, _vr in ins]))

    def step(t):
        values = [s.get_real(o) for s, o in zip(sl, outs)]
        for s, (ivr, src) in zip(sl, plan):
            s.set_real(ivr, [values[i][j] for i, j in src])
        return values, [s.do_step(t, H) for s in sl]
    return step


def run(fast_step: dict, steps: int, kept):
    """The three slaves stepped `steps` times, every step asserted OK: (slaves, rows,
    logged), each row the outputs read before the step and kept(slaves) after it."""
    logged = []
    sl = slaves(fast_step, logged)
    step = stepper(sl)
    rows = []
    for i in range(steps):
        values, ok = step(i * H)
        assert all(ok), logged
        rows.append((values, *kept(sl)))
    return sl, rows, logged
