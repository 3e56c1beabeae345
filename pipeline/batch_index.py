"""``index.html`` of a batch: every recording on one page.

:func:`render_index` builds the page from the batch's per-recording table
(:func:`pipeline.batch.run_batch`'s return value) and the result folders it
names; :func:`write_index` writes it as ``DIR/index.html``. The page holds

* one table of every recording: its waves, per branch, per verdict class,
  its warnings and a link to its own ``report.html``;
* every wave of every recording on one existence diagram
  (:func:`pipeline.figures.figure_existence`), each labelled ``k.id`` with
  ``k`` the recording's row in the table and ``id`` its wave id;
* the failed recordings with their one-line reason;
* the warnings of each recording, word for word.

Like the reports it is one self-contained file (the diagram embedded as PNG).

Examples
--------
>>> import pandas as pd
>>> table = pd.DataFrame([{"recording": "r1", "path": "/data/r1.tif", "status": "failed",
...                        "error": "r1.tif: not a TIFF file", "out_dir": None}])
>>> page = render_index(table, "/tmp/nowhere")
>>> "not a TIFF file" in page and "1 recording:" in page
True
"""
from __future__ import annotations

import html
import json
import math
import os
from collections import Counter
from pathlib import Path
from typing import Any

import pandas as pd

__all__ = ["INDEX_NAME", "render_index", "write_index", "recording_rows"]

#: File name of the batch index in the batch's output folder.
INDEX_NAME = "index.html"

_CLASSES = ("yes", "no", "marginal", "undecided")


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _read_result(folder: Path) -> tuple[dict, pd.DataFrame]:
    """summary.json and waves.csv of one result folder (empty when unreadable).

    The index is a view of results already written (atomically): a folder a user
    removed or edited since only loses its row's numbers, it does not stop the index.
    """
    summary: dict = {}
    waves = pd.DataFrame()
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        summary = {}
    try:
        waves = pd.read_csv(folder / "waves.csv", dtype={"branch": str, "admissible": str},
                            keep_default_na=False, na_values=[""])
    except (OSError, ValueError, pd.errors.EmptyDataError):
        waves = pd.DataFrame()
    return summary, waves


def recording_rows(table: pd.DataFrame, out_dir: "str | os.PathLike[str]") -> list[dict]:
    """One plain dict per recording of a batch table, with what its result folder says.

    Keys: ``k`` (row number from 1), ``recording``, ``path``, ``status``, ``error``,
    ``report`` (path of its report.html relative to ``out_dir``, or None),
    ``n_waves``, ``n_plus``, ``n_minus``, ``verdicts`` (class -> count),
    ``warnings`` (list of str), ``nu``, ``sigma_r_over_g``, ``waves`` (DataFrame).
    """
    out = Path(os.path.abspath(os.fspath(out_dir)))
    rows = []
    for k, r in enumerate(table.to_dict("records"), start=1):
        row = {"k": k, "recording": r.get("recording"), "path": r.get("path"), "status": r.get("status"),
               "error": r.get("error"), "report": None, "n_waves": None, "n_plus": None, "n_minus": None,
               "verdicts": {c: None for c in _CLASSES}, "warnings": [], "nu": None, "sigma_r_over_g": None,
               "waves": pd.DataFrame()}
        folder = r.get("out_dir")
        if r.get("status") == "ok" and isinstance(folder, str) and folder:
            folder_p = Path(folder)
            summary, waves = _read_result(folder_p)
            counts, theory = summary.get("counts", {}), summary.get("theory", {})
            row.update(n_waves=counts.get("n_waves", r.get("n_waves")), n_plus=counts.get("n_plus"),
                       n_minus=counts.get("n_minus"), warnings=list(summary.get("warnings") or []),
                       nu=theory.get("nu"), sigma_r_over_g=theory.get("sigma_r_over_g"), waves=waves)
            if "admissible" in waves:
                got = Counter(str(v) for v in waves["admissible"])
                row["verdicts"] = {c: int(got.get(c, 0)) for c in _CLASSES}
            if (folder_p / "report.html").is_file():
                row["report"] = os.path.relpath(folder_p / "report.html", out).replace(os.sep, "/")
        rows.append(row)
    return rows


