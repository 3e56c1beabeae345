"""The self-contained ``report.html`` of an analysis result.

One HTML file, no external resources: figures are embedded as base64 PNG,
styles inline. Sections: verdicts in plain words, the waves table, n·Δx
against V0, the figures, the parameters with their sources, provenance.

Examples
--------
>>> html = render_page("t", [("Section", "<p>text</p>")])
>>> html.startswith("<!DOCTYPE html>")
True
"""
from __future__ import annotations

import base64
import html
import json
import math
from typing import Any, Iterable, Mapping

from . import schema
from .figures import FIGURE_CAPTIONS, FIGURES
from .figures import caption as figure_caption

__all__ = ["render_html", "render_page", "html_table", "figure_html", "FIGURE_CAPTIONS"]

_STYLE = """
*{box-sizing:border-box}
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,Helvetica,Arial,sans-serif;margin:0;color:#1b1b1b;
background:#fafafa;overflow-wrap:anywhere}
main{max-width:1180px;margin:0 auto;padding:20px 28px 60px}
h1{font-size:1.6em;margin:.3em 0 .1em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:1.6em}
.sub{color:#555;margin:0 0 1em}
.verdict{padding:10px 14px;border-radius:6px;background:#eef5ff;border-left:5px solid #3a7bd5;margin:.6em 0}
.ok{color:#19692c;font-weight:600}.no{color:#a11;font-weight:600}.und{color:#666;font-weight:600}
.mar{color:#a65d00;font-weight:600}
.warn{padding:6px 14px;border-radius:6px;background:#fff6e5;border-left:5px solid #e69500;margin:.6em 0}
table{border-collapse:collapse;font-size:.78em;margin:.5em 0;background:#fff}
th,td{border:1px solid #ddd;padding:3px 7px;text-align:right;white-space:nowrap;overflow-wrap:normal}
td.w{white-space:normal;min-width:16em;text-align:left}
th{background:#f0f0f0;position:sticky;top:0}td.l,th.l{text-align:left}
.scroll{overflow-x:auto;max-width:100%}
figure{margin:1em 0 1.6em;background:#fff;padding:8px;border:1px solid #e3e3e3;border-radius:4px}
figure img{max-width:100%;height:auto;display:block;margin:0 auto}
figure a.zoom{cursor:zoom-in}
figure a.close{display:none}
figure:target{position:fixed;top:0;left:0;right:0;bottom:0;margin:0;z-index:10;overflow:auto;border:0;
border-radius:0;padding:44px 8px 8px;background:#fff}
figure:target img{max-width:none;margin:0}
figure:target a.zoom{cursor:default}
figure:target a.close{display:block;position:fixed;top:8px;right:14px;font-size:1.05em;background:#333;color:#fff;
padding:4px 10px;border-radius:4px;text-decoration:none}
figcaption{font-size:.88em;color:#444;margin-top:.4em;max-width:60em}
code,pre{font-family:ui-monospace,Menlo,Consolas,monospace;font-size:.85em}
pre{background:#fff;border:1px solid #e3e3e3;padding:8px;overflow-x:auto;overflow-wrap:normal}
ul.v li{margin:.25em 0}
ul{padding-left:1.4em}
@media (max-width:640px){main{padding:12px 10px 40px}h1{font-size:1.3em}.verdict,.warn{padding:6px 8px}}
"""

#: CSS class and words of each verdict class (pipeline.verdict.VERDICT_CLASSES)
_VERDICT_WORDS = {"yes": ("ok", "admissible"), "no": ("no", "not admissible"), "marginal": ("mar", "marginal"),
                  "undecided": ("und", "undecided")}


