"""A signal that arrives while the master instantiates and initialises the FMUs (stand-in
PythonFMU builds, run in this process): the FMUs' own Python code must not see it (pythonfmu
reported fmi2Fatal "[ctor] findClass KeyboardInterrupt"); the run ends as interrupted, with
its initial point recorded and the signal named, and the previous handlers come back."""
import os
import signal

import pytest

from cosim import api
from cosim.engine import fmu_host
from fixtures.master.standins import build_standins, scenario_file

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmus():
    return build_standins()


@pytest.mark.parametrize("sig, words", [(signal.SIGINT, "interrupted at t = 0 s"),
                                        (signal.SIGTERM, "terminated (SIGTERM) at t = 0 s")])
@pytest.mark.parametrize("call", ["instantiate", "enter_initialization_mode",
                                  "exit_initialization_mode"])
def test_a_signal_during_fmu_set_up_is_held_until_the_call_returns(fmus, tmp_path, monkeypatch,
                                                                   sig, words, call):
    original = getattr(fmu_host.Fmu, call)
    sent = []

    def with_signal(self, *args, **kw):
        if not sent:  # once (a second signal means "now")
            sent.append(self.name)
            os.kill(os.getpid(), sig)  # handled at the next bytecode: inside the FMU's code
        return original(self, *args, **kw)

    monkeypatch.setattr(fmu_host.Fmu, call, with_signal)
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    r = api.run(scenario_file(tmp_path, fmus, stop=1.0), out=tmp_path / "out", plot=False)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    assert r.interrupted and r.signal == sig and r.error == words
    assert "Fatal" not in r.error and len(r.time) == 1 and r.time[0] == 0.0
    assert [p.name for p in r.paths] == ["s.csv", "s.json"]
    assert (tmp_path / "out" / "s.csv").read_text().count("\n") == 2  # header, initial row


def test_two_runs_of_one_name_into_one_folder_in_one_process_are_refused(fmus, tmp_path):
    from cosim.results.files import claim
    with claim(tmp_path, "s"):
        with pytest.raises(api.OutDirError, match=r"another run \(process \d+\) is writing "
                                                  r"s's results there"):
            api.run(scenario_file(tmp_path, fmus, stop=0.1), out=tmp_path, plot=False)
    assert not (tmp_path / ".s.lock").exists()  # removed on release
    r = api.run(scenario_file(tmp_path, fmus, stop=0.1), out=tmp_path, plot=False)
    assert r.completed and (tmp_path / "s.csv").is_file() and not (tmp_path / ".s.lock").exists()
