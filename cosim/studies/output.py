"""A study's results: DIR/NAME.csv (row by row), DIR/NAME.json, DIR/NAME.png, per-point files.

DIR/NAME.csv has one row per point: ``point`` (its index), ``key`` (the hash of its inputs,
which a rerun compares), the parameters (cases flattened into their assignments), ``status``
(cosim.studies.point.STATUSES), ``error``, the study's metrics (SI units, as cosim.results.metrics and
cosim.reference.fidelity name them; ``wall_time_s`` is the run's stepping), ``point_wall_s`` (the
whole point on its worker, set-up included) and ``worker``. Rows are appended as points finish and the file is rewritten in point order at
the end. DIR/NAME.json holds the same rows with the study's facts (mode, sampling, counts,
this run's elapsed time, points run and workers; points_wall_s, the points' own times
summed, kept rows included). The figure draws each metric over the varied parameters: lines over
one parameter (one line per value of the others), heat maps over two (one row of maps per
value of the others), a scatter for sampled ranges; failed points are marked.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import textwrap
from pathlib import Path
from typing import Any, Dict, Iterable, Iterator, List, Optional, Sequence, Tuple

from cosim.results.files import _clean
from cosim.studies.study import Point, Study

__all__ = ["Table", "error_row", "tally", "write_point", "has_point_files", "plot_study",
           "read_rows", "iter_rows"]

_LEAD = ("point", "key")
_TAIL = ("point_wall_s", "worker")


def error_row(point: Point, message: str) -> Dict:
    return {"index": point.index, "key": "", "status": "error", "error": message,
            "metrics": {}, "wall_time_s": None, "worker": ""}


def tally(n: Dict[str, int]) -> str:
    """The progress bar's words for the counts by status."""
    done = n.get("completed", 0)
    bad = sum(v for k, v in n.items() if k != "completed")
    return f"completed {done}, failed {bad}"


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    return str(v)


def _parse(text: str):
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        f = float(text)
    except ValueError:
        return text
    return int(text) if text.lstrip("-").isdigit() else f