def _pm(v: Any, e: Any) -> str:
    """"value ± error" (the value alone when the error is unknown)."""
    if isinstance(e, (int, float)) and not isinstance(e, bool) and math.isfinite(e) and \
            isinstance(v, (int, float)) and math.isfinite(v):
        return f"{_fmt(float(v))} ± {float(e):.2g}"
    return _fmt(v)


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "–"
        return f"{v:.4g}"
    try:
        import numpy as np

        if isinstance(v, np.bool_):
            return "yes" if v else "no"
        if isinstance(v, np.floating):
            return _fmt(float(v))
    except ImportError:  # pragma: no cover
        pass
    return str(v)


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def html_table(headers: Iterable[str], rows: Iterable[Iterable[Any]], left: Iterable[int] = (0,),
               wrap: Iterable[int] = (), raw: Iterable[int] = ()) -> str:
    """A table inside a box that scrolls sideways (the page itself never does).

    Cells are escaped text (numbers formatted to 4 digits); the ``wrap`` columns
    (long text) break into lines, the ``raw`` columns are trusted HTML (links).

    Examples
    --------
    >>> '<td class="l">a&amp;b</td>' in html_table(["x"], [["a&b"]])
    True
    """
    left, wrap, raw = set(left), set(wrap), set(raw)

    def cls(i: int) -> str:
        return "w" if i in wrap else ("l" if i in left else "")

    head = "".join(f'<th class="{"l" if i in left or i in wrap else ""}">{_e(h)}</th>' for i, h in enumerate(headers))
    body = []
    for row in rows:
        cells = "".join(f'<td class="{cls(i)}">{v if i in raw else _e(_fmt(v))}</td>' for i, v in enumerate(row))
        body.append(f"<tr>{cells}</tr>")
    return f'<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table></div>'


_table = html_table


def _slug(text: str) -> str:
    return "sec-" + "".join(ch if ch.isalnum() else "-" for ch in text.lower()).strip("-")[:40]


def render_page(title: str, sections: Iterable[tuple[str, str]], subtitle: str = "") -> str:
    """A complete HTML page from (heading, html body) sections."""
    parts = [f'<h2 id="{_e(_slug(h))}">{_e(h)}</h2>\n{body}' for h, body in sections]
    sub = f'<p class="sub">{_e(subtitle)}</p>' if subtitle else ""
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        f"<title>{_e(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n<main>\n"
        f"<h1>{_e(title)}</h1>\n{sub}\n" + "\n".join(parts) + "\n</main>\n</body>\n</html>\n"
    )


def figure_html(name: str, png: bytes, title: str, caption: str | None = None) -> str:
    """One embedded PNG figure with its caption (default: the registry's, :func:`pipeline.figures.caption`);
    a click on it shows it at full size over the page (CSS ``:target``, no script).

    Examples
    --------
    >>> '<figcaption><b>Existence.</b> One panel per branch' in figure_html("existence", b"png", "Existence")
    True
    """
    b64 = base64.b64encode(png).decode("ascii")
    cap = figure_caption(name) if caption is None else caption
    fid = f"fig-{_e(name)}"
    return (f'<span id="at-{fid}"></span><figure id="{fid}"><a class="close" href="#at-{fid}">close ✕</a>'
            f'<a class="zoom" href="#{fid}" title="full size"><img alt="{_e(title)}" '
            f'src="data:image/png;base64,{b64}"></a>'
            f"<figcaption><b>{_e(title)}.</b> {_e(cap)}</figcaption></figure>")


def _hz(value: Any, stderr: Any) -> str:
    """A frequency with its error, or "none" (no wave of that branch)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return _pm(value, stderr) + " Hz"
    return "none"


def _verdicts_section(s: Mapping[str, Any]) -> str:
    """The overall sentence, the warnings to check, each wave's verdict and the V0 used."""
    th = s.get("theory", {})
    rec = s.get("recording", {})
    items = []
    for v in th.get("verdicts", []):
        cls, word = _VERDICT_WORDS.get(v.get("admissible"), ("und", "undecided"))
        items.append(f'<li><span class="{cls}">{word}</span> — {_e(v.get("text", ""))}</li>')
    out = ""
    if rec.get("description"):
        out += f'<p class="sub">{_e(rec["description"])}</p>'
    out += f'<div class="verdict">{_e(th.get("overall", ""))}</div>'
    warned = s.get("warnings") or []
    if warned:
        out += ('<div class="warn"><b>Check:</b><ul>' + "".join(f"<li>{_e(t)}</li>" for t in warned)
                + "</ul></div>")
    if items:
        out += f'<ul class="v">{"".join(items)}</ul>'
    v0 = s.get("v0", {})
    out += (f"<p>V0 used: {_e(_pm(v0.get('used_m_s'), v0.get('used_stderr_m_s')))} m/s "
            f"({_e(v0.get('used_source'))}); given: {_e(_fmt(v0.get('given_m_s')))} m/s; from the "
            f"texture drift: {_e(_pm(v0.get('measured_m_s'), v0.get('measured_stderr_m_s')))} m/s; "
            f"from the waves (Σ n·Δx): {_e(_pm(v0.get('from_n_dx_m_s'), v0.get('from_n_dx_stderr_m_s')))}"
            f" m/s. ν = {_e(_fmt(th.get('nu')))}, σr/G = {_e(_fmt(th.get('sigma_r_over_g')))}. "
            f"Verdicts at {_e(_fmt(100 * th.get('confidence', 0.95)))} % confidence.</p>")
    return out


