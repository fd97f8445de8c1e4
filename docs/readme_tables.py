"""The tables and measured figures of README.md and of the pages under docs/, rendered from
committed data, so that none is typed by hand and none can drift from the script that
measured it.

    python docs/readme_tables.py all --write            # every table from the committed data
    python docs/readme_tables.py all --check            # exit 1 if a page differs from that
    python docs/readme_tables.py all --rerun --write    # run every script first (see --list)
    python docs/readme_tables.py NAME [--rerun] [--write]   # one table (or its source's)
    python docs/readme_tables.py check --results results/check --write   # from a folder
    python docs/readme_tables.py --list                 # tables, their data and commands

A table lives in one markdown file (README.md or docs/*.md) between two marker comments,
with the command that makes it named beside it:

    <!-- table: NAME (python docs/readme_tables.py NAME --write) -->
    | ... the generated markdown (a table, or a paragraph of figures) ... |
    <!-- /table -->

``rewrite(text, NAME, markdown)`` replaces what is between the markers of NAME and nothing
else; ``where(NAME)`` is the file that holds them. Each table is rendered from one SOURCE:
committed data under docs/ and the commands that make it again (``--rerun`` runs them;
their output goes to results/ and the files the pages need are copied under docs/). The
formatting functions live beside the scripts that measure (benchmarks/*.py ``table``,
``prose``), so a script's printed table and the page's are the same text. Every renderer
reads its data through ``load`` (the test changes a datum there and expects the check to
fail). The reference part of docs/api.md is rendered the same way, from the docstrings of
``cosim.__all__`` (``api_reference``).
"""
from __future__ import annotations

import argparse
import glob
import json
import re
import shutil
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, Tuple

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"


def files() -> list:
    """The markdown files that hold tables: README.md and every docs/*.md page."""
    return [README, *sorted((REPO / "docs").glob("*.md"))]


def _rel(path) -> str:
    try:
        return str(Path(path).relative_to(REPO))
    except ValueError:
        return str(path)
ORDER = ("rigid-30s", "rigid-15s", "deformable-15s", "nonuniform-24s")  # the paper's


def rewrite(text: str, name: str, markdown: str) -> str:
    """`text` with the block between ``<!-- table: name ... -->`` and the next
    ``<!-- /table -->`` replaced by `markdown` (ValueError if the markers are missing)."""
    pattern = _pattern(name)
    if len(pattern.findall(text)) != 1:
        raise ValueError(f"needs exactly one '<!-- table: {name} ... -->' ... "
                         f"'<!-- /table -->' block")
    return pattern.sub(lambda m: m.group(1) + markdown.rstrip("\n") + "\n" + m.group(3), text)


def block(text: str, name: str) -> str:
    """What `text` holds between the markers of `name` (ValueError if missing)."""
    m = _pattern(name).search(text)
    if m is None:
        raise ValueError(f"no '<!-- table: {name} ... -->' block")
    return m.group(2)


def texts() -> Dict[Path, str]:
    """Each markdown file of ``files()`` and its text."""
    return {f: f.read_text() for f in files()}


def where(name: str, docs: Dict[Path, str] = None) -> Path:
    """The one file of `docs` (default: ``texts()``) that holds the block of `name`;
    ValueError if none does or more than one."""
    docs = texts() if docs is None else docs
    found = [f for f, t in docs.items() if _pattern(name).search(t)]
    if len(found) != 1:
        held = ", ".join(_rel(f) for f in found) or "none of " + ", ".join(
            _rel(f) for f in docs)
        raise ValueError(f"table {name}: needs exactly one '<!-- table: {name} ... -->' ... "
                         f"'<!-- /table -->' block in README.md and docs/*.md; found in {held}")
    return found[0]


def _pattern(name):
    return re.compile(r"(<!-- table: " + re.escape(name) + r" [^\n]*-->\n)(.*?)(<!-- /table -->)",
                      re.S)


def load(rel: str):
    """The committed JSON document REPO/rel (every renderer reads through this)."""
    path = REPO / rel
    if not path.is_file():
        raise FileNotFoundError(f"no {rel}: make it with `python docs/readme_tables.py "
                                f"{_source_of_data(rel)} --rerun`")
    return json.loads(path.read_text())


def _bench(module: str):
    """A benchmark script as a module (its table and prose functions)."""
    for d in (str(REPO), str(REPO / "benchmarks")):
        if d not in sys.path:
            sys.path.insert(0, d)
    return __import__(module)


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


def _shipped_order(names):
    return sorted(names, key=lambda n: (ORDER.index(n) if n in ORDER else len(ORDER), n))


def check(results=None) -> str:
    """From docs/check/NAME.json (copied from `cosim check --out results/check`), or from
    the JSON files of an earlier `cosim check --out DIR` given as `results`."""
    from cosim.formats.scenario import shipped
    docs = []
    for name in _shipped_order(shipped()):
        if results:
            f = Path(results) / f"{name}.json"
            if not f.is_file():
                sys.exit(f"readme_tables: no {f}: run `cosim check --out {results}` first")
            docs.append(json.loads(f.read_text()))
        else:
            docs.append(load(f"docs/check/{name}.json"))
    return check_table(docs)


def run_output() -> str:
    """What `cosim run rigid-30s` prints, for the rigid-30s run of docs/check/ (the
    scenario's bounds from its shipped file)."""
    from cosim.results.report import headline, run_table
    from cosim.formats.scenario import resolve
    doc = load("docs/check/rigid-30s.json")
    return ("```\n" + headline(doc) + "\n" + run_table(resolve(doc["scenario"]), doc["metrics"])
            + "\n```\n")


# ---------------------------------------------------------------- docs/ci.md: raised gains
CI_RAISED = "docs/ci/rigid-soft-force-loop.json"
CI_SCENARIO = "examples/ci-scenarios/scenarios/rigid-soft-force-loop.toml"


def _ci_failed(doc, only=None) -> list:
    """The run's upper bounds that fail (with `only`: that metric's, failing or not), in
    cosim check's words, from its metrics and the scenario file's [expect], so every
    figure comes from the data."""
    from cosim.formats.scenario import load as load_scenario
    from cosim.results.metrics import UNITS, _fmt
    sc = load_scenario(REPO / CI_SCENARIO)
    out = []
    for b in sc.expect.bounds:
        v = doc["metrics"].get(b.metric)
        if b.max is None or v is None or (b.metric != only if only else v <= b.max):
            continue
        unit = UNITS.get(b.metric)
        out.append(f"{b.metric} = {_fmt(v, unit)} exceeds the bound {_fmt(b.max, unit)}")
    return out


def ci_raised_gains() -> str:
    """What pytest reports for the CI example with its force gains raised (kp_f = 3,
    ki_f = 40): the failed bounds in cosim check's words, then the run's table."""
    from cosim.formats.scenario import load as load_scenario
    from cosim.results.report import headline, run_table
    doc = load(CI_RAISED)
    name = doc["scenario"]
    head = headline(doc)
    state = head.split(": ", 1)[1].split(";")[0]
    table = run_table(load_scenario(REPO / CI_SCENARIO), doc["metrics"]).splitlines()
    lines = [f" scenario {name} ".center(80, "_"),
             f"FAIL {name}  [{state}; ...]",
             *[f"  - {f}" for f in _ci_failed(doc)],
             " Captured cosim call ".center(80, "-"),
             head.split(";")[0] + "; ...", *table[:2], "  ..."]
    return "```text\n" + "\n".join(lines) + "\n```\n"


