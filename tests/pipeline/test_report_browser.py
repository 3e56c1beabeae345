"""report.html rendered by headless Chromium: no sideways scrolling at 420 and 1400 px,
every image loaded, no console error, a figure opens at full size.

The report (from the hand-made measurement of tests/_fake_measurement.py, with
a force trace: five figures) is measured in an iframe exactly W px wide
(tests/browser_render.py). Skipped only when no Chromium is installed
(``apt-get install -y chromium``; ``.ci/run`` installs it).
"""
import pytest

import _fake_measurement as fm
from browser_render import CHROMIUM, render


pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium)")


@pytest.fixture(scope="module")
def report_html(tmp_path_factory):
    res, out = fm.analyze_with_force_trace(tmp_path_factory.mktemp("browser"))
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
