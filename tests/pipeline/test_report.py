"""report.html: one self-contained file, every embedded figure decodes.

The report is built from the hand-made measurement of tests/_fake_measurement.py
(plus a force trace), parsed with the standard library's HTML parser, and each
``data:image/png;base64`` image decoded with matplotlib's PNG reader. The real
browser check is scripts/screenshot_report.py (headless Chromium).
"""
import base64
import html
import io
import re
from html.parser import HTMLParser

import numpy as np
import pytest
import tifffile
from matplotlib import image as mpimg

import _fake_measurement as fm

import pipeline.analysis as A
from pipeline.report import render_page


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.links, self.tags, self.text = [], [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        if tag == "img":
            self.imgs.append(a)
        for key in ("src", "href"):
            if key in a and tag != "img":
                self.links.append(a[key])
        if tag in ("script", "link", "iframe"):
            self.links.append(f"<{tag}>")

    def handle_data(self, data):
        self.text.append(data)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    res, out = fm.analyze_with_force_trace(tmp_path_factory.mktemp("rep"))
    return res, (out / "report.html").read_text(encoding="utf-8")


def test_every_embedded_image_decodes(report):
    res, html = report
    p = _Collect()
    p.feed(html)
    assert len(p.imgs) == len(res.figures) == 5          # montage, space-time, existence, slip, force
    for img in p.imgs:
        src = img["src"]
        assert src.startswith("data:image/png;base64,")
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        arr = mpimg.imread(io.BytesIO(data), format="png")
        assert arr.ndim == 3 and arr.shape[0] > 100 and arr.shape[1] > 100
        assert arr[..., :3].std() > 0.01                  # not a blank image
        assert img.get("alt")


def test_self_contained_and_says_the_verdicts(report):
    res, html = report
    p = _Collect()
    p.feed(html)
    # no scripts, stylesheets or links to fetch: only links to places in the page (a figure opened full size)
    ids = set(re.findall(r'id="([^"]+)"', html))
    assert p.links and all(link.startswith("#") and link[1:] in ids for link in p.links), p.links
    assert "http://" not in html and "https://" not in html
    text = " ".join(p.text)
    for v in res.summary["theory"]["verdicts"]:
        assert v["text"] in text
    assert "NOT admitted" in text and "admitted by the theory" in text
    # waves table: one row per wave; parameter table names the sources
    assert p.tags.count("tr") >= len(res.waves) + 1
    for src in ("argument", "default"):
        assert src in text
    assert res.summary["provenance"]["software"]["numpy"] in text


def test_render_page_escapes():
    html = render_page("<b>x</b>", [("a & b", "<p>ok</p>")])
    assert "&lt;b&gt;x&lt;/b&gt;" in html and "a &amp; b" in html and "<p>ok</p>" in html


def test_decimate_rows_keeps_the_darkest_value_of_each_bin():
    """Compared with a direct reshape-and-min of the same data (an independent route)."""
    import numpy as np
    from pipeline.figures import decimate_rows

    rng = np.random.default_rng(0)
    a = rng.random((4500, 9)).astype(np.float32)
    a[1234, 4] = -5.0                               # one dark frame: a band must survive
    d = decimate_rows(a, 2000)
    k = 3                                           # smallest factor giving <= 2000 rows
    full = a[: (a.shape[0] // k) * k].reshape(-1, k, 9).min(axis=1)
    assert d.shape == (1500, 9) and d.dtype == np.float32
    np.testing.assert_array_equal(d, full)
    assert d.min() == -5.0
    small = a[:100]
    np.testing.assert_array_equal(decimate_rows(small, 2000), small)


def test_every_waves_csv_column_is_documented(report):
    """Each column of waves.csv has a meaning in summary["columns"] and in the report's table."""
    res, html = report
    docs = res.summary["columns"]
    cols = res.waves_csv().splitlines()[0].split(",")
    assert [c for c in cols if not docs.get(c)] == []
    table = html[html.index("The columns of <code>waves.csv</code>"):]
    for c in cols:
        assert f'<td class="l">{c}</td><td class="w">' in table, c


def test_wording_one_wave_and_no_minus_branch(tmp_path):
    """One '+' wave: "1 wave" (not "1 waves"), and n− is "none" (not "– Hz" or "nan Hz")."""
    rec = tmp_path / "rec.tif"
    tifffile.imwrite(rec, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    mp = pytest.MonkeyPatch()
    mp.setattr(A, "run_measurement", lambda r, **kw: fm.make(truth=fm.TRUTH[:1]))
    try:
        res = A.analyze(rec, pixel_size_m=fm.PX, frame_interval_s=fm.DT, v0_m_s=fm.V0, nu=fm.NU, progress=False)
    finally:
        mp.undo()
    p = _Collect()
    p.feed(res.report_html())
    text = " ".join(p.text)
    assert "1 wave:" in text and "1 waves" not in text
    assert "n− = none" in text and "– Hz" not in text and "nan Hz" not in text


def test_spacetime_caption_names_marker_traces_only_when_drawn(report):
    """The fake measurement's particle sits on line P1 (row h/4): traces are drawn and named;
    without particles the caption and the figure's title do not speak of them."""
    from pipeline.figures import caption, figure_spacetime, spacetime_shows_traces

    res, html = report
    assert spacetime_shows_traces(res.measurement)
    assert "yellow" in caption("spacetime", res) and "yellow" in html
    m = fm.make()
    m.tracks = m.tracks.iloc[:0]
    bare = type("R", (), {"measurement": m})()
    assert not spacetime_shows_traces(m) and "yellow" not in caption("spacetime", bare)
    fig = figure_spacetime(m, m.waves, pixel_size_m=fm.PX, frame_times_s=np.arange(20) * fm.DT)
    assert "yellow" not in fig.get_suptitle()
    fig = figure_spacetime(res.measurement, m.waves, pixel_size_m=fm.PX, frame_times_s=np.arange(20) * fm.DT)
    assert "marker traces yellow" in fig.get_suptitle()


def test_captions_do_not_repeat_their_titles(report):
    """A caption adds to its bold title: it does not start by saying the title again."""
    import html as h

    from pipeline.job import FIGURE_NAMES

    _res, page = report
    caps = re.findall(r"<figcaption><b>(.*?)\.</b> (.*?)</figcaption>", page)
    assert len(caps) == 5
    for title, cap in caps:
        title, cap = h.unescape(title), h.unescape(cap)
        first = " ".join(cap.split()[:3]).lower()
        assert first not in title.lower(), (title, cap)
    assert len({c for _, c in caps}) == len(caps)           # no caption twice
    assert set(FIGURE_NAMES) >= {m for m in re.findall(r'<figure id="fig-([a-z_]+)"', page)}


def test_titles_and_captions_come_from_the_figure_registry(report, monkeypatch):
    """A figure's title and caption are written once, in pipeline.figures.FIGURES: a changed
    entry changes the report (the spacetime caption still gains its traces sentence)."""
    import dataclasses

    from pipeline import figures, report as R

    res, _ = report
    for name in ("existence", "spacetime"):
        spec = figures.FIGURES[name]
        monkeypatch.setitem(figures.FIGURES, name, dataclasses.replace(spec, title=f"T-{name}", caption=f"C-{name}."))
    page = R.render_html(res, {"existence": b"x", "spacetime": b"y"})
    assert "<b>T-existence.</b> C-existence.</figcaption>" in page
    assert "<b>T-spacetime.</b> C-spacetime. Marker/dirt particle traces" in page


def test_every_column_of_every_table_is_explained(report):
    """Each column pipeline.schema lists, of waves.csv and the other tables, has a row in the
    report with its meaning (the schema is the one place they are written)."""
    from pipeline import schema

    _, page = report
    for file, cols in schema.FILES.items():
        assert f"The columns of <code>{file}</code>" in page
        for c in cols:
            meaning = html.escape(c.meaning, quote=True)
            assert f'<td class="l">{c.name}</td>' in page and meaning in page, (file, c.name)
