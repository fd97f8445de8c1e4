"""The controller template against rigid-30s's bounds: `cosim new controller` in both
languages, each folder's scenario checked by `cosim check` in a process of its own (a
rebuilt FMU runs in a fresh process), beside the shipped controller on rigid-30s.

Each row: the scenario, its errors (docs/controllers.md's table), whether its [expect]
bounds held, and the real-time factor of that run (machine-dependent).

Run:  python benchmarks/controller_template.py [--out docs/controllers/template.json]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import List, Optional

REPO = Path(__file__).resolve().parents[1]
NAMES = {"python": "TemplatePython", "c": "TemplateC"}


def _check(scenario: str, out: Path) -> dict:
    """`cosim check SCENARIO --out OUT` in a fresh process; its run's JSON document."""
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "check", scenario, "--quiet",
                        "--out", str(out)], capture_output=True, text=True, cwd=REPO)
    if r.returncode not in (0, 1):
        raise SystemExit(f"cosim check {scenario}: exit {r.returncode}: {r.stderr.strip()}")
    name = Path(scenario).stem if scenario.endswith(".toml") else scenario
    return json.loads((out / f"{name}.json").read_text())


def measure(work: Path) -> List[dict]:
    import cosim
    rows = [_check("rigid-30s", work / "check")]
    for language, name in NAMES.items():
        folder = cosim.new_controller(name, language=language, out=work, force=True)
        doc = _check(str(folder / "scenarios" / f"{name}-rigid-30s.toml"), work / "check")
        doc["language"] = language
        rows.append(doc)
    return rows


def table(doc: dict) -> str:
    """The markdown table of docs/controllers.md."""
    head = ("| scenario | controller | max force error [N] | max position error [mm] "
            "| max deflection [rad] | max penetration [mm] | rigid-30s's bounds |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for d in doc["runs"]:
        m = d["metrics"]
        who = (f"`cosim new controller --language {d['language']}`" if "language" in d
               else "the shipped `HybridController`")
        ok = d.get("expect", {}).get("passed")
        lines.append(f"| `{d['scenario']}` | {who} | {m['max_force_error']:.3g} "
                     f"| {m['max_position_error'] * 1e3:.3g} | {m['max_deflection']:.3g} "
                     f"| {m['max_penetration'] * 1e3:.3g} | {'kept' if ok else 'not kept'} |")
    return "\n".join(lines) + "\n"


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "docs" / "controllers" / "template.json"))
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="controller_template_") as td:
        rows = measure(Path(td))
    doc = {"date": time.strftime("%Y-%m-%d"), "load_average": os.getloadavg()[0],
           "runs": [{k: d[k] for k in ("scenario", "status", "metrics", "expect")}
                    | ({"language": d["language"]} if "language" in d else {})
                    for d in rows]}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
    print(table(doc), end="")
    print(f"wrote {args.out}")
    sys.stdout.flush()
    os._exit(0)  # the PythonFMU binaries' teardown (docs/other-tools.md)


if __name__ == "__main__":
    raise SystemExit(main())