def _existence_png(rows: list[dict]) -> tuple[bytes, str]:
    """The existence diagram of every wave (PNG) and a sentence on the ν, σr/G it is drawn at."""
    from .figures import figure_existence, to_png

    parts = []
    for row in rows:
        w = row["waves"]
        if len(w):
            w = w.copy()
            w["wave_id"] = [f"{row['k']}.{i}" for i in w["wave_id"]]
            parts.append(w)
    waves = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    # one diagram has one ν and σr/G: the most common among the recordings
    pairs = Counter((row["nu"], row["sigma_r_over_g"]) for row in rows if row["nu"] is not None)
    (nu, sigma), _n = pairs.most_common(1)[0] if pairs else ((0.46, 0.0), 0)
    sigma = 0.0 if sigma is None else sigma
    note = f"Drawn at ν = {nu:g}, σr/G = {sigma:g}"
    if len(pairs) > 1:
        others = ", ".join(f"ν = {a:g}, σr/G = {b or 0:g}" for (a, b), _ in pairs.most_common()[1:])
        note += f" (the most common; other recordings used {others}: their verdicts are in their own reports)"
    return to_png(figure_existence(waves, nu=float(nu), sigma_r_over_g=float(sigma))), note + "."


def _count(v: Any) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else str(int(v))


def render_index(table: pd.DataFrame, out_dir: "str | os.PathLike[str]", *, title: str = "detwave batch") -> str:
    """The batch index page (HTML text) of a batch table and its output folder.

    Parameters
    ----------
    table : DataFrame
        One row per recording: ``recording, path, status, error, out_dir``
        (as :func:`pipeline.batch.run_batch` returns it).
    out_dir : path
        The batch's output folder: links are relative to it.
    title : str
        The page's heading.
    """
    from .report import figure_html, html_table, render_page

    rows = recording_rows(table, out_dir)
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    n_waves = sum(r["n_waves"] or 0 for r in ok)
    total = {c: sum(r["verdicts"][c] or 0 for r in ok) for c in _CLASSES}
    head = (f"<p>{_e(_plural(len(rows), 'recording'))}: {len(ok)} analysed, {len(failed)} failed; "
            f"{_e(_plural(n_waves, 'wave'))}: {total['yes']} admitted by the theory, {total['no']} not admitted, "
            f"{total['marginal']} marginal, {total['undecided']} undecided.</p>")
    body = []
    for r in rows:
        name = _e(r["recording"])
        link = f'<a href="{_e(r["report"])}">{name}</a>' if r["report"] else name
        v = r["verdicts"]
        body.append([r["k"], link, r["status"], _count(r["n_waves"]), _count(r["n_plus"]), _count(r["n_minus"]),
                     _count(v["yes"]), _count(v["no"]), _count(v["marginal"]), _count(v["undecided"]),
                     len(r["warnings"]) if r["status"] == "ok" else "–"])
    sections = [("Recordings", head + html_table(
        ["#", "recording", "status", "waves", "+", "−", "admitted", "not admitted", "marginal", "undecided",
         "warnings"], body, left=(1, 2), raw=(1,)) +
        "<p>Each name links to the recording's own report. Verdict classes as in the reports: admitted when "
        "the theory admits the wave at 95 % confidence, marginal when its 95 % region straddles the existence "
        "boundary, undecided without τr/G.</p>")]
    png, note = _existence_png(ok)
    cap = ("Every wave of every recording on the theory's existence diagram, labelled k.id (k: the recording's "
           f"row above, id: its wave id); colours and markers as in the reports. {note}")
    sections.append(("All waves on one existence diagram", figure_html("existence", png, "Existence diagram", cap)))
    if failed:
        sections.append((f"Failed recordings ({len(failed)})", html_table(
            ["#", "recording", "path", "reason"], [[r["k"], r["recording"], r["path"], r["error"] or "unknown"]
                                                   for r in failed], left=(1, 2), wrap=(3,))))
    warned = [(r, t) for r in ok for t in r["warnings"]]
    if warned:
        sections.append(("Warnings", "<ul>" + "".join(f"<li><b>{_e(r['recording'])}</b>: {_e(t)}</li>"
                                                      for r, t in warned) + "</ul>"))
    return render_page(title, sections, subtitle=f"{_plural(len(rows), 'recording')} given to detwave batch; "
                                                 f"all_waves.csv and batch_summary.json hold the numbers.")


def write_index(table: pd.DataFrame, out_dir: "str | os.PathLike[str]") -> Path:
    """Write ``out_dir/index.html`` (atomically) and return its path."""
    from .atomic import atomic_write_text

    path = Path(os.path.abspath(os.fspath(out_dir))) / INDEX_NAME
    atomic_write_text(path, render_index(table, out_dir))
    return path