def _waves_table(waves: Any) -> str:
    """The report's columns of the waves (:data:`pipeline.schema.REPORT_WAVE_COLUMNS`), a value
    beside its standard error (:attr:`pipeline.schema.Column.stderr`) when both are known."""
    cols = [schema.column("waves.csv", c) for c in schema.REPORT_WAVE_COLUMNS if c in waves.columns]

    def cell(r, c):
        v, e = r.get(c.name), r.get(c.stderr, None) if c.stderr else None
        if isinstance(e, float) and math.isfinite(e) and isinstance(v, float) and math.isfinite(v):
            return f"{_fmt(v)} ± {e:.2g}"
        return v

    rows = [[cell(r, c) for c in cols] for r in waves.to_dict("records")]
    if not rows:
        return "<p>No wave.</p>"
    left = [i for i, c in enumerate(cols) if c.name in ("branch", "tau_source")]
    return _table([c.label for c in cols], rows, left=left)


def _columns_doc(waves: Any) -> str:
    """Every column of waves.csv in its order with its meaning (:mod:`pipeline.schema`), then any
    schema column the table lacks (none in a full result)."""
    docs = schema.meanings("waves.csv")
    names = list(waves.columns) + [k for k in docs if k not in waves.columns]
    return ("<details><summary>The columns of <code>waves.csv</code></summary>"
            + _table(["column", "meaning"], [[k, docs.get(k, "")] for k in names], left=(0,), wrap=(1,))
            + "</details>")


def _files_doc() -> str:
    """The columns of the other tables of the result folder, with unit and meaning (:mod:`pipeline.schema`)."""
    out = []
    for file, cols in schema.FILES.items():
        if file != "waves.csv":
            out.append(f"<details><summary>The columns of <code>{_e(file)}</code></summary>"
                       + _table(["column", "unit", "meaning"], [[c.name, c.unit, c.meaning] for c in cols],
                                left=(0, 1), wrap=(2,))
                       + "</details>")
    return "".join(out)


def _waves_section(s: Mapping[str, Any], waves: Any) -> str:
    """Counts and frequencies per branch, the waves table and the meanings of every column of the
    result folder's tables."""
    counts = s.get("counts", {})
    freq = s.get("frequency_hz", {})
    fq = s.get("frequency", {})
    n_text = {b: _hz(freq.get(b), (fq.get(b) or {}).get("stderr_hz")) for b in ("+", "-")}
    n_w = counts.get("n_waves", 0)
    head = (f"<p>{_e(n_w)} wave{'' if n_w == 1 else 's'}: {_e(counts.get('n_plus', 0))} Schallamach (+), "
            f"{_e(counts.get('n_minus', 0))} separation (−). Frequency n+ = {_e(n_text['+'])}, "
            f"n− = {_e(n_text['-'])}. All columns are in <code>waves.csv</code>.</p>")
    return head + _waves_table(waves) + _columns_doc(waves) + _files_doc()


