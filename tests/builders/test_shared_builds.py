"""The session's cross-compiled native set is built once and shared by every module and
every pytest-xdist worker (tests/fixtures/native_sets.py): a cold cross build of five
FMUs is minutes on a busy machine, and built once per module it ran into the compile
limit."""
import threading
import time
from pathlib import Path

from cosim.builders import native
from fixtures import native_sets


class _Factory:
    """tmp_path_factory of one xdist worker: its own basetemp under the session's folder."""

    def __init__(self, base: Path):
        self.base = base
        base.mkdir(parents=True, exist_ok=True)

    def getbasetemp(self) -> Path:
        return self.base


class _Built:
    def path(self, name):
        return Path("/nowhere") / f"{name}.fmu"


def test_two_workers_share_one_build_the_second_waiting_for_the_first(tmp_path, monkeypatch):
    calls = []
    started = threading.Event()

    def fake_build(names, out, **kw):
        calls.append((tuple(names), Path(out), kw["fmi"]))
        started.set()
        time.sleep(0.3)  # the second worker must wait on the lock, not build again
        for n in names:
            (Path(out) / f"{n}.fmu").write_text("built")
    monkeypatch.setattr(native, "build_native", fake_build)
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw0")
    got = {}

    def worker(name):
        got[name] = native_sets.shared_native(_Built(), _Factory(tmp_path / f"popen-{name}"))
    first = threading.Thread(target=worker, args=("gw0",))
    first.start()
    assert started.wait(60)  # an event: the first worker is building
    second = threading.Thread(target=worker, args=("gw1",))
    second.start()
    first.join(60)
    second.join(60)
    assert got["gw0"] == got["gw1"] == tmp_path / "native_shared_fmi2"
    assert len(calls) == 1 and calls[0][2] == 2
    assert all((got["gw1"] / f"{n}.fmu").read_text() == "built" for n in native.NATIVE_MODELS)
    # FMI 3.0 is a set of its own, and a later module of the same worker builds nothing
    native_sets.shared_native(_Built(), _Factory(tmp_path / "popen-gw0"), fmi=3)
    native_sets.shared_native(_Built(), _Factory(tmp_path / "popen-gw0"))
    assert [c[2] for c in calls] == [2, 3]