class Table:
    """DIR/NAME.csv of one study, written as rows arrive, and its JSON and figure at the end.

    Its memory does not grow with the study: a row is written and forgotten. What is kept
    is the byte offset of each point's line in the streamed CSV (8 bytes a point), the
    counts by status and, for the figure, one float per metric and point; the final CSV
    (in point order) and the JSON are written from the streamed CSV, one row at a time."""

    def __init__(self, study: Study, out_dir):
        self.study = study
        self.dir = Path(out_dir)
        self.csv = self.dir / f"{study.name}.csv"
        self.json = self.dir / f"{study.name}.json"
        self.params = study.parameter_columns()
        self.columns = list(_LEAD) + self.params + ["status", "error"] + \
            list(study.metrics) + list(_TAIL)
        self._f = None
        self._offsets = None          # point index -> offset of its line in the CSV, or -1
        self._pos = 0
        self.counts: Dict[str, int] = {}
        self.rows = 0                 # rows written
        self.points_wall_s = 0.0

    def read_previous(self) -> Dict[str, str]:
        """key -> the CSV line of that row in an earlier run's CSV (rows without every
        metric of the study are left out: they would lack a column). Lines, not parsed
        rows: :func:`parse_line` makes a row of one when it is reused."""
        if not self.csv.is_file():
            return {}
        with self.csv.open(newline="") as f:
            header = next(csv.reader(f), [])
            if any(m not in header for m in self.study.metrics) or "key" not in header:
                return {}
            self._previous_header = header
            key = header.index("key")
            out = {}
            for line in f:
                cells = next(csv.reader([line]), None)
                if cells and len(cells) == len(header) and cells[key]:
                    out[cells[key]] = line
            return out

    def parse_line(self, line: str) -> Dict:
        """The row of a line of :meth:`read_previous` (values typed back)."""
        cells = next(csv.reader([line]))
        return _row(dict(zip(self._previous_header, cells)), self.study.metrics)

    def row_cells(self, row: Dict, point: Point) -> List[str]:
        a = point.assignments()
        m = row.get("metrics") or {}
        return ([str(point.index), row.get("key") or ""] + [_cell(a.get(p)) for p in self.params]
                + [row.get("status") or "", row.get("error") or ""]
                + [_cell(m.get(k)) for k in self.study.metrics]
                + [_cell(row.get("wall_time_s")), row.get("worker") or ""])

    def _line(self, cells) -> bytes:
        buf = io.StringIO()
        csv.writer(buf).writerow(cells)
        return buf.getvalue().encode()

    def start(self, points: Sequence[Point]) -> None:
        """The CSV anew; an earlier JSON goes (finish writes this run's), so a JSON beside
        the CSV always tells of the same rows."""
        import numpy as np
        self.dir.mkdir(parents=True, exist_ok=True)
        self.json.unlink(missing_ok=True)
        self._offsets = np.full(len(points), -1, dtype=np.int64)
        self._f = self.csv.open("wb")
        head = self._line(self.columns)
        self._f.write(head)
        self._pos = len(head)
        self._f.flush()

    def append(self, row: Dict, point: Point) -> None:
        line = self._line(self.row_cells(row, point))
        self._f.write(line)
        self._f.flush()
        if self._offsets[point.index] < 0:
            self.rows += 1
        else:                         # a point recorded again: its newer row counts
            earlier = dict(zip(self.columns, self._cells_at(point.index)))
            self.counts[earlier["status"]] -= 1
            self.points_wall_s -= _parse(earlier["point_wall_s"]) or 0.0
        self._offsets[point.index] = self._pos
        self._pos += len(line)
        status = row.get("status")
        self.counts[status] = self.counts.get(status, 0) + 1
        self.points_wall_s += row.get("wall_time_s") or 0.0

    def _cells_at(self, index: int) -> List[str]:
        with self.csv.open("rb") as f:
            f.seek(int(self._offsets[index]))
            return next(csv.reader([f.readline().decode()]))

    def _in_order(self, src) -> Iterator[Tuple[int, bytes]]:
        """(point index, CSV line) of every row, in point order, read from `src`."""
        import numpy as np
        for i in np.flatnonzero(self._offsets >= 0):
            src.seek(int(self._offsets[i]))
            yield int(i), src.readline()

    def finish(self, points: Sequence[Point], outcome, plot: bool = True) -> List[Path]:
        """The CSV rewritten in point order, the JSON, and the figure, from the streamed
        CSV one row at a time."""
        import numpy as np
        if self._f is not None:
            self._f.close()
            self._f = None
        st = self.study
        ordered = self.csv.with_name(f".{self.csv.name}.ordered")
        metrics = list(st.metrics)
        figure = list(st.figure_metrics or st.metrics) if plot else []
        values = np.full((len(figure), len(points)), np.nan)
        status = np.zeros(len(points), dtype=np.int8)     # index in STATUS_CODES
        doc = {
            "study": st.name, "description": st.description,
            "source": str(st.source) if st.source else None, "scenario": st.scenario,
            "mode": st.mode, "metrics": metrics,
            "sampling": {"method": st.method, "samples": st.samples, "seed": st.seed},
            "parameters": [_axis_doc(a) for a in st.axes],
            "points": len(points),
            "counts": {s: self.counts.get(s, 0)
                       for s in ("completed", "failed", "outside-bounds", "error")},
            "reused": outcome.reused, "interrupted": outcome.interrupted,
            "elapsed_s": outcome.elapsed_s, "workers": outcome.workers,
            "ran": outcome.ran,
            "points_wall_s": self.points_wall_s,
        }
        head = json.dumps(_clean(doc), indent=2)[:-2]           # without the closing "\n}"
        json_tmp = self.json.with_name(f".{self.json.name}.tmp")
        with self.csv.open("rb") as src, ordered.open("wb") as out, \
                json_tmp.open("w") as js:
            out.write(self._line(self.columns))
            js.write(head + ',\n  "rows": [')
            first = True
            for i, line in self._in_order(src):
                out.write(line)
                row = _row(dict(zip(self.columns, next(csv.reader([line.decode()])))), metrics)
                item = {"point": i, "key": row["key"], "parameters": points[i].assignments(),
                        "status": row["status"], "error": row["error"],
                        "metrics": row["metrics"], "wall_time_s": row["wall_time_s"],
                        "worker": row["worker"]}
                js.write(("\n" if first else ",\n")
                         + textwrap.indent(json.dumps(_clean(item), indent=2), "    "))
                first = False
                for k, m in enumerate(figure):
                    v = row["metrics"].get(m)
                    if isinstance(v, (int, float)) and not isinstance(v, bool):
                        values[k, i] = v
                status[i] = STATUS_CODES.index(row["status"]) \
                    if row["status"] in STATUS_CODES else 0
            js.write("]\n}\n" if first else "\n  ]\n}\n")
        os.replace(ordered, self.csv)
        os.replace(json_tmp, self.json)
        paths = [self.csv, self.json]
        done = self._offsets >= 0
        if plot and (done & (status != STATUS_CODES.index("error"))).any():
            paths.append(plot_study(st, _Plotted(figure, values, status, done), points,
                                    self.dir / f"{st.name}.png"))
        return paths