def _balance_section(s: Mapping[str, Any]) -> str | None:
    """n·Δx against V0 per branch (None without a branch)."""
    bal = s.get("n_dx_vs_v0", {})
    if not bal:
        return None
    um = lambda v: None if v is None else 1e6 * v  # noqa: E731
    brow = [[b, _pm(d.get("frequency_hz"), d.get("stderr_hz")), _pm(um(d.get("mean_dx_m")), um(d.get("mean_dx_stderr_m"))),
             _pm(d.get("n_dx_m_s"), d.get("n_dx_m_s_stderr")), d.get("v0_m_s"),
             _pm(d.get("n_dx_over_v0"), d.get("n_dx_over_v0_stderr"))] for b, d in bal.items()]
    return ("<p>Each wave slips the interface by Δx, so waves at frequency n carry the sliding "
            "speed when n·Δx = V0.</p>" +
            _table(["branch", "n (Hz)", "mean Δx (µm)", "n·Δx (m/s)", "V0 (m/s)", "n·Δx / V0"], brow))


def _figures_section(result: Any, pngs: Mapping[str, bytes]) -> str:
    """Every figure with its title and caption from the registry (:data:`pipeline.figures.FIGURES`)."""
    figs = "".join(figure_html(name, png, FIGURES[name].title if name in FIGURES else name,
                               figure_caption(name, result)) for name, png in pngs.items())
    return figs or "<p>No figure.</p>"


def _parameters_section(s: Mapping[str, Any]) -> str:
    """Each parameter with its value, SI unit, source, flag and recording.toml key; the camera's own."""
    prow = []
    for name, p in s.get("parameters", {}).items():
        prow.append([name, p.get("value"), p.get("unit"), p.get("source") or "not given", p.get("flag") or "",
                     p.get("config_key") or ""])
    for key, value in ((s.get("recording") or {}).get("camera") or {}).items():  # informational
        if key != "read_from":
            prow.append([f"camera: {key}", value, "", "camera", "", ""])
    return _table(["parameter", "value", "unit (SI)", "source", "flag", "recording.toml key"], prow,
                  left=(0, 2, 3, 4, 5))


def _recording_section(s: Mapping[str, Any]) -> str:
    rec = s.get("recording", {})
    rec_rows = [[k, rec.get(k)] for k in ("path", "format", "n_frames", "shape", "dtype", "duration_s",
                                          "pixel_size_m", "frame_interval_s", "bit_depth", "has_timestamps",
                                          "dropped_frames")]
    return _table(["", "value"], rec_rows, left=(0, 1))


def _provenance_section(s: Mapping[str, Any]) -> str:
    """Software versions, the input's identity and the run (timings, workers) as JSON."""
    from .jsonable import to_jsonable

    prov = s.get("provenance", {})
    run = s.get("run", {})
    soft = prov.get("software", {})
    return (_table(["software", "version"], [[k, v] for k, v in soft.items()], left=(0, 1)) +
            "<p>Input identity:</p><pre>" + _e(json.dumps(to_jsonable(prov.get("input", {})), indent=1)) +
            "</pre><p>Run:</p><pre>" + _e(json.dumps(to_jsonable(run), indent=1, ensure_ascii=False)) +
            "</pre>")


def render_html(result: Any, pngs: Mapping[str, bytes]) -> str:
    """The report of an analysis result with its figures as PNG bytes.

    Parameters
    ----------
    result : pipeline.job.Result
        Read through ``summary``, ``waves`` and (for the captions) ``measurement`` only.
    pngs : mapping name -> bytes
        The figures in report order.

    Returns
    -------
    str
        One self-contained HTML page (:func:`render_page`).

    Examples
    --------
    >>> import pandas as pd, types
    >>> r = types.SimpleNamespace(summary={"recording": {"path": "/data/run_3"}}, waves=pd.DataFrame())
    >>> page = render_html(r, {})
    >>> "detwave report — run_3" in page, "No wave." in page
    (True, True)
    """
    s = result.summary
    balance = _balance_section(s)
    sections = [("Verdicts", _verdicts_section(s)), ("Waves", _waves_section(s, result.waves)),
                *([("Unit slip balance n·Δx against V0", balance)] if balance is not None else []),
                ("Figures", _figures_section(result, pngs)),
                ("Parameters and where they came from", _parameters_section(s)),
                ("Recording", _recording_section(s)), ("Provenance", _provenance_section(s))]
    name = str(s.get("recording", {}).get("path", "")).rstrip("/").split("/")[-1] or "recording"
    return render_page(f"detwave report — {name}", sections,
                       subtitle="Detachment waves measured in the recording and checked against the elastodynamic "
                                "theory (Ansari & Viswanathan).")
