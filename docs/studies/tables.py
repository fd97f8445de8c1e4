"""The README's tables of the shipped studies, from their outputs in this folder.

    python docs/studies/tables.py            # all three, as Markdown
    python docs/studies/tables.py force-elasticity

Reads docs/studies/NAME.json (written by `cosim sweep NAME --out docs/studies`); nothing is
typed by hand.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _load(name):
    return json.loads((HERE / f"{name}.json").read_text())


def _v(row, key, scale=1.0, fmt="{:.3g}"):
    v = (row.get("metrics") or {}).get(key)
    return "-" if v is None else fmt.format(v * scale)


def force_elasticity() -> str:
    doc = _load("force-elasticity")
    rows = doc["rows"]
    forces = sorted({r["parameters"]["controller.force_max"] for r in rows})
    moduli = sorted({r["parameters"]["environment.youngs_modulus"] for r in rows})
    at = {(r["parameters"]["controller.force_max"], r["parameters"]["environment.youngs_modulus"]): r
          for r in rows}
    out = []
    for title, keys, scale, unit in (
            ("max / rms position error [mm]", ("max_position_error", "rms_position_error"), 1e3, "mm"),
            ("max / rms force error [N]", ("max_force_error", "rms_force_error"), 1.0, "N")):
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


def scheme_stiffness_speed() -> str:
    doc = _load("scheme-stiffness-speed")
    rows = doc["rows"]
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


def coupling_stiffness() -> str:
    doc = _load("coupling-stiffness")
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


TABLES = {"force-elasticity": force_elasticity, "scheme-stiffness-speed": scheme_stiffness_speed,
          "coupling-stiffness": coupling_stiffness}


def main(argv=None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or list(TABLES)
    for n in names:
        if not (HERE / f"{n}.json").is_file():
            print(f"### {n}\n\n(no {n}.json yet: cosim sweep {n} --out docs/studies)\n")
            continue
        print(f"### {n}\n")
        print(TABLES[n]())
    return 0


if __name__ == "__main__":
    sys.exit(main())