def ci_raised_gains_junit() -> str:
    """The JUnit XML of `cosim check` for the same run: its failed bound as the failure."""
    doc = load(CI_RAISED)
    failed = _ci_failed(doc, only="max_force_error")[0]
    return f"""```xml
<testsuites name="cosim check" tests="2" failures="1" errors="0" time="1.450">
  <testsuite name="cosim check" skipped="0" tests="2" failures="1" errors="0" time="1.450"
             timestamp="2026-12-16T14:36:34" hostname="vm">
    <testcase classname="cosim.check" name="deformable-stiff-position-loop" time="0.960">
      <system-out>deformable-stiff-position-loop: completed 10 of 10 s in 0.50 s ...
    </testcase>
    <testcase classname="cosim.check" name="{doc['scenario']}" time="0.489">
      <failure message="{failed}" type="bound">
        {failed}</failure>
      <system-out>{doc['scenario']}: completed 10 of 10 s in 0.36 s ...
```
"""


# ---------------------------------------------------------------- the per-master table
def masters(results=None) -> str:
    """The per-master table: each shipped scenario in cosim's Gauss-Seidel and Jacobi masters and
    in libcosim (benchmarks/bench_masters.py)."""
    if results:
        docs = json.loads((Path(results) / "masters.json").read_text())
    else:
        docs = load("docs/masters/masters.json")
    docs = sorted(docs, key=lambda d: ORDER.index(d["scenario"]) if d["scenario"] in ORDER
                  else len(ORDER))
    return _bench("bench_masters").table(docs) + "\n"


# ---------------------------------------------------------------- the shipped studies
def _v(row, key, scale=1.0, fmt="{:.3g}"):
    v = (row.get("metrics") or {}).get(key)
    return "-" if v is None else fmt.format(v * scale)


