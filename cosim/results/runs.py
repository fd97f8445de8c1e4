"""Two or more runs side by side: their records overlaid in one figure and their metrics in
one table (as FMPy's ``plot_result(..., reference=...)`` draws a result over a reference).

A run is its JSON document (``cosim run --out DIR`` writes DIR/NAME.json and DIR/NAME.csv
beside it) or a finished :class:`cosim.api.Run`. Each run is drawn with its own signals:
a user's controller scored on ``controller.f_ref_out`` and the shipped one on
``controller.force_des`` share the "desired force" panel, as the JSON's ``signals`` (the
``[metrics]`` roles of that run) say.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from cosim.errors import ScenarioError

__all__ = ["RunRecord", "RunsComparison", "read_run", "record_of", "compare", "table",
           "figure", "METRICS"]

#: the rows of the table: (metric, unit, scale to the unit shown)
METRICS = (("max_force_error", "N", 1.0), ("rms_force_error", "N", 1.0),
           ("max_position_error", "mm", 1e3), ("rms_position_error", "mm", 1e3),
           ("max_deflection", "rad", 1.0), ("max_penetration", "mm", 1e3),
           ("max_force_desired", "N", 1.0), ("real_time_factor", "", 1.0))
# the [metrics] roles when a JSON predates "signals"
_DEFAULT_SIGNALS = {"force_desired": "controller.force_des",
                    "force_actual": "environment.force_normal",
                    "position_desired": "controller.x_des", "position_actual": "plant.tip_x",
                    "deflection": "plant.beam_deflection"}


@dataclass
class RunRecord:
    """One run's label, JSON document and record (time, name -> column)."""
    label: str
    doc: Dict
    time: np.ndarray
    columns: Dict[str, np.ndarray] = field(default_factory=dict)

    def signal(self, role: str) -> Optional[np.ndarray]:
        key = (self.doc.get("signals") or _DEFAULT_SIGNALS).get(role)
        return self.columns.get(key) if key else None


def read_run(path) -> RunRecord:
    """The run of a results JSON and the CSV beside it (ScenarioError naming the file)."""
    from cosim.results.files import read_csv
    p = Path(path)
    if p.suffix != ".json":
        p = p.with_suffix(".json")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"{p}: no such results file (cosim run --out DIR writes "
                            f"DIR/NAME.json)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ScenarioError(f"{p}: not a results JSON: {' '.join(str(exc).split())}") from None
    if not isinstance(doc, dict) or "metrics" not in doc or "scenario" not in doc:
        raise ScenarioError(f"{p}: not a results JSON of cosim run (no scenario, metrics)")
    csv = p.with_suffix(".csv")
    try:
        names, _, t, data = read_csv(csv)
    except FileNotFoundError:
        raise ScenarioError(f"{p}: its record {csv} is missing") from None
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"{csv}: not a results CSV: {' '.join(str(exc).split())}") from None
    return RunRecord(_label(doc), doc, t, {n: data[:, i] for i, n in enumerate(names)})


def _label(doc: Dict) -> str:
    from cosim.results.report import what_ran
    swapped = what_ran(doc.get("swapped"))
    return f"{doc['scenario']} [{swapped}]" if swapped else str(doc["scenario"])


def unique_labels(runs: Sequence[RunRecord], folders: Sequence[Optional[str]]) -> None:
    """Labels that tell the runs apart: the folder added where two would read the same."""
    seen: Dict[str, int] = {}
    for r in runs:
        seen[r.label] = seen.get(r.label, 0) + 1
    for r, folder in zip(runs, folders):
        if seen[r.label] > 1 and folder:
            r.label = f"{r.label} ({folder})"
    for i, r in enumerate(runs):
        if [x.label for x in runs].count(r.label) > 1:
            r.label = f"{r.label} #{i + 1}"


