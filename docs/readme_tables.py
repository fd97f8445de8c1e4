"""Tables of README.md produced from a run, so that a table cannot drift from the code.

    python docs/readme_tables.py check              # run `cosim check`, print the table
    python docs/readme_tables.py check --write      # ... and rewrite it in README.md
    python docs/readme_tables.py check --results results/check   # from an earlier run
    python docs/readme_tables.py masters --results results/masters   # bench_masters.py's

A table lives in README.md between two marker comments, with the command that makes it
named beside it:

    <!-- table: NAME (python docs/readme_tables.py NAME --write) -->
    | ... the generated markdown ... |
    <!-- /table -->

``rewrite(text, NAME, markdown)`` replaces what is between the markers of NAME and nothing
else. Another table joins by adding a function ``NAME(args) -> markdown`` to TABLES (and
its options to ``main``).
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"


def rewrite(text: str, name: str, markdown: str) -> str:
    """`text` with the block between ``<!-- table: name ... -->`` and the next
    ``<!-- /table -->`` replaced by `markdown` (ValueError if the markers are missing)."""
    pattern = re.compile(r"(<!-- table: " + re.escape(name) + r"\b[^\n]*-->\n)(.*?)(<!-- /table -->)",
                         re.S)
    if len(pattern.findall(text)) != 1:
        raise ValueError(f"README.md needs exactly one '<!-- table: {name} ... -->' ... "
                         f"'<!-- /table -->' block")
    return pattern.sub(lambda m: m.group(1) + markdown.rstrip("\n") + "\n" + m.group(3), text)


# ---------------------------------------------------------------- the `cosim check` table
def _g(v, scale=1.0, digits=3, fmt="#"):
    return "-" if v is None else f"{v * scale:{fmt}.{digits}g}"


def check_table(docs) -> str:
    """The markdown table of `cosim check` results (the JSON documents of its runs)."""
    head = ("| scenario | max force error [N] | rms force error [N] | max position error [mm] "
            "| rms position error [mm] | max deflection [rad] | max penetration [mm] "
            "| real-time factor | expectations |")
    rows = [head, "|" + "---|" * (head.count("|") - 1)]
    for d in docs:
        m, paper = d["metrics"], d.get("paper", {})

        def with_paper(key, scale=1.0):
            p = paper.get(key)
            return _g(m.get(key), scale) + (f" ({_g(p, scale, fmt='')})" if p is not None else "")

        ok = d.get("expect", {}).get("passed")
        rows.append(" | ".join([
            f"| `{d['scenario']}`", with_paper("max_force_error"), _g(m.get("rms_force_error")),
            with_paper("max_position_error", 1e3), _g(m.get("rms_position_error"), 1e3),
            _g(m.get("max_deflection")), _g(m.get("max_penetration"), 1e3),
            _g(m.get("real_time_factor"), digits=2, fmt=""),
            "met" if ok else ("not met" if ok is False else "-")]) + " |")
    return "\n".join(rows) + "\n"


def check(args) -> str:
    from cosim.scenario import shipped
    results = Path(args.results) if args.results else REPO / "results" / "check"
    if not args.results:  # run every shipped scenario, as a user would
        r = subprocess.run([sys.executable, "-m", "cosim.cli", "check", "--quiet", "--out",
                            str(results)], cwd=REPO, stdout=sys.stderr)
        if r.returncode not in (0, 1):
            sys.exit(f"readme_tables: cosim check failed (exit status {r.returncode})")
    docs = []
    names = sorted(shipped(), key=lambda n: (ORDER.index(n) if n in ORDER else len(ORDER), n))
    for name in names:
        f = results / f"{name}.json"
        if not f.is_file():
            sys.exit(f"readme_tables: no {f}: run `cosim check --out {results}` first")
        docs.append(json.loads(f.read_text()))
    return check_table(docs)


# ---------------------------------------------------------------- the per-master table
def masters(args) -> str:
    """Issue 11's table: each shipped scenario in cosim's Gauss-Seidel and Jacobi masters and
    in libcosim (benchmarks/bench_masters.py, about 15 minutes on one free core; --results
    DIR takes its masters.json from an earlier `bench_masters.py --out DIR`)."""
    results = Path(args.results) if args.results else REPO / "results" / "masters"
    if not args.results:
        r = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_masters.py"),
                            "--out", str(results)], cwd=REPO, stdout=sys.stderr)
        if r.returncode != 0:
            sys.exit(f"readme_tables: bench_masters.py failed (exit status {r.returncode})")
    f = results / "masters.json"
    if not f.is_file():
        sys.exit(f"readme_tables: no {f}: run `python benchmarks/bench_masters.py --out "
                 f"{results}` first")
    sys.path.insert(0, str(REPO / "benchmarks"))
    from bench_masters import table
    docs = json.loads(f.read_text())
    docs.sort(key=lambda d: ORDER.index(d["scenario"]) if d["scenario"] in ORDER else len(ORDER))
    return table(docs) + "\n"


ORDER = ("rigid-30s", "rigid-15s", "deformable-15s", "nonuniform-24s")  # the paper's
TABLES = {"check": check, "masters": masters}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python docs/readme_tables.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("table", choices=sorted(TABLES))
    ap.add_argument("--results", metavar="DIR", help="take the runs' JSON files from DIR "
                    "instead of running (check: a `cosim check --out DIR` folder; masters: a "
                    "`benchmarks/bench_masters.py --out DIR` folder)")
    ap.add_argument("--write", action="store_true", help="rewrite the table in README.md")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    markdown = TABLES[args.table](args)
    print(markdown, end="")
    if args.write:
        README.write_text(rewrite(README.read_text(), args.table, markdown))
        print(f"(rewritten in {README})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