#: the row statuses, as the figure keeps them (one byte a point); 0: none of these
STATUS_CODES = ("", "completed", "failed", "outside-bounds", "error")


class _Plotted:
    """What the figure needs of the rows, one float per metric and point: the rows of
    :func:`plot_study` without holding them."""

    def __init__(self, metrics, values, status, done):
        self._k = {m: k for k, m in enumerate(metrics)}
        self._values, self._status, self._done = values, status, done

    def value(self, i: int, m: str):
        k = self._k.get(m)
        v = None if k is None or not self._done[i] else self._values[k, i]
        return None if v is None or v != v else float(v)

    def status(self, i: int) -> Optional[str]:
        return STATUS_CODES[self._status[i]] or None if self._done[i] else None


class _RowList(_Plotted):
    """The same for rows given as dicts (the figure of rows held by a caller)."""

    def __init__(self, rows: Sequence[Dict]):                # noqa: D107
        self._of = {r["index"]: r for r in rows}

    def value(self, i, m):
        r = self._of.get(i)
        return None if r is None else (r.get("metrics") or {}).get(m)

    def status(self, i):
        r = self._of.get(i)
        return None if r is None else r.get("status")


def _axis_doc(a) -> Dict:
    if a.is_range:
        return {"name": a.name, "min": a.min, "max": a.max, "scale": a.scale}
    return {"name": a.name, "values": list(a.values)}


def read_rows(path, metrics: Sequence[str]) -> List[Dict]:
    """The rows of a study CSV (values typed back), as run_study keeps them."""
    return list(iter_rows(path, metrics))


def iter_rows(path, metrics: Sequence[str]) -> Iterator[Dict]:
    """The rows of a study CSV one at a time (nothing if it lacks a metric's column)."""
    with Path(path).open(newline="") as f:
        reader = csv.DictReader(f)
        header = reader.fieldnames or []
        if any(m not in header for m in metrics) or "key" not in header:
            return
        for r in reader:
            yield _row(r, metrics)


def _row(r: Dict[str, str], metrics: Sequence[str]) -> Dict:
    """A row of the study's CSV, from its cells by column."""
    return {"index": int(r["point"]), "key": r["key"], "status": r["status"],
            "error": r["error"] or None,
            "metrics": {m: _parse(r[m]) for m in metrics},
            "wall_time_s": _parse(r.get("point_wall_s", "")),
            "worker": r.get("worker", "")}


def point_dir(study: Study, out_dir) -> Path:
    return Path(out_dir) / study.name / "points"


def has_point_files(study: Study, out_dir, index: int) -> bool:
    """Whether an earlier run wrote point `index`'s CSV (write_point)."""
    return (point_dir(study, out_dir) / f"{study.name}-{index:04d}.csv").is_file()


def write_point(study: Study, out_dir, index: int, record) -> List[Path]:
    """DIR/NAME/points/NAME-NNNN.csv and .json (compare mode: also .compare.json)."""
    from cosim.reference import fidelity
    from cosim.results.files import write_csv, write_json
    d = point_dir(study, out_dir)
    if isinstance(record, fidelity.Comparison):
        name = record.scenario.name
        paths = fidelity.write(record, d, plot_figure=False)
        paths.append(write_csv(record.cosim, d / f"{name}.csv"))
        return paths
    result, m, failed = record
    name = result.scenario.name
    return [write_csv(result, d / f"{name}.csv"), write_json(result, m, d / f"{name}.json", failed)]


