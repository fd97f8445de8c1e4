"""The bare C loop (cosim/engine/baseline.py): the same steps as the master, nothing else."""
import numpy as np
import pytest

from cosim.builders.native import NATIVE_MODELS, build_native, use_native
from cosim.engine.baseline import beside, run_bare_loop
from cosim.engine.master import Master, run_system
from cosim.engine.system import build_system
from cosim.formats import scenario as S

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def native_dir(tmp_path_factory):
    # this machine's binary only: the tests run them here (tests/builders/test_platforms.py
    # builds and checks the others)
    from cosim.builders.toolchain import host_platform
    built = build_native(list(NATIVE_MODELS), tmp_path_factory.mktemp("native"),
                         platforms=(host_platform(),))
    return next(iter(built.values())).parent


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("name", ["rigid-15s", "deformable-15s"])
def test_the_bare_loop_ends_where_the_master_ends_bit_for_bit(name, algorithm, native_dir):
    sc, _ = use_native(S.resolve(name).with_simulation(stop=2.0, algorithm=algorithm),
                       native_dir)
    m = Master(build_system(sc))
    r = m.run()
    b = run_bare_loop(Master(build_system(sc)))
    assert r.completed and b.steps == m.k == 1000
    assert np.array_equal(b.y, m.y)  # every exchanged value: the same 1000 steps
    assert b.median_step_us > 0 and b.real_time_factor > 1


def test_a_changed_parameter_reaches_the_bare_loop(native_dir):
    sc, _ = use_native(S.resolve("rigid-15s").with_simulation(stop=0.5), native_dir)
    stiff = S.resolve("rigid-15s")
    a = run_bare_loop(Master(build_system(sc)))
    from cosim import api
    soft, _ = use_native(api.vary(stiff, set=["environment.k_contact=1e4"]).with_simulation(
        stop=0.5), native_dir)
    b = run_bare_loop(Master(build_system(soft)))
    m = Master(build_system(soft))
    m.run()
    assert not np.array_equal(a.y, b.y) and np.array_equal(b.y, m.y)


def test_beside_reports_the_ratio_and_the_limit(native_dir):
    sc, _ = use_native(S.resolve("rigid-15s").with_simulation(stop=1.0), native_dir)
    system = build_system(sc)
    r = run_system(system, profile=True)
    b = beside(system, r)["bare_loop"]
    assert b["loop"] == "kernel" and 0 < b["master_share"] < 1
    assert b["ratio"] == pytest.approx(r.real_time_factor / b["real_time_factor"])
    assert b["limit_real_time_factor"] > r.real_time_factor * 0.5


def test_beside_skips_pythonfmu_sets_with_the_reason(built_fmus):
    from cosim.builders.pyfmu import SLAVES
    fmu_dir = next(iter(built_fmus.path(n) for n in SLAVES)).parent
    sc = S.resolve("rigid-15s").with_simulation(stop=0.2)
    system = build_system(sc, fmu_dir=fmu_dir)
    b = beside(system, run_system(system, profile=True))["bare_loop"]
    assert "steps native FMUs only" in b["skipped"] and "real_time_factor" not in b
