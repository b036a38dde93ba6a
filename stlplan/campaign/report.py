"""A campaign's summary (issue 19): a table grouped by the swept values, and plots.

Seeds and repetitions are pooled; each group has its success rate and Wilson score
interval.

Files written to the report folder (``stlplan sweep --report DIR``):

- ``rows.csv``: one row per job (its newest row), flat columns (``params.X``,
  ``options.Y``, ``status``, ``verdict``, ``robustness``, ...), for pandas or a
  spreadsheet (``results.jsonl`` itself reads with ``pandas.read_json(path, lines=True)``);
- ``summary.csv`` / ``summary.txt``: the grouped table;
- ``robustness_<name>.png``: robustness against each swept value, each job a dot
  (green success, red not), the zero line;
- ``success_rate.png``: success rate of each group with its 95 % Wilson interval;
- ``robustness_histogram.png``: the robustness of every job, as a histogram with the
  zero line (a Monte Carlo, where only the seed varies, has no other axis);
- ``surface.png`` when exactly two numeric values are swept: the smallest robustness
  of each cell (where a guarantee stops, e.g. margin against disturbance).

Success means the verdict of the job's independent check is ``satisfied``, ``safe``
or ``coordinated`` (stlplan.campaign.sweep.SUCCESS); a job that failed (error) is
counted apart, never as a success or a violation.

Wilson interval (E. B. Wilson, JASA 22, 1927): for k successes in n trials at
z = 1.96, centre (p + z^2/2n) / (1 + z^2/n), half-width
z sqrt(p (1 - p)/n + z^2/4n^2) / (1 + z^2/n).

>>> lo, hi = wilson(8, 10)
>>> round(lo, 3), round(hi, 3)
(0.49, 0.943)
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Collection, Iterable, Sequence
from pathlib import Path
from typing import Any

from stlplan.campaign.store import Store
from stlplan.campaign.sweep import SUCCESS

Z95 = 1.959963984540054
_COLUMNS = ("status", "verdict", "robustness", "plan_robustness", "milp_robustness",
            "build_seconds", "solve_seconds", "variables", "binaries", "constraints",
            "objective", "gap", "updates", "samples", "max_deviation", "within_tube",
            "min_clearance", "first_unsafe", "spread", "messages", "guaranteed",
            "error", "attempts", "seconds")


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Return the Wilson score interval of a success rate k/n ((0, 1) when n = 0).

    Parameters
    ----------
    k : int
        Successes.
    n : int
        Trials.
    z : float, default Z95
        The normal quantile (1.96: 95 %).

    Returns
    -------
    (float, float)
        The interval, which always holds k/n.

    Examples
    --------
    >>> [round(v, 3) for v in wilson(8, 10)]
    [0.49, 0.943]
    """
    if n == 0:
        return 0.0, 1.0
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return min(max(0.0, c - h), p), max(min(1.0, c + h), p)     # rounding: keep p inside


def flat(row: dict[str, Any]) -> dict[str, Any]:
    """Flatten a row: its params and options as ``params.X`` / ``options.Y`` columns.

    Parameters
    ----------
    row : dict of str to Any
        A stored row (``Store.rows``).

    Returns
    -------
    dict of str to Any
        ``key``, ``mission``, ``command``, ``seed``, one ``params.X`` column per
        parameter, one ``options.Y`` column per option but the seed, then every result
        column (None where the row has none).
    """
    out = {"key": row.get("key"), "mission": row.get("mission"), "command": row.get("command"),
           "seed": row.get("seed")}
    out.update({f"params.{k}": v for k, v in (row.get("params") or {}).items()})
    out.update({f"options.{k}": v for k, v in (row.get("options") or {}).items()
                if k != "seed"})
    out.update({c: row.get(c) for c in _COLUMNS})
    return out


def swept_names(rows: Sequence[dict[str, Any]]) -> tuple[str, ...]:
    """Return the params/options columns (and mission) whose value differs between rows.

    Parameters
    ----------
    rows : sequence of dict
        The flat rows (:func:`flat`).

    Returns
    -------
    tuple of str
        ``mission`` (when several) and the sorted ``params.``/``options.`` columns with
        more than one value.
    """
    names: list[str] = []
    for col in ("mission", *sorted({c for r in rows for c in r
                                    if c.startswith(("params.", "options."))})):
        if len({repr(r.get(col)) for r in rows}) > 1:
            names.append(col)
    return tuple(names)


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or v is None:
        return None
    if isinstance(v, str):
        return {"inf": math.inf, "-inf": -math.inf}.get(v)
    return float(v)