# ---------------------------------------------------------------------------- figure
_UNIT_OF = {"max_force_difference": "N", "max_position_difference": "m",
            "max_deflection_difference": "rad", "force_bound": "N", "position_bound": "m",
            "reference_wall_time_s": "s", "reference_rhs_per_step": "1", "t_end": "s",
            "contact_lost_at": "s"}


def _display(metric: str):
    """(label, scale) of a metric on the figure."""
    from cosim.results.metrics import UNITS
    unit = UNITS.get(metric) or _UNIT_OF.get(metric.replace("whole_run_", ""), "")
    if unit == "m":
        return f"{metric} [mm]", 1e3
    if unit == "N" and "difference" in metric:
        return f"{metric} [mN]", 1e3
    return (f"{metric} [{unit}]" if unit and unit != "1" else metric), 1.0


def _coord(axis, value):
    """The axis coordinate of a value: a case is drawn at its first assignment's value."""
    if isinstance(value, dict):
        return next(iter(value.values()))
    return value


def _numeric(vals) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


def _axis_label(axis) -> str:
    if axis.is_cases:
        return next(iter(axis.values[0]))
    return axis.name


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def plot_study(study: Study, rows: Sequence[Dict], points: Sequence[Point], path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    axes = list(study.axes)
    coords = {a.name: [_coord(a, dict(p.values)[a.name]) for p in points] for a in axes}
    numeric = [a for a in axes if _numeric(coords[a.name])]
    by_name = {a.name: a for a in axes}
    fx, fy = study.figure_axes
    x = by_name[fx] if fx else (numeric[0] if numeric else axes[0])
    rest = [a for a in axes if a is not x]
    y = by_name[fy] if fy else next((a for a in numeric if a is not x), None)
    if y is None and len(rest) >= 1 and not fx and not numeric:
        y = None
    if len(axes) == 1:
        y = None
    groups_axes = [a for a in rest if a is not y]
    view = rows if isinstance(rows, _Plotted) else _RowList(rows)
    metrics = list(study.figure_metrics or study.metrics)

    def value(i, m):
        v = view.value(i, m)
        return np.nan if v is None else float(v) * _display(m)[1]

    def group_key(i):
        return tuple(_fmt(coords[a.name][i]) for a in groups_axes)

    groups: Dict[tuple, List[int]] = {}
    for p in points:
        groups.setdefault(group_key(p.index), []).append(p.index)

    def glabel(g):
        return ", ".join(f"{_axis_label(a)} = {v}" for a, v in zip(groups_axes, g))

    def logscale(a):
        vals = [v for v in coords[a.name] if isinstance(v, (int, float))]
        return a.scale == "log" or (vals and min(vals) > 0 and max(vals) / min(vals) >= 100)

    title = f"{study.name}: {study.description}" if study.description else study.name
    if y is None:                                          # lines over one parameter
        fig, axs = plt.subplots(len(metrics), 1, figsize=(7, 2.6 * len(metrics) + 0.6),
                                squeeze=False, sharex=True)
        xnum = x in numeric
        cats = list(dict.fromkeys(_fmt(v) for v in coords[x.name]))
        for ax, m in zip(axs[:, 0], metrics):
            for g, idx in groups.items():
                xs = [coords[x.name][i] if xnum else cats.index(_fmt(coords[x.name][i]))
                      for i in idx]
                order = np.argsort(xs)
                xv = np.asarray(xs, dtype=float)[order]
                yv = np.asarray([value(i, m) for i in idx])[order]
                line, = ax.plot(xv, yv, "o-", ms=4, label=glabel(g) or None)
                bad = [k for k, i in enumerate(np.asarray(idx)[order])
                       if view.status(int(i)) != "completed"]
                if bad:
                    ax.plot(xv[bad], np.where(np.isfinite(yv[bad]), yv[bad], np.nanmin(
                        yv) if np.isfinite(yv).any() else 0.0), "x", color="r", ms=9, mew=2)
            ax.set_ylabel(_display(m)[0], fontsize=8)
            ax.grid(True, alpha=0.3)
            if xnum and logscale(x):
                ax.set_xscale("log")
            if not xnum:
                ax.set_xticks(range(len(cats)), cats)
            if groups_axes:
                ax.legend(fontsize=7)
        axs[-1, 0].set_xlabel(_axis_label(x))
        fig.suptitle(title + ("\n(red x: point not completed)" if any(
            view.status(p.index) not in (None, "completed") for p in points) else ""), fontsize=9)
    elif x.is_range or y.is_range:                         # sampled: scatter
        fig, axs = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.8),
                                squeeze=False)
        for ax, m in zip(axs[0], metrics):
            idx = [p.index for p in points]
            c = np.asarray([value(i, m) for i in idx])
            sc = ax.scatter([coords[x.name][i] for i in idx], [coords[y.name][i] for i in idx],
                            c=c, cmap="viridis", s=30)
            fig.colorbar(sc, ax=ax, label=_display(m)[0])
            for a, ax_set in ((x, ax.set_xscale), (y, ax.set_yscale)):
                if logscale(a):
                    ax_set("log")
            ax.set_xlabel(_axis_label(x), fontsize=8)
            ax.set_ylabel(_axis_label(y), fontsize=8)
        fig.suptitle(title, fontsize=9)
    else:                                                  # heat maps over two
        xs = list(dict.fromkeys(coords[x.name]))
        ys = list(dict.fromkeys(coords[y.name]))
        if _numeric(xs):
            xs = sorted(xs)
        if _numeric(ys):
            ys = sorted(ys)
        ng, nm = len(groups), len(metrics)
        # one row of maps per group; a single group wraps its maps three to a row
        ncols = nm if ng > 1 else min(3, nm)
        nrows = ng if ng > 1 else -(-nm // ncols)
        fig, axs = plt.subplots(nrows, ncols, squeeze=False,
                                figsize=(max(3.4, 0.75 * len(xs) + 1.9) * ncols,
                                         (0.5 * len(ys) + 1.7) * nrows + 0.5))
        for a in axs.flat[ng * nm:]:
            a.set_visible(False)
        for gi, (g, idx) in enumerate(groups.items()):
            for mi, m in enumerate(metrics):
                ax = axs.flat[gi * nm + mi]
                grid = np.full((len(ys), len(xs)), np.nan)
                status = {}
                for i in idx:
                    cx, cy = xs.index(coords[x.name][i]), ys.index(coords[y.name][i])
                    grid[cy, cx] = value(i, m)
                    status[(cy, cx)] = view.status(i)
                cmap = matplotlib.colormaps["viridis"].copy()
                cmap.set_bad("0.85")
                allv = np.asarray([value(p.index, m) for p in points         # one scale a metric
                                    if view.status(p.index) is not None])
                allv = allv[np.isfinite(allv)]
                lim = (allv.min(), allv.max()) if allv.size else (None, None)
                im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto",
                               cmap=cmap, vmin=lim[0], vmax=lim[1])
                cb = fig.colorbar(im, ax=ax, label=_display(m)[0], shrink=0.9)
                cb.formatter.set_useOffset(False)
                cb.update_ticks()
                mid = (lim[0] + lim[1]) / 2 if allv.size else 0.0
                for (cy, cx), s in status.items():
                    v = grid[cy, cx]
                    text = f"{v:.3g}" if np.isfinite(v) else ""
                    if s != "completed":
                        text = (text + "\n" if text else "") + (s or "missing")
                    ax.text(cx, cy, text, ha="center", va="center", fontsize=7,
                            color="w" if np.isfinite(v) and v < mid else "k")
                ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs], fontsize=7)
                ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys], fontsize=7)
                ax.set_xlabel(_axis_label(x), fontsize=8)
                ax.set_ylabel(_axis_label(y), fontsize=8)
                if groups_axes:
                    ax.set_title(glabel(g), fontsize=8)
        fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
