"""The one-FMU export (`cosim export NAME --fmu`) against cosim's own runs: the table of
differences in "The whole system as one FMU".

    python benchmarks/one_fmu.py [--out DIR] [--json FILE]   # run, write FILE, print the table
    python benchmarks/one_fmu.py --table [--json FILE]        # print the table of FILE
    python benchmarks/one_fmu.py --write-doc [--json FILE]    # put it in the docs page

FILE defaults to docs/one-fmu/one_fmu.json. For rigid-30s and deformable-15s, each exported
twice (the scenario's Gauss-Seidel, and `--algorithm jacobi`), native FMUs inside: the one
FMU in libcosim (every 2 ms step), in FMPy's `simulate_fmu` with no option but the stop time
(FMPy's own output interval) and in `cosim run NAME.fmu`, each against `cosim run NAME
--native --algorithm A` at the same time points: the largest difference over the 21
recorded variables, the scenario's max force and position errors as each run scores them,
whether it keeps the scenario's [expect], and the median wall time of 3 runs (the run in
its process: loading and stepping, not the interpreter's start). Each tool runs in a fresh
interpreter (cosim.interop.ssp_tools); `cosim run NAME.fmu` in this one.
"""
from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
import tempfile
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

DEFAULT_JSON = REPO / "docs" / "one-fmu" / "one_fmu.json"
DOC = REPO / "docs" / "other-tools.md"
SCENARIOS = ("rigid-30s", "deformable-15s")
ALGORITHMS = ("gauss-seidel", "jacobi")
SCHEDULING = {"gauss-seidel": "sequential: plant, controller, environment",
              "jacobi": "parallel (one thread)"}
TOOLS = {"libcosim": "libcosim", "fmpy": "FMPy `simulate_fmu`", "cosim": "`cosim run NAME.fmu`"}


def _score(sc, cols):
    """(max force error, max position error, [expect] kept) of a tool's columns."""
    from cosim.interop.ssp_tools import as_result
    from cosim.results import metrics
    res = as_result(sc, cols)
    m = metrics.compute(res)
    return m["max_force_error"], m["max_position_error"], \
        metrics.check_expectations(res, m) == []


def _at(ref, times):
    """`ref`'s rows at `times` (each a time point of ref)."""
    import numpy as np
    idx = np.searchsorted(ref["time"], times - 1e-9)
    if not np.allclose(ref["time"][idx], times, rtol=0, atol=1e-9):
        raise ValueError("time points that the reference run does not have")
    return {k: (v[idx] if getattr(v, "ndim", 0) else v) for k, v in ref.items()}


def measure(out: Path, repeats: int = 3) -> dict:
    import fmpy
    import fmu_manipulation_toolbox.version as fmt_version
    import libcosimpy  # noqa: F401
    import numpy as np
    from importlib.metadata import version

    from cosim import api, cli
    from cosim.exporters.container import container_platforms, platforms
    from cosim.interop.ssp_tools import max_difference, run_in_subprocess

    native = {n: Path(p) for n, p in api.build(native=True).items()}
    native_dir = next(iter(native.values())).parent
    doc = {"repeats": repeats, "versions": {"fmu-manipulation-toolbox": fmt_version.__version__,
                        "fmpy": fmpy.__version__, "libcosimpy": version("libcosimpy")},
           "runtime_platforms": container_platforms(), "runs": []}
    for name in SCENARIOS:
        for alg in ALGORITHMS:
            where = out / f"{name}-{alg}"
            if cli.main(["export", name, "--fmu", "--fmus", str(native_dir), "--algorithm",
                         alg, "--out", str(where)]) != 0:
                raise SystemExit(f"cosim export {name} --fmu failed")
            fmu = where / f"{name}.fmu"
            doc["platforms"] = platforms(fmu)
            sc = api.load(fmu)
            def median(run):   # the first run's records, the median of the wall times
                got = [run(i) for i in range(repeats)]
                got[0]["_wall_time_s"] = np.array(statistics.median(
                    float(g["_wall_time_s"]) for g in got))
                return got[0]

            ref = median(lambda i: run_in_subprocess("cosim", name, where / f"cosim{i}.npz",
                                                     algorithm=alg, fmu_dir=native_dir))
            runs = {"libcosim": median(lambda i: run_in_subprocess(
                        "libcosim-fmu", fmu, where / f"lc{i}.npz")),
                    "fmpy": median(lambda i: run_in_subprocess(
                        "fmpy-fmu", fmu, where / f"fmpy{i}.npz"))}

            def cosim_run(i):
                one = api.run(fmu, plot=False)
                cols = {k[len("system."):]: one.result.data[1:, j]
                        for j, k in enumerate(one.result.names)}
                cols.update(time=one.result.time[1:], _completed=np.array(one.completed),
                            _error=np.array(one.error or ""),
                            _wall_time_s=np.array(one.wall_time_s))
                return cols
            runs["cosim"] = median(cosim_run)
            ref_force, ref_pos, _ = _score(sc, {f"system.{k}" if not k.startswith("_")
                                                and k != "time" else k: v
                                                for k, v in ref.items()})
            row = {"scenario": name, "algorithm": alg, "scheduling": SCHEDULING[alg],
                   "reference": {"max_force_error": ref_force, "max_position_error": ref_pos,
                                 "wall_time_s": float(ref["_wall_time_s"])}, "tools": {}}
            for tool, c in runs.items():
                t = c["time"]
                keep = t > 0   # FMPy's row 0 is the initial values (cosim's row 0 too)
                c = {k: (v[keep] if getattr(v, "ndim", 0) else v) for k, v in c.items()}
                diff, var, when = max_difference(_at(ref, c["time"]), c)
                force, pos, kept = _score(sc, {f"system.{k}" if not k.startswith("_")
                                               and k != "time" else k: v
                                               for k, v in c.items()})
                row["tools"][tool] = {
                    "completed": bool(c["_completed"]), "rows": int(len(c["time"])),
                    "max_difference": diff, "variable": var or None,
                    "max_force_error": force, "max_position_error": pos,
                    "expect_kept": kept, "wall_time_s": float(c["_wall_time_s"])}
            doc["runs"].append(row)
            print(f"{name} {alg}: done", file=sys.stderr)
    return doc