def summary(rows: Sequence[dict[str, Any]], by: Sequence[str]) -> list[dict[str, Any]]:
    """Summarise the rows: one line per distinct value of the ``by`` columns.

    Jobs, failed (errors), successes, rate and its Wilson interval, smallest and mean
    robustness, mean seconds.

    Parameters
    ----------
    rows : sequence of dict
        The flat rows (``flat``).
    by : sequence of str
        The columns to group by.

    Returns
    -------
    list of dict
        One summary line per group.
    """
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(c) for c in by), []).append(r)
    out = []
    for values in sorted(groups, key=lambda v: tuple(repr(x) for x in v)):
        g = groups[values]
        ran = [r for r in g if r.get("error") is None]
        k = sum(r.get("verdict") in SUCCESS for r in ran)
        lo, hi = wilson(k, len(ran))
        rho = [x for x in (_num(r.get("robustness")) for r in ran) if x is not None]
        secs = [float(r["seconds"]) for r in g if r.get("seconds") is not None]
        out.append({**dict(zip(by, values, strict=True)), "jobs": len(g),
                    "failed": len(g) - len(ran), "successes": k,
                    "rate": k / len(ran) if ran else None, "rate_lo": lo, "rate_hi": hi,
                    "min_robustness": min(rho) if rho else None,
                    "mean_robustness": sum(rho) / len(rho) if rho else None,
                    "mean_seconds": sum(secs) / len(secs) if secs else None})
    return out


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def table_text(lines: Sequence[dict[str, Any]]) -> str:
    """Print the summary as aligned text columns.

    Parameters
    ----------
    lines : sequence of dict
        The summary lines (:func:`summary`), all with the keys of the first.

    Returns
    -------
    str
        A header and one right-aligned line per group (floats to 4 significant digits,
        ``-`` for None), or ``"(no finished jobs)"``.
    """
    if not lines:
        return "(no finished jobs)"
    cols = list(lines[0])
    cells = [cols] + [[_cell(line[c]) for c in cols] for line in lines]
    widths = [max(len(row[i]) for row in cells) for i in range(len(cols))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True))
                     for row in cells)


def csv_text(lines: Iterable[dict[str, Any]]) -> str:
    """Write rows (dicts) as CSV text, one column per key in order of first appearance.

    Parameters
    ----------
    lines : iterable of dict
        The rows; None values are written as empty cells.

    Returns
    -------
    str
        The CSV text with a header line, or ``""`` when there are no rows.
    """
    lines = list(lines)
    if not lines:
        return ""
    cols = list(dict.fromkeys(c for line in lines for c in line))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for line in lines:
        w.writerow({c: "" if line.get(c) is None else line.get(c) for c in cols})
    return buf.getvalue()


def _success(r: dict[str, Any]) -> bool:
    return r.get("error") is None and r.get("verdict") in SUCCESS