def table(runs: Sequence[RunRecord]) -> str:
    """The runs' metrics side by side, one column per run (the first is the reference the
    others are read against), and their status."""
    rows = [[""] + [r.label for r in runs]]
    rows.append(["status"] + [f"{r.doc.get('status')} at t = {r.doc.get('t_end', 0):.4g} s"
                              for r in runs])
    for key, unit, scale in METRICS:
        vals = [r.doc["metrics"].get(key) for r in runs]
        if all(v is None for v in vals):
            continue
        rows.append([key.replace("_", " ")] + [
            "-" if v is None else f"{v * scale:.3g}{' ' + unit if unit else ''}" for v in vals])
    windows = {tuple(r.doc["metrics"]["window"]) if r.doc["metrics"].get("window") else None
               for r in runs}
    w = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  " + "  ".join(c.ljust(w[i]) for i, c in enumerate(row)).rstrip() for row in rows]
    if len(windows) == 1 and None not in windows:
        a, b = next(iter(windows))
        lines.append(f"  errors over t = {a:g} .. {b:g} s")
    else:
        lines.append("  errors over each run's own window: " + "; ".join(
            f"{r.label}: " + (f"t = {r.doc['metrics']['window'][0]:g} .. "
                              f"{r.doc['metrics']['window'][1]:g} s"
                              if r.doc["metrics"].get("window") else "none reached")
            for r in runs))
    return "\n".join(lines)


def figure(runs: Sequence[RunRecord], path) -> Path:
    """The runs overlaid in one figure (PNG at `path`): the desired and actual normal force,
    the desired and actual tip position, the position error and the beam deflection, one
    colour per run (its desired signals dashed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = (("normal force [N]", ("force_desired", "force_actual"), 1.0),
              ("tip position along the surface [mm]", ("position_desired", "position_actual"),
               1e3),
              ("position error, actual - desired [mm]", None, 1e3),
              ("beam deflection [rad]", ("deflection",), 1.0))
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 10.5), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (ylabel, roles, scale) in zip(axes, panels):
        for i, r in enumerate(runs):
            c = colours[i % len(colours)]
            if roles is None:
                d, a = r.signal("position_desired"), r.signal("position_actual")
                if d is not None and a is not None:
                    ax.plot(r.time, (a - d) * scale, color=c, lw=1.0, label=r.label)
                    w = r.doc["metrics"].get("window")
                    if w is not None and i == 0:
                        ax.axvspan(*w, color="0.92", zorder=0)
                continue
            for role in roles:
                y = r.signal(role)
                if y is None:
                    continue
                desired = role.endswith("desired")
                ax.plot(r.time, y * scale, color=c, ls="--" if desired else "-",
                        lw=0.9 if desired else 1.2,
                        label=f"{r.label}, {'desired' if desired else 'actual'}"
                        if len(roles) > 1 else r.label)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=7)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(" vs ".join(r.label for r in runs), fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def record_of(doc: Dict, time: np.ndarray, columns: Dict[str, np.ndarray]) -> RunRecord:
    """The record of a finished run (its JSON document, time and columns)."""
    return RunRecord(_label(doc), doc, time, columns)


@dataclass
class RunsComparison:
    """Runs side by side (:func:`cosim.compare_runs`): ``runs`` (RunRecord: label, JSON
    document, record), ``table()`` their metrics in columns, ``path`` the overlaid figure
    if one was written."""
    runs: List[RunRecord]
    path: Optional[Path] = None

    @property
    def labels(self) -> List[str]:
        return [r.label for r in self.runs]

    def table(self) -> str:
        return table(self.runs)


def compare(items: Sequence, *, out: Optional[Path] = None,
            labels: Optional[Sequence[str]] = None) -> RunsComparison:
    """The comparison of `items` (RunRecords, or paths of runs' JSON documents), labelled
    by `labels` or uniquely by scenario, FMUs and folder; with `out`, its figure there."""
    from cosim.errors import OutDirError
    if len(items) < 2:
        raise ScenarioError(f"compare-runs: give two or more runs, got {len(items)}")
    records, folders = [], []
    for item in items:
        if isinstance(item, RunRecord):
            records.append(item)
            folders.append(None)
        else:
            records.append(read_run(item))
            folders.append(Path(item).parent.name or None)
    if labels is not None:
        if len(labels) != len(records):
            raise ScenarioError(f"compare-runs: {len(labels)} labels for {len(records)} runs")
        for rec, label in zip(records, labels):
            rec.label = str(label)
    else:
        unique_labels(records, folders)
    cmp = RunsComparison(records)
    if out is not None:
        try:
            cmp.path = figure(records, out)
        except OSError as exc:
            raise OutDirError(f"--out {out}: cannot write the figure: "
                              f"{exc.strerror or exc}") from None
    return cmp