def _g(x: float, digits: int = 3) -> str:
    return "0" if x == 0 else f"{x:.{digits}g}"


def table(doc: dict) -> str:
    """The markdown table of differences (and the line under it)."""
    lines = ["| scenario | exported with | the container steps | run in | rows | max difference "
             "vs `cosim run --algorithm A` | max force error | max position error | "
             "[expect] | wall time |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in doc["runs"]:
        ref = r["reference"]
        lines.append(f"| {r['scenario']} | `--algorithm {r['algorithm']}` | {r['scheduling']} "
                     f"| `cosim run {r['scenario']} --native --algorithm {r['algorithm']}` "
                     f"(yardstick) | every 2 ms | - | {ref['max_force_error']:.4f} N | "
                     f"{ref['max_position_error'] * 1e3:.3f} mm | kept | "
                     f"{ref['wall_time_s']:.1f} s |")
        for tool, t in r["tools"].items():
            rows = "every 2 ms" if t["rows"] in (15000, 7500) else f"{t['rows']}"
            lines.append(f"| | | | {TOOLS[tool]} | {rows} | {_g(t['max_difference'])} | "
                         f"{t['max_force_error']:.4f} N | "
                         f"{t['max_position_error'] * 1e3:.3f} mm | "
                         f"{'kept' if t['expect_kept'] else 'BROKEN'} | "
                         f"{t['wall_time_s']:.1f} s |")
    v = doc["versions"]
    lines.append("")
    # filled to the pages' line length, as docs/readme_tables.py renders the block
    lines.append(textwrap.fill(f"fmu-manipulation-toolbox {v['fmu-manipulation-toolbox']}, FMPy {v['fmpy']}, "
                 f"libcosimpy {v['libcosimpy']}; container runtime binaries: "
                 f"{', '.join(doc['runtime_platforms'])}; in the FMU (those of the native FMUs "
                 f"it holds): {', '.join(doc['platforms'])}. Wall times: median of "
                 f"{doc['repeats']} runs. Data: "
                 f"docs/one-fmu/one_fmu.json (python benchmarks/one_fmu.py).", 91,
                               break_long_words=False, break_on_hyphens=False))
    return "\n".join(lines) + "\n"


_BLOCK = re.compile(r"(<!-- table: one-fmu[^>]*-->\n)(.*?)(<!-- /table -->)", re.S)


def rewrite(text: str, markdown: str) -> str:
    if len(_BLOCK.findall(text)) != 1:
        raise ValueError("the page needs one '<!-- table: one-fmu ... -->' ... "
                         "'<!-- /table -->' block")
    return _BLOCK.sub(lambda m: m.group(1) + markdown + m.group(3), text)


def block(text: str) -> str:
    m = _BLOCK.search(text)
    if m is None:
        raise ValueError("no '<!-- table: one-fmu ... -->' block")
    return m.group(2)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="folder for the exports and runs")
    ap.add_argument("--json", type=Path, default=DEFAULT_JSON)
    ap.add_argument("--table", action="store_true", help="print the table of --json")
    ap.add_argument("--write-doc", action="store_true", help=f"rewrite the block in {DOC}")
    args = ap.parse_args(argv)
    if args.table or args.write_doc:
        doc = json.loads(args.json.read_text())
        if args.write_doc:
            DOC.write_text(rewrite(DOC.read_text(), table(doc)))
        print(table(doc), end="")
        return 0
    out = args.out or Path(tempfile.mkdtemp(prefix="one_fmu_"))
    doc = measure(out)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(doc, indent=2) + "\n")
    print(table(doc), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
