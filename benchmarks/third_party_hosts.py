"""The native FMUs under two importers that are not ours: the FMI Compliance Checker
(modelica-tools/FMUComplianceChecker on FMI Library) and the Reference FMUs' ``fmusim``
(modelica/Reference-FMUs, v0.0.39, the last tag that has it), each with its own defaults
(no step given: the checker takes stop time / 500, fmusim the default experiment's step)
and with 2, 4 and 10 ms communication steps. fmusim runs the FMI 3.0 builds too (``cosim
build --native --fmi 3``); the checker reads FMI 1.0 and 2.0 only. Each row names the FMI
version of the FMU it ran.

Neither tool is part of the project: both are built from source outside the repository
and found by their paths, ``$FMUCHECK`` and ``$FMUSIM`` (default
``/work/tools/fmuchk/fmuCheck.linux64`` and ``/work/tools/fmusim/fmusim``). A tool that is
not there is skipped with the reason; the other still runs.

A run is ``ok`` when the tool exits 0 within ``--timeout`` seconds, simulated to the stop
time and its log (stdout and stderr, the FMU's messages included) has no error or fatal
line. Each row names the tool, FMU, step, status, seconds and the first error lines.

Run:  python benchmarks/third_party_hosts.py [--fmus DIR] [--fmus3 DIR] [--timeout 120]
                                             [--out docs/bench/third_party_hosts.json]
(the FMUs default to ``cosim build --native``'s folders, FMI 2.0 and 3.0, built first if
stale)
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Dict, List, Optional
from xml.etree import ElementTree as ET

REPO = Path(__file__).resolve().parents[1]
TOOLS = {
    "fmuCheck": ("FMUCHECK", "/work/tools/fmuchk/fmuCheck.linux64"),
    "fmusim": ("FMUSIM", "/work/tools/fmusim/fmusim"),
}
# what the tools were built from (neither reports its own version: the checker's banner
# says "Test", fmusim --version its tag only)
SOURCES = {
    "fmuCheck": "modelica-tools/FMUComplianceChecker c704b98 on "
                "modelon-community/fmi-library 2.0.3 (cmake, gcc)",
    "fmusim": "modelica/Reference-FMUs v0.0.39 fmusim/ (gcc; libxml2, minizip, zlib and "
              "SUNDIALS CVODE 6.4 from Debian 12)",
}
STEPS = (None, 0.002, 0.004, 0.01)   # None: the tool's own default
# the FMI versions each tool imports (the checker: FMI 1.0 and 2.0 only)
FMI_VERSIONS = {"fmuCheck": (2,), "fmusim": (2, 3)}
NOT_RUN = {("fmuCheck", 3): "the FMI Compliance Checker reads FMI 1.0 and 2.0 only"}
FMUS = ("FlexibleManipulator", "HybridController", "RigidEnvironment",
        "DeformableEnvironment", "NonuniformEnvironment")
# a log line that reports an error: the checker's "[ERROR]"/"[FATAL]" and its summary,
# fmusim's and the FMU's "[error]"/"[fatal]" messages, a failing status
_ERROR_LINE = re.compile(r"\[(error|fatal)\]|status: (discard|error|fatal)"
                         r"|terminated at time|failed with status", re.I)
_CHECKER_ERRORS = re.compile(r"^\s*(\d+) Error\(s\)", re.M)
_CHECKER_FATAL = re.compile(r"Fatal error\(s\) occurred", re.I)


def tool_path(name: str) -> Optional[Path]:
    """The tool's executable ($VAR or the default location), or None if there is none."""
    var, default = TOOLS[name]
    p = Path(os.environ.get(var) or default)
    return p if p.is_file() and os.access(p, os.X_OK) else None


def missing_reason(name: str) -> str:
    var, default = TOOLS[name]
    where = os.environ.get(var) or default
    return (f"{name} not found at {where} (build it from source and set ${var} to the "
            f"executable)")


def default_experiment(fmu: Path) -> Dict[str, float]:
    with zipfile.ZipFile(fmu) as z:
        de = ET.fromstring(z.read("modelDescription.xml")).find("DefaultExperiment")
    return {k: float(v) for k, v in (de.attrib if de is not None else {}).items()}


def command(tool: str, exe: Path, fmu: Path, step: Optional[float], work: Path) -> List[str]:
    if tool == "fmuCheck":
        cmd = [str(exe), "-l", "3", "-k", "cs", "-o", str(work / "out.csv")]
        if step is not None:
            cmd += ["-h", repr(step)]
        return cmd + [str(fmu)]
    cmd = [str(exe), "--interface-type", "cs", "--logging-on", "--log-level", "warning",
           "--output-file", str(work / "out.csv")]
    if step is not None:
        cmd += ["--output-interval", repr(step)]
    return cmd + [str(fmu)]


def error_lines(tool: str, log: str) -> List[str]:
    lines = [ln.strip() for ln in log.splitlines() if _ERROR_LINE.search(ln)]
    if tool == "fmuCheck":
        n = sum(int(x) for x in _CHECKER_ERRORS.findall(log))
        if n and not lines:
            lines.append(f"the checker reported {n} error(s)")
        if _CHECKER_FATAL.search(log):
            lines.append("the checker reported a fatal error")
    return lines