def force_elasticity() -> str:
    rows = load("docs/studies/force-elasticity.json")["rows"]
    forces = sorted({r["parameters"]["controller.force_max"] for r in rows})
    moduli = sorted({r["parameters"]["environment.youngs_modulus"] for r in rows})
    at = {(r["parameters"]["controller.force_max"], r["parameters"]["environment.youngs_modulus"]): r
          for r in rows}
    out = []
    for title, keys, scale in (
            ("max / rms position error [mm]", ("max_position_error", "rms_position_error"), 1e3),
            ("max / rms force error [N]", ("max_force_error", "rms_force_error"), 1.0)):
        out.append(f"{title}, desired force (rows) x Young's modulus (columns):\n")
        out.append("| force_max | " + " | ".join(f"E = {e / 1e3:g} kPa" for e in moduli) + " |")
        out.append("|---|" + "---|" * len(moduli))
        for f in forces:
            cells = []
            for e in moduli:
                r = at[(f, e)]
                cells.append(" / ".join(_v(r, k, scale) for k in keys)
                             if r["status"] == "completed" else r["status"])
            out.append(f"| {f:g} N | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def force_elasticity_reading() -> str:
    """The figures behind the reading of Section 5: each error over the elasticity (rows)
    and over the desired force (columns), and the penetration."""
    rows = [r for r in load("docs/studies/force-elasticity.json")["rows"]
            if r["status"] == "completed"]
    at = {(r["parameters"]["controller.force_max"],
           r["parameters"]["environment.youngs_modulus"]): r["metrics"] for r in rows}
    forces = sorted({f for f, _ in at})
    moduli = sorted({e for _, e in at}, reverse=True)       # the stiffest first
    stiff, soft = moduli[0], moduli[-1]

    def kpa(e):
        return f"{e / 1e3:g} kPa"

    def span(values, fmt="{:.2g}"):
        lo, hi = fmt.format(min(values)), fmt.format(max(values))
        return lo if lo == hi else f"{lo}-{hi}"

    def col(key, e, scale=1.0):
        return [at[(f, e)][key] * scale for f in forces if (f, e) in at]

    def exceptions(pairs):
        return "everywhere" if not pairs else "except " + "; ".join(pairs)

    def along_rows(key):
        """Where the error does not grow from a body to the next more elastic one."""
        out = []
        for f in forces:
            v = [(e, at[(f, e)][key] * 1e3) for e in moduli if (f, e) in at]
            out += [f"{b:#.3g} mm at {kpa(eb)} after {a:#.3g} mm at {kpa(ea)} ({f:g} N)"
                    for (ea, a), (eb, b) in zip(v, v[1:]) if not b > a]
        return exceptions(out)

    def along_columns(key):
        out = []
        for e in moduli:
            v = [(f, at[(f, e)][key] * 1e3) for f in forces if (f, e) in at]
            out += [f"{a:#.3g} to {b:#.3g} mm from {fa:g} to {fb:g} N on {kpa(e)}"
                    for (fa, a), (fb, b) in zip(v, v[1:]) if not b > a]
        return exceptions(out)

    over = []
    for e in moduli:
        fs = [f for f in forces if (f, e) in at and at[(f, e)]["max_force_error"] > 0.04]
        if fs:
            over.append(f"on {kpa(e)} " + ("at every force" if len(fs) == len(forces) else
                                           "at " + ", ".join(f"{f:g}" for f in fs) + " N"))
    ends = [e for e in moduli if (forces[0], e) in at and (forces[-1], e) in at]
    ratio = {e: at[(forces[-1], e)]["max_position_error"] / at[(forces[0], e)]["max_position_error"]
             for e in ends}
    grow = ", ".join(f"{ratio[e]:.2g} ({kpa(e)})" for e in ends)
    rms_drop = max(1 - at[(forces[-1], e)]["rms_position_error"]
                   / max(col("rms_position_error", e)) for e in moduli if (forces[-1], e) in at)
    worst = max(forces, key=lambda f: at[(f, soft)]["max_position_error"])
    pen = {k: m["max_penetration"] for k, m in at.items()}
    lo, hi = min(pen, key=pen.get), max(pen, key=pen.get)
    return (
        f"Over the elasticity: from the stiffest body ({kpa(stiff)}) to the most elastic "
        f"({kpa(soft)}) the max position error goes from "
        f"{span(col('max_position_error', stiff, 1e3))} mm to "
        f"{span(col('max_position_error', soft, 1e3))} mm and the rms from "
        f"{span(col('rms_position_error', stiff, 1e3))} mm to "
        f"{span(col('rms_position_error', soft, 1e3))} mm, over the desired forces. From each "
        f"body to the next more elastic one the rms grows {along_rows('rms_position_error')}, "
        f"and the max grows {along_rows('max_position_error')}. The max force error goes from "
        f"{span(col('max_force_error', stiff), '{:.3f}')} N to "
        f"{span(col('max_force_error', soft), '{:.3f}')} N; it is past the paper's 0.04 N "
        f"{'; '.join(over) or 'nowhere'}.\n\n"
        f"Over the desired force: from {forces[0]:g} to {forces[-1]:g} N the max position error "
        f"changes by a factor of {grow}; from each force to the next it grows "
        f"{along_columns('max_position_error')}. The rms position error at {forces[-1]:g} N is "
        f"up to {rms_drop:.0%} below its largest over the forces. On the most elastic body "
        f"{worst:g} N gives the largest errors "
        f"({at[(worst, soft)]['max_position_error'] * 1e3:.3g} mm max, "
        f"{at[(worst, soft)]['rms_position_error'] * 1e3:.2g} mm rms).\n\n"
        f"The max penetration goes from {pen[lo] * 1e3:.2g} mm ({lo[0]:g} N on {kpa(lo[1])}) to "
        f"{pen[hi] * 1e3:.2g} mm ({hi[0]:g} N on {kpa(hi[1])}).\n")


def scheme_stiffness_speed() -> str:
    rows = load("docs/studies/scheme-stiffness-speed.json")["rows"]
    ks = sorted({r["parameters"]["environment.k_contact"] for r in rows})
    out = ["max position error [mm] / max force error [N] (or how the run ended), per scheme "
           "and trajectory duration (rows) and contact stiffness (columns):\n",
           "| scheme, trajectory | " + " | ".join(f"k = {k:.0e} N/m" for k in ks) + " |",
           "|---|" + "---|" * len(ks)]
    keyed = {}
    for r in rows:
        p = r["parameters"]
        keyed.setdefault((p["controller.scheme"], p["controller.duration"]), {})[
            p["environment.k_contact"]] = r
    for (scheme, dur), by_k in keyed.items():
        cells = []
        for k in ks:
            r = by_k[k]
            m = r.get("metrics") or {}
            if r["status"] == "completed":
                cell = f"{_v(r, 'max_position_error', 1e3)} / {_v(r, 'max_force_error')}"
                if m.get("contact_lost_at") is not None:
                    cell += f", contact lost at {m['contact_lost_at']:.3g} s"
            elif r["status"] == "failed":
                cell = (f"diverged at {m['t_end']:.3g} s" if "diverged" in (r["error"] or "")
                        else f"failed at {m.get('t_end', 0):.3g} s")
            else:
                cell = r["status"]
            cells.append(cell)
        out.append(f"| {scheme}, {dur:g} s | " + " | ".join(cells) + " |")
    out += ["", "The kinematic stability margins of Eqs. 22-23 (the controller's worst case over "
            "unit joint errors, >= 0: satisfied), lowest over each run, range over the "
            "scheme's points:\n", "| scheme | min cond22b | min cond23 |", "|---|---|---|"]
    for scheme in dict.fromkeys(s for s, _ in keyed):
        mine = [r for r in rows if r["parameters"]["controller.scheme"] == scheme]
        cells = []
        for k in ("min:controller.cond22b", "min:controller.cond23"):
            v = [r["metrics"][k] for r in mine if r["metrics"].get(k) is not None]
            cells.append(f"{min(v):.3g} .. {max(v):.3g}")
        out.append(f"| {scheme} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def scheme_stiffness_speed_reading() -> str:
    """Whether the original scheme's runs complete and keep contact, its errors against the
    modified scheme's, and the Eq. 22-23 margins of each."""
    rows = load("docs/studies/scheme-stiffness-speed.json")["rows"]
    by = {}
    for r in rows:
        by.setdefault(r["parameters"]["controller.scheme"], []).append(r)
    mod, orig = by.get("modified", []), by.get("original", [])

    def span(rs, key, scale=1.0, fmt="{:.3g}"):
        v = [r["metrics"][key] * scale for r in rs if r["metrics"].get(key) is not None]
        if not v:
            return "-"
        lo, hi = fmt.format(min(v)), fmt.format(max(v))
        return lo if lo == hi else f"{lo} to {hi}"

    kept = [r for r in orig if r["status"] == "completed"
            and r["metrics"].get("contact_lost_at") is None]
    head = (f"Not here: all {len(orig)} runs of the original scheme complete with contact kept"
            if len(kept) == len(orig) else
            f"{len(orig) - len(kept)} of the {len(orig)} runs of the original scheme fail or "
            f"lose contact")
    def margins(rs):
        return (f"{span(rs, 'min:controller.cond22b', 1, '{:.2g}')} and "
                f"{span(rs, 'min:controller.cond23', 1, '{:.2g}')}")

    return (f"Where does the original fail? {head}; their errors against the modified "
            f"scheme's points: max position error {span(orig, 'max_position_error', 1e3)} mm "
            f"against {span(mod, 'max_position_error', 1e3)} mm, max force error "
            f"{span(orig, 'max_force_error', 1, '{:.2g}')} N against "
            f"{span(mod, 'max_force_error', 1, '{:.2g}')} N. The worst-case margins of Eqs. 22 "
            f"and 23, lowest over each run, over the scheme's points: {margins(orig)} for the "
            f"original scheme, {margins(mod)} for the modified one.\n")


def coupling_stiffness() -> str:
    doc = load("docs/studies/coupling-stiffness.json")
    out = ["| `environment.k_contact` | status | max penetration (F_max / k) | "
           "max_force_difference | max_position_difference | max_deflection_difference | "
           "reference |", "|---|---|---|---|---|---|---|"]
    for r in sorted(doc["rows"], key=lambda r: r["parameters"]["environment.k_contact"]):
        k = r["parameters"]["environment.k_contact"]
        m = r.get("metrics") or {}
        if r["status"] == "error":
            out.append(f"| {k:.0e} N/m | error | {r['error']} | | | | |")
            continue
        pen, fmax = m.get("max_penetration"), m.get("max_force_actual")
        out.append(f"| {k:.0e} N/m | {r['status']} | {pen * 1e6:.4g} um ({fmax / k * 1e6:.4g} um)"
                   f" | {_v(r, 'max_force_difference', 1e3)} mN | "
                   f"{_v(r, 'max_position_difference', 1e3, '{:.2g}')} mm | "
                   f"{_v(r, 'max_deflection_difference', 1e3)} mrad | "
                   f"{_v(r, 'reference_wall_time_s', 1, '{:.0f}')} s |")
    out.append(f"\nThe five points' own times summed: {doc['points_wall_s']:.0f} s; the longest "
               f"point: {max(r['wall_time_s'] for r in doc['rows']):.0f} s.")
    return "\n".join(out) + "\n"


def coupling_stiffness_reading() -> str:
    """The study's run: its wall time against its points' and the range of the differences
    against the bounds."""
    import math

    from cosim.reference.fidelity import POSITION_BOUND  # the rows carry only the force's bound
    doc = load("docs/studies/coupling-stiffness.json")
    rows = [r for r in doc["rows"] if r["status"] != "error"]
    m = [r["metrics"] for r in rows]
    longest = max(rows, key=lambda r: r["wall_time_s"])
    f = [x["max_force_difference"] for x in m]
    p = [x["max_position_difference"] for x in m]
    worst = min(min(x["force_bound"] / x["max_force_difference"] for x in m),
                min(POSITION_BOUND / x["max_position_difference"] for x in m))
    return (f"The run shown: {doc['elapsed_s']:.0f} s of wall time on {doc['workers']} workers "
            f"for the {doc['points_wall_s']:.0f} s of its points; the longest point "
            f"(k = {longest['parameters']['environment.k_contact']:.0e}".replace("e+0", "e")
            + f" N/m, "
            f"{longest['wall_time_s']:.0f} s) ran beside the others, and the study took its "
            f"time plus {doc['elapsed_s'] - longest['wall_time_s']:.0f} s. The differences: "
            f"{min(f) * 1e3:.2g} to {max(f) * 1e3:.3g} mN, {min(p) * 1e6:.2g} to "
            f"{max(p) * 1e6:.2g} um, each under 1/{math.floor(worst)} of its bound.\n")


# ---------------------------------------------------------------- benchmarks
def _coupling(fn_name):
    def render():
        return getattr(_bench("bench_coupling"), fn_name)(load("docs/coupling/bench_coupling.json"))
    render.__doc__ = f"bench_coupling.{fn_name} of docs/coupling/bench_coupling.json"
    return render


def _sweep(fn_name, rel):
    def render():
        return getattr(_bench("bench_sweep"), fn_name)(load(rel))
    render.__doc__ = f"bench_sweep.{fn_name} of {rel}"
    return render


def _speed(fn_name):
    def render():
        return getattr(_bench("bench_master"), fn_name)(load("docs/bench/bench_plant.json"),
                                                        load("docs/bench/bench_controller.json"),
                                                        load("docs/bench/bench_master.json"))
    render.__doc__ = f"bench_master.{fn_name} of docs/bench/bench_*.json"
    return render


# bench_native.py writes one flat object of named figures; the tables
# of it are formatted here. Part 2's scenarios: the first unprefixed, the others "NAME_".
SETS = (("pythonfmu", "PythonFMU"), ("native", "native"))


def _native_scenarios(d):
    names = [d["scenario"]] + sorted({k.split("_native_real_time_factor")[0] for k in d
                                      if k.endswith("_native_real_time_factor")
                                      and not k.startswith(("libcosim", "alone"))})
    return [(n, "" if i == 0 else f"{n}_") for i, n in enumerate(names)]


def _instances(d, prefix, key):
    head, tail = f"{prefix}{key}_", "_us_per_step"
    return {k[len(head):-len(tail)]: v for k, v in d.items()
            if k.startswith(head) and k.endswith(tail)
            and k[len(head):-len(tail)] not in ("fmus", "wall")}


def native() -> str:
    d = load("docs/bench/bench_native.json")
    la, lb = d.get("load_average_before"), d.get("load_average_after")
    out = [f"Machine: {d['cores']} cores, load average before "
           f"{' '.join(f'{x:.2f}' for x in la)}"
           + (f", after {' '.join(f'{x:.2f}' for x in lb)}" if lb else "")
           + f"; medians over {d['repeats']} run{'s' * (d['repeats'] != 1)} (each FMU alone: "
           f"over blocks of steps).", ""]
    alone = [k[len("alone_"):-len("_pythonfmu_us_per_step")] for k in d
             if k.startswith("alone_") and k.endswith("_pythonfmu_us_per_step")]
    if alone:
        out += ["| one FMU alone, set inputs + doStep + get outputs per 2 ms step | PythonFMU "
                "| native | ratio |", "|---|---|---|---|"]
        for n in alone:
            a, b = d[f"alone_{n}_pythonfmu_us_per_step"], d[f"alone_{n}_native_us_per_step"]
            out.append(f"| `{n}` | {a:.1f} us | {b:.2f} us | {a / b:.1f}x |")
        out.append("")
    out += ["| scenario in cosim's master (`cosim bench`) | FMUs | real-time factor | median "
            "macro step | time per step in each FMU's calls | master's own time per FMU | "
            "largest relative difference of the records |", "|---|---|---|---|---|---|---|"]
    for name, prefix in _native_scenarios(d):
        for key, label in SETS:
            per = ", ".join(f"{n} {v:.1f} us" for n, v in _instances(d, prefix, key).items())
            diff = (f"{d[f'{prefix}records_largest_relative_difference']:.3g}"
                    if key == "native" else "")
            step = d.get(f"{prefix}{key}_step_us")
            out.append(f"| `{name}` | {label} | {d[f'{prefix}{key}_real_time_factor']:.1f}x | "
                       f"{'-' if step is None else f'{step:.1f} us'} | {per} | "
                       f"{d[f'{prefix}{key}_master_us_per_fmu']:.2f} us | {diff} |")
    if "libcosim_skipped" in d:
        out += ["", f"libcosim: skipped ({d['libcosim_skipped']})."]
    elif "libcosim_scenario" in d:
        out += ["", f"| `{d['libcosim_scenario']}` in libcosim | wall time | real-time factor | "
                "status |", "|---|---|---|---|"]
        for key, label in SETS:
            out.append(f"| {label} | {d[f'libcosim_{key}_wall_s']:.3f} s | "
                       f"{d[f'libcosim_{key}_real_time_factor']:.1f}x | "
                       f"{d[f'libcosim_{key}_status']} |")
        out.append(f"\nThe largest relative difference of the two sets' libcosim records: "
                   f"{d['libcosim_records_largest_relative_difference']:.3g}.")
    return "\n".join(out) + "\n"


def native_reading() -> str:
    """The native set's target against the measured real-time factor, and where a step goes."""
    d = load("docs/bench/bench_native.json")
    per = _instances(d, "", "native")
    n = len(per)
    rtf, target = d["native_real_time_factor"], d["target_real_time_factor"]
    slowest = max(per, key=per.get)
    master = d["native_master_us_per_fmu"]
    return (f"The target for `{d['scenario']}` with the native set is {target:g}x real "
            f"time; this gives {rtf:.0f}x: the {n} FMUs take {d['native_fmus_us_per_step']:.0f} "
            f"us per 2 ms step ({slowest} {per[slowest]:.1f} us) and the master "
            f"{master * n:.1f} us ({master:.1f} us per FMU), against "
            f"{d['pythonfmu_real_time_factor']:.0f}x with the PythonFMU set. The "
            f"{target:g}x is {'reached' if rtf >= target else 'not reached'}.\n")


def _startup() -> str:
    """benchmarks/bench_startup.py's ``table`` of docs/bench/startup.json; until both
    exist, a line that says how to make them."""
    if not SOURCES["startup"].present() or not (REPO / "benchmarks/bench_startup.py").is_file():
        return ("Not measured yet: `python benchmarks/bench_startup.py` writes "
                "docs/bench/startup.json, then `python docs/readme_tables.py startup "
                "--write` renders it here.\n")
    return _bench("bench_startup").table(load("docs/bench/startup.json"))


def _startup_summary() -> str:
    """The README's sentence of docs/bench/startup.json: `cosim --help` now and before."""
    if not SOURCES["startup"].present():
        return ("`cosim --help` start-up: not measured yet "
                "([docs/benchmarks.md](docs/benchmarks.md)).\n")
    rows = {r["command"]: r for r in load("docs/bench/startup.json")["rows"]}
    r = rows["cosim --help"]
    return (f"The command starts fast: `cosim --help` takes {r['head_s']:.2f} s, "
            f"{r['ratio']:.0f} times faster than before the library's redesign "
            f"({r['base_s']:.2f} s).\n")


def suite_time() -> str:
    """The README's sentence of docs/bench/suite_time.json: how long the test command took."""
    d = load("docs/bench/suite_time.json")
    m, c = d["meta"], d["counts"]
    load_ = ("" if d.get("load_unknown") else
             f", load average {m['load_before'][0]:.1f} to {m['load_after'][0]:.1f}")
    others = "".join(f", {n} {k}" for k, n in c.items() if k != "passed" and n)
    return (f"It took {d['wall_s'] / 60:.1f} minutes, set-up included, in `.ci/run` on "
            f"{m['date'][:10]} ({m['cores']} cores{load_}; `{d['commit']}`): "
            f"{c.get('passed', 0)} passed{others}.\n")


def third_party_hosts() -> str:
    """The tools that ran the native FMUs, by FMI version: what was run, how many runs ended
    at the stop time with no error in their logs, the slowest."""
    d = load("docs/bench/third_party_hosts.json")
    runs = d["runs"]
    lines = ["| tool | FMI | what was run | clean runs to the stop time | slowest |",
             "|---|---|---|---|---|"]
    groups = {}
    for r in runs:
        groups.setdefault((r["tool"], r.get("fmi", 2)), []).append(r)
    not_run = {(r["tool"], r["fmi"]): r["why"] for r in d.get("not_run") or ()}
    for key in sorted(set(groups) | set(not_run)):
        tool, fmi = key
        if key in not_run:
            lines.append(f"| `{tool}` | {fmi}.0 | not run: {not_run[key]} | | |")
            continue
        rs = groups[key]
        steps = sorted({r["step"] for r in rs if r["step"] is not None})
        what = (f"{len({r['fmu'] for r in rs})} native FMUs, its default step"
                + (" and " + ", ".join(f"{x * 1e3:g}" for x in steps) + " ms" if steps else ""))
        ok = sum(r["status"] == "ok" for r in rs)
        lines.append(f"| `{tool}` | {fmi}.0 | {what} | {ok} of {len(rs)} | "
                     f"{max(r['seconds'] for r in rs):.2f} s |")
    skipped = "".join(f" {k}: skipped ({v})." for k, v in (d.get("skipped") or {}).items())
    return ("\n".join(lines) + "\n\n"
            f"(`docs/bench/third_party_hosts.json`, written by "
            f"`benchmarks/third_party_hosts.py`).{skipped}\n")


def _sweep_run(label, rel):
    """An earlier bench_sweep.json kept as a record: its load and its table."""
    def render():
        d = load(rel)
        lb, la = d["load_before"], d["load_after"]
        return (f"{label} ({d['repeats']} repeats; load average before "
                f"{' '.join(f'{x:.2f}' for x in lb)}, after {' '.join(f'{x:.2f}' for x in la)}; "
                f"`{rel}`):\n\n" + _bench("bench_sweep").table(d))
    return render


def shared_runs_reading() -> str:
    """What the two runs on the shared machine show, from their JSON."""
    docs = [load(f"docs/studies/bench/bench_sweep-run{n}.json") for n in (1, 2)]
    n = docs[0]["workers"]

    def span(values, fmt):
        return f"{fmt.format(min(values))} to {fmt.format(max(values))}"

    sweep = [d[c]["ratio"] for d in docs for c in ("local", "external")]
    plain = [d["ceiling"]["ratio"] for d in docs]
    runs = {k: [r["elapsed_s"] for d in docs for r in d["runs"][k]]
            for k in ("baseline", "local", "external", "ceiling")}
    best = {k: min(v) for k, v in runs.items()}
    trip = [d[c]["roundtrip_s"] for d in docs for c in ("local", "external")]
    trip_rel = [d[c]["roundtrip_s"] / d["run_s"] for d in docs for c in ("local", "external")]
    idle_rel = [d[c]["idle_per_point_s"] / d["run_s"] for d in docs for c in ("local", "external")]
    shown = "is shown" if min(sweep) >= 0.8 * n else "is not shown"
    return (
        f"The throughput target (at least 0.8 N = {0.8 * n:.1f} times one process on {n} cores) "
        f"{shown} on this machine: the medians give the sweep {span(sweep, '{:.2f}')} times the "
        f"throughput of one process, and in the same runs {n} plain processes without Dask gave "
        f"{span(plain, '{:.2f}')} times, their points taking "
        f"{span([d['ceiling']['point_run_s'] for d in docs], '{:.1f}')} s against "
        f"{span([d['run_s'] for d in docs], '{:.1f}')} s in one process: the machine had about "
        f"one core to spare. The load moved between the phases of each repeat (one process's "
        f"{docs[0]['points']} runs took {span(runs['baseline'], '{:.1f}')} s over the "
        f"{len(runs['baseline'])} repeats, the plain processes' {span(runs['ceiling'], '{:.1f}')}"
        f" s), so these ratios measure the machine more than the engine; the best repeats "
        f"(external cluster {best['external']:.2f} s, one process {best['baseline']:.2f} s: "
        f"{best['baseline'] / best['external']:.2f} times; local cluster {best['local']:.2f} s: "
        f"{best['baseline'] / best['local']:.2f} times) are no better evidence. An unloaded "
        f"multi-core machine is needed to measure the ratio. The scheduling and shipping cost "
        f"per point is (b) {span([t * 1e3 for t in trip], '{:.0f}')} ms, "
        f"{span([t * 100 for t in trip_rel], '{:.1f}')} % of a run (target: under 5 %), for the "
        f"local and the external cluster alike; (a) is larger "
        f"({span([t * 100 for t in idle_rel], '{:.2g}')} % of a run) because it also counts the "
        f"tail of the study and the spread of the points' times under this load.\n")


# ---------------------------------------------------------------- the API reference
def _signature(name: str, obj, method: bool = False) -> str:
    """``name(params)`` without annotations (a method's without ``self``), wrapped at the
    pages' width."""
    import inspect
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return name
    params = list(sig.parameters.values())[1 if method else 0:]
    parts, star = [], False
    for p in params:
        if p.kind is p.KEYWORD_ONLY and not star:
            parts.append("*")
            star = True
        elif p.kind is p.VAR_POSITIONAL:
            star = True
        text = p.name if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD) else (
            ("*" if p.kind is p.VAR_POSITIONAL else "**") + p.name)
        if p.default is not p.empty:
            text += "=" + repr(p.default)
        parts.append(text)
    line = textwrap.fill(", ".join(parts), 91 - len(name) - 1,
                         break_long_words=False, break_on_hyphens=False)
    return name + "(" + line.replace("\n", "\n" + " " * (len(name) + 1)) + ")"


def _doc(obj) -> str:
    """The docstring, without the one a dataclass makes up from its fields."""
    import inspect
    doc = inspect.cleandoc(obj.__doc__ or "").strip()
    return "" if doc.startswith(f"{getattr(obj, '__name__', '')}(") else doc


def _item(head: str, doc: str) -> str:
    """One member as a markdown list item, filled to the pages' width."""
    return textwrap.fill(f"- `{head}`" + (f": {' '.join(doc.split())}" if doc else ""), 91,
                         subsequent_indent="  ", break_long_words=False,
                         break_on_hyphens=False)


def _members(cls) -> list:
    """(heading, doc) of a class's public properties and methods, in source order."""
    out = []
    fields = getattr(cls, "__dataclass_fields__", {})
    for f in fields.values():
        if not f.name.startswith("_"):
            out.append((f".{f.name}", ""))
    for k, v in vars(cls).items():
        if k.startswith("_") or k in fields:
            continue
        if isinstance(v, property):
            out.append((f".{k}", _doc(v.fget)))
        elif callable(v):
            out.append((_signature(f".{k}", v, method=True), _doc(v)))
    return out


def api_reference() -> str:
    """Every name of ``cosim.__all__``, in its order: the signature and the docstring of
    each function and class (a class's public fields, properties and methods under it),
    the value of each constant."""
    import inspect

    import cosim
    out = []
    for name in cosim.__all__:
        obj = getattr(cosim, name)
        if inspect.isclass(obj) and issubclass(obj, BaseException):
            bases = ", ".join(b.__name__ for b in obj.__bases__)
            out += [f"#### `cosim.{name}({bases})`", "", _doc(obj), ""]
        elif inspect.isclass(obj):
            out += [f"#### `cosim.{name}`", "", "```python",
                    _signature(f"cosim.{name}", obj), "```", "", _doc(obj), ""]
            members = _members(obj)
            if members:
                out += ["\n".join(_item(head, doc) for head, doc in members), ""]
        elif callable(obj):
            out += [f"#### `cosim.{name}()`", "", "```python",
                    _signature(f"cosim.{name}", obj), "```", "", _doc(obj), ""]
        else:
            value = (", ".join(e.__name__ for e in obj) if isinstance(obj, tuple)
                     and all(inspect.isclass(e) for e in obj) else repr(obj))
            out += [f"#### `cosim.{name}`", "", f"`{value}`", ""]
    return "\n".join(out)


# ---------------------------------------------------------------- docs/controllers.md
def controller_contract() -> str:
    """The plant's geometry at the work point and its sensors' resolution, from the
    committed geometry (fmus/common/default_geometry.json, read through ``load``) and the
    plant's parameter defaults, through cosim.kinematics."""
    import math

    from cosim import kinematics as kin
    from fmus.common.geometry import BeamData, Geometry, Task
    from fmus.plant.params import PlantParams
    data = load("fmus/common/default_geometry.json")
    g, task, beam = Geometry(**data["geometry"]), Task(**data["task"]), BeamData()
    theta = kin.inverse(*task.T0, task.zeta0, geom=g)
    pts = kin.points(theta, geom=g)
    pp = PlantParams()
    counts = pp.encoder_ppr * pp.counts_per_pulse

    def mm(v):
        return f"{v * 1e3:.2f} mm"

    def xy(p):
        return f"({p[0] * 1e3:.2f}, {p[1] * 1e3:.2f}) mm"

    rows = [
        ("L0, distance A'-A of the base joints", mm(g.L0)),
        ("A, A' (right, left base joints)", f"{xy(pts['A'])}, {xy(pts['Ap'])}"),
        ("L1 (A-B, A'-B'), L4 (B-N, B'-M)", f"{mm(g.L1)}, {mm(g.L4)}"),
        ("L9, coupler M-N", mm(g.L9)),
        ("psi, clamp angle of the beam to M -> N", f"{g.psi:.4f} rad ({math.degrees(g.psi):.2f} deg)"),
        ("L10, the beam", f"{mm(g.L10)}; E I = {beam.EI:.4f} N.m2, 3 E I / L^3 = "
                          f"{beam.tip_stiffness:.2f} N/m"),
        ("work point: P, zeta", f"{xy(pts['P'])}, {task.zeta0:.4f} rad "
                                f"({math.degrees(task.zeta0):.0f} deg)"),
        ("work point: tip T (on the surface)", xy(pts["T"])),
        ("work point: theta1..theta4", ", ".join(f"{t:.4f}" for t in theta) + " rad"),
        ("surface (every shipped environment)", f"y = {mm(task.surface_y)}, normal +y"),
        ("encoders", f"{pp.encoder_ppr} pulses/rev x {pp.counts_per_pulse} = {counts} counts/rev: "
                     f"one count {2e3 * math.pi / counts:.3f} mrad, rounded to the nearest"),
        ("F/T sensor noise (standard deviations)", f"noise_force = {pp.noise_force:g} N, "
                                                  f"noise_moment = {pp.noise_moment:g} N.m "
                                                  f"(off), seed noise_seed = {pp.noise_seed}"),
    ]
    out = ["| quantity | shipped value |", "|---|---|"]
    out += [f"| {a} | {b} |" for a, b in rows]
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------- sources and tables
@dataclass(frozen=True)
class Source:
    """Committed data and the commands that make it again (run from the checkout)."""
    data: Tuple[str, ...]                    # committed files, relative to REPO
    commands: Tuple[Tuple[str, ...], ...]    # argv, "python" = this interpreter
    copy: Tuple[Tuple[str, str], ...] = ()   # (glob under REPO, folder under REPO), afterwards
    minutes: float = 0.0                     # on a free 2-core machine, roughly
    ok: Tuple[int, ...] = (0,)               # exit statuses that count as a run done
    note: str = ""
    optional: bool = False                   # rendered as "not measured yet" without data

    def present(self) -> bool:
        return all(glob.glob(str(REPO / d)) for d in self.data)


SOURCES: Dict[str, Source] = {
    "check": Source(
        ("docs/check/*.json",),
        (("python", "-m", "cosim.cli", "check", "--quiet", "--out", "results/check"),),
        (("results/check/*.json", "docs/check"),), minutes=1.5, ok=(0, 1)),
    "figures": Source(
        ("docs/figures/rigid-30s.png",),
        (("python", "-m", "cosim.cli", "run", "rigid-30s", "--quiet", "--out", "results/figures"),),
        (("results/figures/rigid-30s.png", "docs/figures"),), minutes=0.2, ok=(0, 1),
        note="the figure of `cosim run rigid-30s` on the README's front page"),
    "coupling": Source(
        ("docs/coupling/bench_coupling.json", "docs/studies/coupling-stiffness.json",
         "docs/figures/rigid-30s.compare.png", "docs/figures/deformable-15s.compare.png"),
        (("python", "benchmarks/bench_coupling.py", "--out", "results/coupling"),),
        (("results/coupling/bench_coupling.json", "docs/coupling"),
         ("results/coupling/coupling-stiffness.*", "docs/studies"),
         ("results/coupling/rigid-30s.compare.png", "docs/figures"),
         ("results/coupling/deformable-15s.compare.png", "docs/figures")), minutes=25,
        note="its sweep part is the study coupling-stiffness, on 2 worker processes"),
    "ci-raised-gains": Source(
        (CI_RAISED,),
        (("python", "-m", "cosim.cli", "run", CI_SCENARIO, "--set", "controller.kp_f=3.0",
          "--set", "controller.ki_f=40.0", "--quiet", "--no-plot", "--out", "results/ci"),),
        (("results/ci/rigid-soft-force-loop.json", "docs/ci"),), minutes=0.2, ok=(0, 1),
        note="docs/ci.md's example with its force gains raised: the bound it fails"),
    "masters": Source(
        ("docs/masters/masters.json",),
        (("python", "benchmarks/bench_masters.py", "--out", "docs/masters"),), minutes=20),
    "force-elasticity": Source(
        ("docs/studies/force-elasticity.json",),
        (("python", "-m", "cosim.cli", "sweep", "force-elasticity", "--fresh", "--out",
          "docs/studies"),), minutes=2, ok=(0, 1)),
    "scheme-stiffness-speed": Source(
        ("docs/studies/scheme-stiffness-speed.json",),
        (("python", "-m", "cosim.cli", "sweep", "scheme-stiffness-speed", "--fresh", "--out",
          "docs/studies"),), minutes=2, ok=(0, 1)),
    "ssp-tools": Source(
        ("docs/ssp/ssp_tools.json",),
        (("python", "benchmarks/ssp_tools.py", "--out", "results/ssp-tools"),),
        (("results/ssp-tools/ssp_tools.json", "docs/ssp"),), minutes=6,
        note="rigid-30s in each tool, then every shipped scenario's plain run in each"),
    "sweep-bench": Source(
        ("docs/studies/bench/bench_sweep.json",),
        (("python", "benchmarks/bench_sweep.py", "--repeats", "5", "--out",
          "docs/studies/bench"),), minutes=6, note="on an otherwise idle machine"),
    "sweep-bench-shared": Source(
        ("docs/studies/bench/bench_sweep-run1.json", "docs/studies/bench/bench_sweep-run2.json"),
        (), note="two earlier runs on the shared machine, kept as a record: not rerun"),
    "native-bench": Source(
        ("docs/bench/bench_native.json",),
        (("python", "benchmarks/bench_native.py", "--out", "docs/bench"),), minutes=4,
        note="on an otherwise idle machine"),
    "speed-bench": Source(
        ("docs/bench/bench_plant.json", "docs/bench/bench_controller.json",
         "docs/bench/bench_master.json"),
        (("python", "benchmarks/bench_plant.py", "--out", "docs/bench"),
         ("python", "benchmarks/bench_controller.py", "--out", "docs/bench"),
         ("python", "benchmarks/bench_master.py", "--repeat", "3", "--out", "docs/bench")),
        minutes=3,
        note="on an otherwise idle machine"),
    "environment-bench": Source(
        ("docs/bench/bench_environment.json",),
        (("python", "benchmarks/bench_environment.py", "--out", "docs/bench"),), minutes=0.5,
        note="the environments' step with the C and the numpy contact law"),
    "serve-bench": Source(
        ("docs/bench/bench_serve.json",),
        (("python", "benchmarks/bench_serve.py", "--rounds", "5", "--out", "docs/bench"),),
        minutes=3, note="a free run watched from cosim serve against unwatched; "
                        "cosim run --stop 3 --real-time"),
    "master-kernel-bench": Source(
        ("docs/bench/bench_master_kernel.json",),
        (("python", "benchmarks/bench_master_kernel.py", "--rounds", "7", "--out",
          "docs/bench"),), minutes=7,
        note="the master's C kernel against the bare C loop, in alternating rounds"),
    "sweep-scale": Source(
        ("docs/studies/bench/bench_sweep-scale.json",),
        (("python", "benchmarks/bench_sweep.py", "--scale", "10000", "--out",
          "docs/studies/bench"),), minutes=30,
        note="one study of 10,000 short points on a local cluster"),
    "one-fmu": Source(
        ("docs/one-fmu/one_fmu.json",),
        (("python", "benchmarks/one_fmu.py"),), minutes=3,
        note="the whole system as one FMU in libcosim, FMPy and cosim"),
    "plant-step-bench": Source(
        ("docs/bench/bench_plant_step.json",),
        (("python", "benchmarks/bench_plant_step.py", "--out", "docs/bench"),), minutes=6,
        note="the plant's C step against its baseline source, alone and in the native "
             "closed loop, alternating rounds"),
    "pythonfmu-step-bench": Source(
        ("docs/bench/bench_pythonfmu_step.json",),
        (("python", "benchmarks/bench_pythonfmu_step.py", "--out", "docs/bench"),),
        minutes=1, note="instructions per closed-loop step of the PythonFMU slaves "
                        "(callgrind), inside and outside the C steps: the baseline "
                        "commit's, generic and fast, and the driver alone"),
    "plant-substeps": Source(
        ("docs/bench/plant_substeps.json",),
        (("python", "benchmarks/plant_substeps.py", "--out", "docs/bench"),), minutes=1,
        note="rigid-30s at 1, 2, 4 and 256 plant substeps, exact encoders, native builds"),
    "step-sizes": Source(
        ("docs/bench/step_sizes.json",),
        (("python", "benchmarks/step_sizes.py", "--out", "docs/bench/step_sizes.json"),),
        minutes=1, note="every shipped scenario at 2, 4 and 10 ms, native builds"),
    "third-party-hosts": Source(
        ("docs/bench/third_party_hosts.json",),
        (("python", "benchmarks/third_party_hosts.py", "--out",
          "docs/bench/third_party_hosts.json"),), minutes=1,
        note="fmuCheck and fmusim (FMI 2.0 and 3.0 builds), built from source "
             "outside the repository"),
    "platforms": Source(
        ("docs/bench/platforms.json",),
        (("python", "benchmarks/platforms.py", "--out", "docs/bench/platforms.json"),),
        minutes=2, note="the native FMUs under Wine, QEMU and a 32-bit build; needs wine, "
        "qemu-user-static and libc6-arm64-cross"),
    "suite-time": Source(
        ("docs/bench/suite_time.json",),
        (("python", "benchmarks/suite_time.py", "--out", "docs/bench"),), minutes=25,
        note="the README's test command, .ci/run on a fresh clone of HEAD, timed"),
    "startup": Source(
        ("docs/bench/startup.json",),
        (("python", "benchmarks/bench_startup.py"),), minutes=1,
        note="`cosim --help` start-up time; optional until its script and data exist",
        optional=True),
    "math-bench": Source(
        ("docs/bench/bench_math.json",),
        (("python", "benchmarks/bench_math.py", "--out", "docs/bench"),), minutes=3,
        note="the own math functions (fpm_math.h) against glibc's: accuracy, cost"),
    "controller-contract": Source(
        ("fmus/common/default_geometry.json",), (),
        note="the shipped geometry, written by `cosim design`, and the plant's defaults: "
             "nothing to rerun"),
    "controller-template": Source(
        ("docs/controllers/template.json",),
        (("python", "benchmarks/controller_template.py", "--out",
          "docs/controllers/template.json"),), minutes=0.5,
        note="`cosim new controller` in both languages, checked on rigid-30s's bounds"),
    "mechanism": Source(
        ("docs/figures/mechanism.png",),
        (("python", "docs/figures/mechanism.py", "--out", "docs/figures/mechanism.png"),),
        minutes=0.1, note="the figure of docs/controllers.md, from the model's geometry"),
    "api": Source(
        ("cosim/__init__.py", "cosim/api.py", "cosim/studies/__init__.py", "cosim/errors.py"),
        (), note="the docstrings of cosim.__all__: nothing to rerun"),
}


@dataclass(frozen=True)
class Table:
    source: str
    render: Callable[[], str]
    results: bool = False    # takes --results DIR (a folder of the source's raw output)


TABLES: Dict[str, Table] = {
    "check": Table("check", check, results=True),
    "run-rigid-30s": Table("check", run_output),
    "masters": Table("masters", masters, results=True),
    "ci-raised-gains": Table("ci-raised-gains", ci_raised_gains),
    "ci-raised-gains-junit": Table("ci-raised-gains", ci_raised_gains_junit),
    "fidelity": Table("coupling", _coupling("table_fidelity")),
    "fidelity-reading": Table("coupling", _coupling("prose_fidelity")),
    "stiffness-sweep": Table("coupling", _coupling("table_sweep")),
    "stiffness-sweep-reading": Table("coupling", _coupling("prose_sweep")),
    "halved-step": Table("coupling", _coupling("table_halved")),
    "naive-sweep": Table("coupling", _coupling("prose_naive")),
    "iterative": Table("coupling", _coupling("table_iterative")),
    "iterative-reading": Table("coupling", _coupling("prose_iterative")),
    "coupling-cost": Table("coupling", _coupling("prose_cost")),
    "force-elasticity": Table("force-elasticity", force_elasticity),
    "force-elasticity-reading": Table("force-elasticity", force_elasticity_reading),
    "scheme-stiffness-speed": Table("scheme-stiffness-speed", scheme_stiffness_speed),
    "scheme-stiffness-speed-reading": Table("scheme-stiffness-speed",
                                            scheme_stiffness_speed_reading),
    "coupling-stiffness": Table("coupling", coupling_stiffness),
    "coupling-stiffness-reading": Table("coupling", coupling_stiffness_reading),
    "throughput": Table("sweep-bench", _sweep("table", "docs/studies/bench/bench_sweep.json")),
    "throughput-costs": Table("sweep-bench",
                              _sweep("costs", "docs/studies/bench/bench_sweep.json")),
    "throughput-reading": Table("sweep-bench",
                                _sweep("prose", "docs/studies/bench/bench_sweep.json")),
    "throughput-run1": Table("sweep-bench-shared",
                             _sweep_run("Run 1", "docs/studies/bench/bench_sweep-run1.json")),
    "throughput-run2": Table("sweep-bench-shared",
                             _sweep_run("Run 2", "docs/studies/bench/bench_sweep-run2.json")),
    "ssp-tools": Table("ssp-tools",
                       lambda: _bench("ssp_tools").table(load("docs/ssp/ssp_tools.json"))),
    "ssp-plain-runs": Table("ssp-tools", lambda: _bench("ssp_tools").plain_table(
        load("docs/ssp/ssp_tools.json"))),
    "native": Table("native-bench", native),
    "native-reading": Table("native-bench", native_reading),
    "throughput-shared-reading": Table("sweep-bench-shared", shared_runs_reading),
    "bench-rigid-30s": Table("speed-bench", _speed("bench_block")),
    "speed": Table("speed-bench", _speed("speed_table")),
    "environment-step": Table("environment-bench", lambda: _bench("bench_environment").table(
        load("docs/bench/bench_environment.json"))),
    "serve": Table("serve-bench", lambda: _bench("bench_serve").table(
        load("docs/bench/bench_serve.json"))),
    "master-kernel": Table("master-kernel-bench", lambda: _bench("bench_master_kernel").table(
        load("docs/bench/bench_master_kernel.json"))),
    "throughput-scale": Table("sweep-scale", _sweep(
        "scale_table", "docs/studies/bench/bench_sweep-scale.json")),
    "throughput-scale-reading": Table("sweep-scale", _sweep(
        "scale_prose", "docs/studies/bench/bench_sweep-scale.json")),
    "one-fmu": Table("one-fmu", lambda: _bench("one_fmu").table(
        load("docs/one-fmu/one_fmu.json"))),
    "plant-step": Table("plant-step-bench", lambda: _bench("bench_plant_step").table(
        load("docs/bench/bench_plant_step.json"))),
    "pythonfmu-step": Table("pythonfmu-step-bench", lambda: _bench(
        "bench_pythonfmu_step").table(load("docs/bench/bench_pythonfmu_step.json"))),
    "plant-substeps": Table("plant-substeps", lambda: _bench("plant_substeps").table(
        load("docs/bench/plant_substeps.json"))),
    "step-sizes": Table("step-sizes", lambda: _bench("step_sizes").table(
        load("docs/bench/step_sizes.json"))),
    "third-party-hosts": Table("third-party-hosts", third_party_hosts),
    "platform-runs": Table("platforms", lambda: _bench("platforms").table(
        load("docs/bench/platforms.json"))),
    "platform-binaries": Table("platforms", lambda: _bench("platforms").binaries_table(
        load("docs/bench/platforms.json"))),
    "startup": Table("startup", _startup),
    "startup-summary": Table("startup", _startup_summary),
    "suite-time": Table("suite-time", suite_time),
    "controller-contract": Table("controller-contract", controller_contract),
    "controller-template": Table("controller-template", lambda: _bench(
        "controller_template").table(load("docs/controllers/template.json"))),
    "api-reference": Table("api", api_reference),
    "fpm-math": Table("math-bench", lambda: _bench("bench_math").table(
        load("docs/bench/bench_math.json"))),
    "fpm-math-accuracy": Table("math-bench", lambda: _bench("bench_math").accuracy_table(
        load("docs/bench/bench_math.json"))),
    "fpm-math-reading": Table("math-bench", lambda: _bench("bench_math").prose(
        load("docs/bench/bench_math.json"))),
}


def _source_of_data(rel):
    for name, s in SOURCES.items():
        if any(Path(rel).match(d) for d in s.data):
            return name
    return "all"


def commands(names) -> list:
    """The shell commands that make the data of `names` (tables) again, in order."""
    out = []
    for src in dict.fromkeys(TABLES[n].source if n in TABLES else n for n in names):
        s = SOURCES[src]
        out += [" ".join(c) for c in s.commands]
        out += [f"cp {a} {b}/" for a, b in s.copy]
    return out


def rerun(source: str):
    """Run the source's commands and copy its files under docs/; None, or what failed (the
    committed data of a failed source is left as it was)."""
    s = SOURCES[source]
    missing = [a for c in s.commands for a in c[1:2] if a.endswith(".py")
               and not (REPO / a).is_file()]
    if not s.commands or (s.optional and missing):
        print(f"readme_tables: {source}: {s.note}", file=sys.stderr)
        return None
    for argv in s.commands:
        argv = [sys.executable if a == "python" else a for a in argv]
        print(f"readme_tables: {source}: {' '.join(argv[1:])} (about {s.minutes:g} min in all)",
              file=sys.stderr, flush=True)
        r = subprocess.run(argv, cwd=REPO, stdout=sys.stderr)
        if r.returncode not in s.ok:
            return f"{source}: {' '.join(argv[1:])} failed (exit status {r.returncode})"
    found = [(glob.glob(str(REPO / pattern)), to) for pattern, to in s.copy]
    missing = [p for (f, _), (p, _) in zip(found, s.copy) if not f]
    if missing:
        return f"{source}: nothing matches {', '.join(missing)} after the run"
    for files, to in found:
        (REPO / to).mkdir(parents=True, exist_ok=True)
        for f in files:
            shutil.copy2(f, REPO / to)
    return None


def _wrap(md: str, width: int = 91) -> str:
    """Paragraphs filled to the pages' line length; tables and code blocks as they are."""
    blocks = md.rstrip("\n").split("\n\n")
    out = [b if b.lstrip().startswith(("|", "```", "<", "!", "- ", "#")) or "\n|" in b else
           textwrap.fill(" ".join(b.split()), width, break_long_words=False,
                         break_on_hyphens=False) for b in blocks]
    return "\n\n".join(out) + "\n"


def rendered(name: str, results=None) -> str:
    """Table `name` as its page holds it: from the committed data (or from `results`)."""
    t = TABLES[name]
    return _wrap(t.render(results) if results else t.render())


def render_all(names=None) -> Dict[str, str]:
    return {n: rendered(n) for n in (names or TABLES)}


def stale(docs: Dict[Path, str] = None, names=None) -> list:
    """The tables whose block in `docs` (default: ``texts()``) is not what their committed
    data renders."""
    docs = texts() if docs is None else docs
    return [n for n, md in render_all(names).items()
            if block(docs[where(n, docs)], n).rstrip("\n") != md.rstrip("\n")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python docs/readme_tables.py",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("table", nargs="?", choices=["all", *dict.fromkeys([*TABLES, *SOURCES])],
                    help="a table, a source (every table it feeds), or all")
    ap.add_argument("--rerun", action="store_true",
                    help="run the scripts that make the data first (see --list)")
    ap.add_argument("--results", metavar="DIR", help="check, masters: take the runs' JSON "
                    "from DIR (a `cosim check --out DIR` or `bench_masters.py --out DIR` "
                    "folder) instead of the committed data")
    ap.add_argument("--write", action="store_true",
                    help="rewrite the tables in README.md and docs/*.md")
    ap.add_argument("--check", action="store_true",
                    help="exit 1 if a page differs from the committed data's rendering")
    ap.add_argument("--list", action="store_true", help="print each source's data, commands "
                    "and run time, then the whole command list")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    if args.list:
        for name, s in SOURCES.items():
            tables = [t for t, v in TABLES.items() if v.source == name]
            print(f"{name}: {', '.join(s.data)} -> {', '.join(tables) or '(a figure)'}; "
                  f"about {s.minutes:g} min{'; ' + s.note if s.note else ''}")
            for c in commands([name]):
                print(f"    {c}")
        total = sum(s.minutes for s in SOURCES.values())
        print(f"all --rerun: about {total:g} minutes")
        return 0
    if args.table is None:
        ap.error("name a table, a source or all (or --list)")
    if args.table == "all":
        names = list(TABLES)
    elif args.table in SOURCES:
        names = [t for t, v in TABLES.items() if v.source == args.table]
    else:
        names = [args.table]
    if args.results and not all(TABLES[n].results for n in names):
        ap.error("--results goes with check or masters")
    failed = []
    if args.rerun:
        for src in (dict.fromkeys(TABLES[n].source for n in names) if args.table != "all"
                    else SOURCES):
            why = rerun(src)
            if why:
                print(f"readme_tables: {why}", file=sys.stderr)
                failed.append(why)
    docs = texts()
    try:
        out = {n: rendered(n, args.results) for n in names}
        home = {n: where(n, docs) for n in names}
    except (FileNotFoundError, ValueError, KeyError) as exc:
        print(f"readme_tables: {exc}", file=sys.stderr)
        return 2
    if args.check:
        bad = [n for n, md in out.items()
               if block(docs[home[n]], n).rstrip("\n") != md.rstrip("\n")]
        for n in bad:
            print(f"{_rel(home[n])}: table {n} differs from its data "
                  f"(python docs/readme_tables.py {n} --write)", file=sys.stderr)
        return 1 if bad else 0
    for n, md in out.items():
        if len(names) > 1:
            print(f"<!-- table: {n} -->")
        print(md, end="" if md.endswith("\n") else "\n")
    if args.write:
        changed = {}
        for n, md in out.items():
            f = home[n]
            changed[f] = rewrite(changed.get(f, docs[f]), n, md)
        for f, text in changed.items():
            if text != docs[f]:
                f.write_text(text)
                print(f"(rewritten in {_rel(f)})", file=sys.stderr)
    if failed:
        print("readme_tables: not rerun, their tables from the committed data as before:\n  "
              + "\n  ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