def robustness_figure(rows: Sequence[dict[str, Any]], name: str) -> bytes:
    """PNG: robustness of every job against column ``name``.

    Parameters
    ----------
    rows : sequence of dict
        The flat rows (:func:`flat`); failed jobs and rows without robustness are left
        out.
    name : str
        The swept column on the x axis (numeric, else its values as categories).

    Returns
    -------
    bytes
        The PNG image.
    """
    from stlplan.plot import png, pyplot
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    pts = [(r[name], _num(r.get("robustness")), _success(r)) for r in rows
           if r.get("error") is None and _num(r.get("robustness")) is not None]
    labels = sorted({repr(p[0]) for p in pts})
    numeric = all(_num(p[0]) is not None for p in pts)
    for ok, colour, label in ((True, "tab:green", "success"), (False, "tab:red", "not")):
        xs = [(_num(x) if numeric else labels.index(repr(x))) for x, _, s in pts if s is ok]
        ys = [y for _, y, s in pts if s is ok]
        ax.plot(xs, ys, "o", color=colour, alpha=0.5, label=label, ms=4)
    if not numeric:
        ax.set_xticks(range(len(labels)), labels, rotation=30, fontsize=7)
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_xlabel(name)
    ax.set_ylabel("robustness (the job's independent check)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return png(fig)


def histogram_figure(rows: Sequence[dict[str, Any]]) -> bytes:
    """PNG: histogram of the robustness of the jobs that ran, and the zero line.

    Parameters
    ----------
    rows : sequence of dict
        The flat rows (:func:`flat`); infinite robustness values are left out.

    Returns
    -------
    bytes
        The PNG image.
    """
    from stlplan.plot import png, pyplot
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    rho = [x for x in (_num(r.get("robustness")) for r in rows if r.get("error") is None)
           if x is not None and math.isfinite(x)]
    ax.hist(rho, bins=min(50, max(5, len(rho) // 10)), color="tab:blue", alpha=0.8)
    ax.axvline(0.0, color="black", lw=0.8)
    ax.set_xlabel("robustness (the job's independent check)")
    ax.set_ylabel("jobs")
    ax.set_title(f"{len(rho)} jobs, smallest {min(rho):.4g}" if rho else "no robustness",
                 fontsize=9)
    fig.tight_layout()
    return png(fig)


def rate_figure(lines: Sequence[dict[str, Any]], by: Sequence[str]) -> bytes:
    """PNG: success rate of each group with its 95 % Wilson interval.

    Parameters
    ----------
    lines : sequence of dict
        The summary lines (:func:`summary`).
    by : sequence of str
        The grouping columns, which label the groups.

    Returns
    -------
    bytes
        The PNG image.
    """
    from stlplan.plot import png, pyplot
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(max(6, 0.35 * len(lines)), 4))
    xs = range(len(lines))
    rate = [line["rate"] if line["rate"] is not None else math.nan for line in lines]
    known = [line["rate"] is not None for line in lines]
    lo = [r - line["rate_lo"] if k else 0 for r, line, k in zip(rate, lines, known, strict=True)]
    hi = [line["rate_hi"] - r if k else 0 for r, line, k in zip(rate, lines, known, strict=True)]
    ax.errorbar(xs, rate, yerr=[lo, hi], fmt="o", capsize=3)
    ax.set_xticks(list(xs), [", ".join(_cell(line[c]) for c in by) or "all" for line in lines],
                  rotation=45, ha="right", fontsize=7)
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("success rate (95 % Wilson interval)")
    ax.set_xlabel(", ".join(by) or "all jobs")
    fig.tight_layout()
    return png(fig)


def surface_figure(lines: Sequence[dict[str, Any]], x: str, y: str) -> bytes:
    """PNG: smallest robustness of each (x, y) cell, the success rate written in it.

    Parameters
    ----------
    lines : sequence of dict
        The summary lines (:func:`summary`) of a two-column grouping.
    x, y : str
        The two numeric grouping columns, on the x and y axes.

    Returns
    -------
    bytes
        The PNG image.
    """
    import numpy as np

    from stlplan.plot import png, pyplot
    plt = pyplot()
    def value(v: Any) -> float:         # the columns are numeric (render checks)
        return float(_num(v))  # type: ignore[arg-type]
    xs = sorted({value(line[x]) for line in lines})
    ys = sorted({value(line[y]) for line in lines})
    grid = np.full((len(ys), len(xs)), np.nan)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for line in lines:
        i, j = ys.index(value(line[y])), xs.index(value(line[x]))
        if line["min_robustness"] is not None:
            grid[i, j] = line["min_robustness"]
        if line["rate"] is not None:
            ax.text(j, i, f"{line['rate']:.0%}", ha="center", va="center", fontsize=7)
    bound = np.nanmax(np.abs(grid)) if np.isfinite(grid).any() else 1.0
    im = ax.imshow(grid, origin="lower", cmap="RdYlGn", vmin=-bound, vmax=bound, aspect="auto")
    ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs], fontsize=7)
    ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys], fontsize=7)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    fig.colorbar(im, label="smallest robustness (red: violated)")
    ax.set_title("success rate in each cell", fontsize=9)
    fig.tight_layout()
    return png(fig)


def render(store: Store, folder: str | Path | None, swept: Sequence[str] | None = None,
           keys: Collection[str] | None = None) -> str:
    """Summarise the rows in ``store`` as a text table; with ``folder``, write files and plots.

    Parameters
    ----------
    store : Store
        The campaign's results.
    folder : str or Path, optional
        The report folder (None: the table only).
    swept : sequence of str, optional
        The columns to group by (default: the columns that vary, seed excluded).
    keys : collection of str, optional
        Only the rows of these job keys (a campaign's jobs); default every row.

    Returns
    -------
    str
        The summary table.
    """
    from stlplan.errors import StlplanError
    from stlplan.io import write_atomic
    latest = store.latest()
    rows = [flat(r) for k, r in latest.items() if keys is None or k in keys]
    apart = len(latest) - len(rows)
    note = (f"\nnote       {apart} row(s) in {store.path} of jobs not in this campaign "
            f"(kept in the file, left out of the report)" if apart else "")
    if not rows and not store.path.exists():
        raise StlplanError(f"no campaign results in {store.folder} (expected "
                           f"{store.path})")
    by = [c for c in (swept or swept_names(rows)) if c != "seed"]
    by = [c for c in by if any(c in r for r in rows)]
    lines = summary(rows, by)
    text = table_text(lines)
    if folder is None:
        return text + note
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StlplanError(f"--report {folder}: cannot create it: {exc.strerror}") from None
    write_atomic(folder / "rows.csv", csv_text(rows))
    write_atomic(folder / "summary.csv", csv_text(lines))
    write_atomic(folder / "summary.txt", text + "\n")
    if rows:
        for name in by:
            write_atomic(folder / f"robustness_{name.replace('.', '_')}.png",
                         robustness_figure(rows, name))
        write_atomic(folder / "success_rate.png", rate_figure(lines, by))
        write_atomic(folder / "robustness_histogram.png", histogram_figure(rows))
        numeric = [c for c in by if all(_num(line[c]) is not None for line in lines)]
        if len(by) == 2 and len(numeric) == 2:
            write_atomic(folder / "surface.png", surface_figure(lines, *numeric))
    return text + note + f"\nreport     {folder}/ (summary.csv, rows.csv, plots)"
