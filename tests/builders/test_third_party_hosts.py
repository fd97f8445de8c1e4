"""The five native FMUs under the FMI Compliance Checker and the Reference FMUs' fmusim,
built from source outside the repository (benchmarks/third_party_hosts.py finds them by
$FMUCHECK / $FMUSIM or under /work/tools): with each tool's own defaults and with 2, 4 and
10 ms steps, no error in their logs; fmusim the FMI 3.0 builds too. Skipped, with the
reason, where a tool is absent."""
import importlib.util
from pathlib import Path

import pytest
from fixtures.processes import HANG  # a hang guard, never a speed limit


REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("third_party_hosts",
                                               REPO / "benchmarks" / "third_party_hosts.py")
hosts = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(hosts)

# the checker's log of the controller at its default step before steps of k samples were
# accepted (a Discard at t = 0): what the detection must find
OLD_CHECKER_LOG = """\
[INFO][FMUCHK] Simulation finished successfully? No
[ERROR][FMU status:Error] ctrl: communication step size h = 0.004 s does not divide the
[FATAL][FMUCHK] Simulation loop terminated at time 0 since FMU returned status: Discard
FMU check summary:
FMU reported:
\t1 warning(s) and error(s)
Checker reported:
\t0 Warning(s)
\t1 Error(s)
\t1 Fatal error(s) occurred during processing
"""
CLEAN_CHECKER_LOG = """\
FMU check summary:
FMU reported:
\t0 warning(s) and error(s)
Checker reported:
\t0 Warning(s)
\t0 Error(s)
"""


def test_the_log_check_finds_the_old_failure_and_passes_a_clean_log():
    found = hosts.error_lines("fmuCheck", OLD_CHECKER_LOG)
    assert any("terminated at time 0" in ln for ln in found)
    assert "the checker reported a fatal error" in found
    assert hosts.error_lines("fmuCheck", CLEAN_CHECKER_LOG) == []
    assert hosts.error_lines("fmusim", "[error] fmi2DoStep failed with status 2") != []


def test_an_absent_tool_is_skipped_with_its_reason(monkeypatch, tmp_path):
    monkeypatch.setenv("FMUCHECK", str(tmp_path / "nothing"))
    assert hosts.tool_path("fmuCheck") is None
    assert "set $FMUCHECK" in hosts.missing_reason("fmuCheck")


def test_each_tool_runs_the_fmi_versions_it_reads(tmp_path, monkeypatch):
    assert hosts.FMI_VERSIONS == {"fmuCheck": (2,), "fmusim": (2, 3)}
    monkeypatch.setattr(hosts, "tool_path", lambda t: tmp_path)  # both "present"
    doc = hosts.run_hosts(tmp_path, steps=(), fmus=(), fmu_dir3=tmp_path)  # runs nothing
    assert doc["runs"] == []
    assert doc["not_run"] == [{"tool": "fmuCheck", "fmi": 3,
                               "why": hosts.NOT_RUN[("fmuCheck", 3)]}]


@pytest.mark.fmu
@pytest.mark.parametrize("tool, fmi", [(t, v) for t in hosts.TOOLS
                                       for v in hosts.FMI_VERSIONS[t]])
def test_the_native_fmus_run_under_the_tool_with_its_defaults_and_2_4_10_ms(tool, fmi,
                                                                           request):
    exe = hosts.tool_path(tool)
    if exe is None:
        pytest.skip(hosts.missing_reason(tool))
    folder = request.getfixturevalue("native_five" if fmi == 2 else "native_five_fmi3")
    failed = []
    for name in hosts.FMUS:
        for step in hosts.STEPS:
            row = hosts.run_one(tool, exe, folder / f"{name}.fmu", step, timeout=HANG)
            assert row["fmi"] == fmi
            if row["status"] != "ok":
                failed.append(f"{name} at {step or 'default'}: {row['errors']}")
            else:
                assert row["t_end"] == pytest.approx(row["stop_time"])
    assert not failed, "\n".join(failed)
