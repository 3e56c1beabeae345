"""index.html of a batch (pipeline.batch_index).

Two result folders are made by the real job (analyze + save) from the hand-made
measurement of tests/_fake_measurement.py (1 wave and 3 waves), plus one failed
recording; the index's numbers are compared with each folder's own
waves.csv and summary.json, read independently here. A last test runs
``run_batch`` on a real LocalCluster (one synthetic recording, one broken file)
to check that the batch writes the index.
"""
import base64
import io
import json
import re
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tifffile

sys.path.insert(0, str(Path(__file__).parent))
import _fake_measurement as fm  # noqa: E402

import pipeline.job as A  # noqa: E402
from pipeline import batch_index as B  # noqa: E402


class _Rows(HTMLParser):
    """The cells of every table, with the links of each cell."""

    def __init__(self):
        super().__init__()
        self.tables, self.imgs, self._cell, self._links = [], [], None, []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell, self._links = [], []
        elif tag == "a" and self._cell is not None:
            self._links.append(a.get("href"))
        elif tag == "img":
            self.imgs.append(a)

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.tables[-1][-1].append(("".join(self._cell).strip(), list(self._links)))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    out = tmp_path_factory.mktemp("batch")
    rows = []
    for name, truth in (("one", fm.TRUTH[:1]), ("three", fm.TRUTH)):
        rec = out.parent / f"{out.name}-{name}.tif"
        tifffile.imwrite(rec, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
        mp = pytest.MonkeyPatch()
        mp.setattr(A, "_measure_recording", lambda r, truth=truth, **kw: fm.make(truth=truth))
        try:
            res = A.analyze(rec, pixel_size_m=fm.PX, frame_interval_s=fm.DT, v0_m_s=fm.V0, nu=fm.NU, progress=False)
            res.save(out / name)
        finally:
            mp.undo()
        rows.append({"recording": name, "path": str(rec), "status": "ok", "error": None,
                     "n_waves": len(res.waves), "out_dir": str(out / name)})
    rows.append({"recording": "broken", "path": "/data/broken.tif", "status": "failed",
                 "error": "/data/broken.tif: not a TIFF file (no TIFF header)", "n_waves": None, "out_dir": None})
    table = pd.DataFrame(rows)
    seen = {}
    import pipeline.figures as F

    real = F.figure_existence

    def spy(waves, **kw):
        seen["waves"], seen["kw"] = waves.copy(), kw
        return real(waves, **kw)

    mp = pytest.MonkeyPatch()
    mp.setattr(F, "figure_existence", spy)
    try:
        path = B.write_index(table, out)
    finally:
        mp.undo()
    return out, table, path, seen


def test_one_row_per_recording_with_its_own_numbers(batch):
    out, table, path, _ = batch
    assert path == out / "index.html"
    p = _Rows()
    p.feed(path.read_text(encoding="utf-8"))
    head, *body = p.tables[0]
    names = [c for c, _ in head]
    assert names[:6] == ["#", "recording", "status", "waves", "+", "−"]
    assert len(body) == len(table)
    for row, rec in zip(body, table.to_dict("records")):
        cell = {n: c for n, c in zip(names, row)}
        assert cell["recording"][0] == rec["recording"]
        if rec["status"] != "ok":
            assert cell["status"][0] == "failed" and cell["recording"][1] == [] and cell["waves"][0] == "–"
            continue
        folder = Path(rec["out_dir"])
        # the link leads to the recording's report
        (href,) = cell["recording"][1]
        assert (out / href).resolve() == (folder / "report.html").resolve()
        # counts read here from the folder's own files
        waves = pd.read_csv(folder / "waves.csv", keep_default_na=False)
        summary = json.loads((folder / "summary.json").read_text())
        assert int(cell["waves"][0]) == len(waves)
        assert int(cell["+"][0]) == int((waves["branch"] == "+").sum())
        assert int(cell["−"][0]) == int((waves["branch"] == "-").sum())
        for col, cls in (("admitted", "yes"), ("not admitted", "no"), ("marginal", "marginal"),
                         ("undecided", "undecided")):
            assert int(cell[col][0]) == int((waves["admissible"] == cls).sum()), col
        assert int(cell["warnings"][0]) == len(summary["warnings"])


def test_all_waves_on_one_existence_diagram(batch):
    _out, _table, path, seen = batch
    # 1 + 3 waves, labelled k.id by their recording's row
    assert sorted(seen["waves"]["wave_id"]) == ["1.0", "2.0", "2.1", "2.2"]
    assert seen["kw"] == {"nu": fm.NU, "sigma_r_over_g": 0.0}
    p = _Rows()
    p.feed(path.read_text(encoding="utf-8"))
    (img,) = p.imgs
    from matplotlib import image as mpimg

    arr = mpimg.imread(io.BytesIO(base64.b64decode(img["src"].split(",", 1)[1])), format="png")
    assert arr.shape[0] > 100 and arr[..., :3].std() > 0.01


def test_failed_recordings_with_their_reason(batch):
    _out, _table, path, _ = batch
    text = path.read_text(encoding="utf-8")
    assert "Failed recordings (1)" in text
    p = _Rows()
    p.feed(text)
    failed = p.tables[-1]
    assert [c for c, _ in failed[1]] == ["3", "broken", "/data/broken.tif",
                                         "/data/broken.tif: not a TIFF file (no TIFF header)"]
    assert re.search(r"3 recordings: 2 analysed, 1 failed; 4 waves:", text)


def test_index_in_chromium(batch):
    """Readable at 420 px like the reports (the same probe as tests/pipeline/test_report_browser.py)."""
    import browser_render as T

    if T.CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install -y chromium)")
    r = T.render(batch[2].read_text(encoding="utf-8"), 420)
    assert r["page"]["scroll_width"] <= r["page"]["client_width"] and r["page"]["errors"] == []
    assert all(i["complete"] and i["natural"] > 100 for i in r["page"]["images"])


def test_run_batch_writes_the_index(tmp_path):
    distributed = pytest.importorskip("distributed")    # the 'dask' extra (part of 'test')
    from pipeline import synth
    from pipeline.batch import run_batch

    cfg = synth.SynthConfig(width=160, height=48, n_frames=60, pixel_size_m=2.8e-6, frame_interval_s=2e-4,
                            n_waves=1, wave_branch="+", seed=1)
    synth.write(cfg, tmp_path / "plus", fmt="tiff", prefix="plus")
    bad = tmp_path / "bad.tif"
    bad.write_text("not a TIFF\n")
    lc = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=":0")     # any free port: 8787 may be taken
    try:
        with distributed.Client(lc) as client:
            table = run_batch([tmp_path / "plus" / "plus.tif", bad], tmp_path / "out", scheduler=client,
                              progress=False)
    finally:
        lc.close()
    text = (tmp_path / "out" / "index.html").read_text(encoding="utf-8")
    assert list(table["status"]) == ["ok", "failed"]
    assert 'href="plus/report.html"' in text and "Failed recordings (1)" in text
    assert table.loc[1, "error"] in text.replace("&#x27;", "'").replace("&quot;", '"')