def last_time(csv: Path) -> Optional[float]:
    """The time of the last output row of the tool's CSV (None if there is none)."""
    if not csv.is_file():
        return None
    rows = [ln for ln in csv.read_text(errors="replace").splitlines() if ln.strip()]
    for ln in reversed(rows[1:]):
        try:
            return float(re.split(r"[,;]", ln)[0])
        except ValueError:
            continue
    return None


def fmi_version(fmu: Path) -> int:
    with zipfile.ZipFile(fmu) as z:
        v = ET.fromstring(z.read("modelDescription.xml")).get("fmiVersion", "")
    return int(v.split(".")[0]) if v[:1].isdigit() else 0


def run_one(tool: str, exe: Path, fmu: Path, step: Optional[float],
            timeout: float = 120.0) -> dict:
    """One tool on one FMU at one step: a row of the table."""
    stop = default_experiment(fmu).get("stopTime")
    with tempfile.TemporaryDirectory(prefix="hosts_") as td:
        work = Path(td)
        cmd = command(tool, exe, fmu, step, work)
        t0 = time.perf_counter()
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                               cwd=td, errors="replace")
            log, rc = r.stdout + r.stderr, r.returncode
        except subprocess.TimeoutExpired as e:
            out = (e.stdout or b"") + (e.stderr or b"")
            log = out.decode(errors="replace") if isinstance(out, bytes) else out
            rc = None
        seconds = time.perf_counter() - t0
        end = last_time(work / "out.csv")
    errors = error_lines(tool, log)
    if rc is None:
        errors.insert(0, f"no result within {timeout:g} s")
    elif rc != 0 and not errors:
        errors.append(f"exit status {rc}")
    reached = end is not None and stop is not None and end >= stop - 1e-9 * max(1.0, stop)
    if rc == 0 and not reached and not errors:
        errors.append(f"stopped at t = {end} s before the stop time {stop} s")
    return {"tool": tool, "fmu": fmu.stem, "fmi": fmi_version(fmu), "step": step,
            "stop_time": stop,
            "status": "ok" if not errors else "failed", "exit_status": rc,
            "t_end": end, "seconds": round(seconds, 3), "errors": errors[:3]}


def run_hosts(fmu_dir: Path, steps=STEPS, fmus=FMUS, timeout: float = 120.0,
              fmu_dir3: Optional[Path] = None) -> dict:
    """Every available tool on every FMU at every step, the FMI 2.0 FMUs of `fmu_dir` and
    the FMI 3.0 ones of `fmu_dir3` (if given) where the tool reads them:
    {"skipped": {...}, "not_run": [...], "runs": [...]}."""
    skipped, runs, not_run = {}, [], []
    dirs = {2: fmu_dir, 3: fmu_dir3}
    for tool in TOOLS:
        exe = tool_path(tool)
        if exe is None:
            skipped[tool] = missing_reason(tool)
            continue
        for fmi, d in dirs.items():
            if d is None:
                continue
            if fmi not in FMI_VERSIONS[tool]:
                not_run.append({"tool": tool, "fmi": fmi, "why": NOT_RUN[(tool, fmi)]})
                continue
            for name in fmus:
                for step in steps:
                    fmu = (Path(d) / f"{name}.fmu").resolve()
                    runs.append(run_one(tool, exe, fmu, step, timeout))
    return {"skipped": skipped, "not_run": not_run, "runs": runs}


def _table(doc: dict) -> str:
    lines = [f"{'tool':9s} {'FMU':22s} {'FMI':3s} {'step':>8s} {'status':7s} {'s':>6s}  "
             f"first error"]
    for r in doc["runs"]:
        step = "default" if r["step"] is None else f"{r['step'] * 1e3:g} ms"
        lines.append(f"{r['tool']:9s} {r['fmu']:22s} {r['fmi']:<3d} {step:>8s} "
                     f"{r['status']:7s} {r['seconds']:6.2f}  {(r['errors'] or [''])[0][:80]}")
    for r in doc.get("not_run", ()):
        lines.append(f"{r['tool']}: FMI {r['fmi']} not run: {r['why']}")
    for tool, why in doc["skipped"].items():
        lines.append(f"{tool}: skipped: {why}")
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmus", help="folder of the native FMUs (default: cosim build "
                    "--native's, built first if stale)")
    ap.add_argument("--fmus3", help="folder of the FMI 3.0 native FMUs (default: cosim "
                    "build --native --fmi 3's, built first if stale)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per run")
    ap.add_argument("--out", default=str(REPO / "docs" / "bench" / "third_party_hosts.json"))
    args = ap.parse_args(argv)
    from cosim.builders.native import build_native, default_out
    dirs = {}
    for fmi, given in ((2, args.fmus), (3, args.fmus3)):
        if given:
            dirs[fmi] = Path(given).resolve()
        else:
            dirs[fmi] = REPO / default_out(fmi)
            build_native(out_dir=dirs[fmi], fmi=fmi)
        missing = [n for n in FMUS if not (dirs[fmi] / f"{n}.fmu").is_file()]
        if missing:
            print(f"third_party_hosts: no {', '.join(missing)} in {dirs[fmi]}",
                  file=sys.stderr)
            return 2
    doc = run_hosts(dirs[2], timeout=args.timeout, fmu_dir3=dirs[3])
    doc["tools"] = {t: {"path": str(tool_path(t)), "source": SOURCES[t]}
                    for t in TOOLS if tool_path(t)}
    print(_table(doc))
    if doc["runs"]:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0 if all(r["status"] == "ok" for r in doc["runs"]) else 1


if __name__ == "__main__":
    sys.exit(main())
