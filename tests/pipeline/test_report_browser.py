"""report.html rendered by headless Chromium: no sideways scrolling at 420 and 1400 px,
every image loaded, no console error, a figure opens at full size.

The report (from the hand-made measurement of tests/_fake_measurement.py, with
a force trace: five figures) is measured in an iframe exactly W px wide
(tests/browser_render.py). Skipped only when no Chromium is installed
(``apt-get install -y chromium``; ``.ci/run`` installs it).
"""
import numpy as np
import pytest
import tifffile

import _fake_measurement as fm
from browser_render import CHROMIUM, render

import pipeline.job as A

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium)")


@pytest.fixture(scope="module")
def report_html(tmp_path_factory):
    root = tmp_path_factory.mktemp("browser")
    rec = root / "rec.tif"
    tifffile.imwrite(rec, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    csv = root / "force.csv"
    t = np.arange(-0.02, 0.03, 1e-4)
    csv.write_text("time_s,force_n\n" + "".join(f"{a:.5f},{4.5 + 0.5 * np.sin(300 * a):.6f}\n" for a in t))
    mp = pytest.MonkeyPatch()
    mp.setattr(A, "_measure_recording", lambda r, **kw: fm.make())
    try:
        res = A.analyze(rec, pixel_size_m=fm.PX, frame_interval_s=fm.DT, v0_m_s=fm.V0, nu=fm.NU, progress=False,
                        shear_force=csv, shear_modulus_pa=0.6e6, contact_area_m2=25e-6)
        out = res.save(root / "out")
    finally:
        mp.undo()
    return (out / "report.html").read_text(encoding="utf-8")


@pytest.mark.parametrize("width", [420, 1400])
def test_report_in_chromium(report_html, width):
    r = render(report_html, width)
    page = r["page"]
    assert page["width"] == width                       # the iframe gives the page this viewport
    # no sideways scrolling of the page: wide tables scroll inside their own box
    assert page["scroll_width"] <= page["client_width"], page
    assert len(page["images"]) == 5
    for img in page["images"]:
        assert img["complete"] and img["natural"] > 100, img         # decoded
        assert 0 < img["shown"] <= width                              # fitted to the page
    assert page["errors"] == []
    # a figure opened (what a click on it does) is shown at its own size, over the page
    opened = r["opened"]
    assert opened["position"] == "fixed"
    assert opened["shown"] == pytest.approx(opened["natural"], abs=1)   # CSS px = image px at zoom 1
    assert opened["errors"] == []
