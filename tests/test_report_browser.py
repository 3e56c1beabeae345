"""report.html rendered by headless Chromium: no sideways scrolling at 420 and 1400 px,
every image loaded, no console error, a figure opens at full size.

The report (from the hand-made measurement of tests/_fake_measurement.py, with
a force trace: five figures) is put, with a small probe script, into the
``srcdoc`` of an iframe exactly W px wide, so the page sees a W px viewport
(headless Chromium's own window is at least 500 px wide). The probe hooks
``console.error`` and the error events before the page loads, measures after
``load``, then opens one figure (``location.hash``, what a click on it does)
and measures again; the parent copies the result into its DOM, which
``chromium --dump-dom`` prints. Skipped only when no Chromium is installed
(``apt-get install -y chromium``; ``.ci/run`` installs it).
"""
import html
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import tifffile

sys.path.insert(0, str(Path(__file__).parent))
import _fake_measurement as fm  # noqa: E402

import pipeline.analysis as A  # noqa: E402

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium)")

_PROBE = """<script>
(function () {
  var errors = [];
  var ce = console.error;
  console.error = function () { errors.push(Array.prototype.join.call(arguments, " ")); ce.apply(console, arguments); };
  window.addEventListener("error", function (e) {
    errors.push("error event: " + (e.message || (e.target && (e.target.tagName + " " + (e.target.src || "").slice(0, 40)))));
  }, true);
  function measure() {
    var d = document.documentElement;
    return {width: window.innerWidth, scroll_width: d.scrollWidth, client_width: d.clientWidth,
            images: Array.prototype.map.call(document.images, function (i) {
              return {complete: i.complete, natural: i.naturalWidth, shown: i.getBoundingClientRect().width}; }),
            errors: errors.slice()};
  }
  window.addEventListener("load", function () {
    setTimeout(function () {
      var r = {page: measure()};
      var fig = document.querySelector("figure[id]");
      location.hash = "#" + fig.id;
      setTimeout(function () {
        var img = fig.querySelector("img");
        r.opened = {id: fig.id, position: getComputedStyle(fig).position, shown: img.getBoundingClientRect().width,
                    natural: img.naturalWidth, errors: errors.slice()};
        window.__detwaveProbe = r;
      }, 100);
    }, 100);
  });
})();
</script>"""

_PARENT = """<!DOCTYPE html><html><head><meta charset="utf-8"></head><body style="margin:0">
<iframe id="f" style="border:0;width:{w}px;height:900px" srcdoc="{doc}"></iframe>
<script>
(function poll() {{
  var r = document.getElementById("f").contentWindow.__detwaveProbe;
  if (!r) {{ setTimeout(poll, 50); return; }}
  var pre = document.createElement("pre"); pre.id = "probe"; pre.textContent = JSON.stringify(r);
  document.body.appendChild(pre);
}})();
</script></body></html>"""


def _render(report_html: str, width: int) -> dict:
    page = report_html.replace("<head>", "<head>\n" + _PROBE, 1)
    with tempfile.TemporaryDirectory(prefix="detwave-browser-") as tmp:
        parent = Path(tmp) / "parent.html"
        parent.write_text(_PARENT.format(w=width, doc=html.escape(page, quote=True)), encoding="utf-8")
        cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-extensions",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               f"--user-data-dir={tmp}/profile", "--window-size=1500,1000", "--virtual-time-budget=10000",
               "--dump-dom", parent.as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    m = re.search(r'<pre id="probe">(.*?)</pre>', proc.stdout, re.S)
    assert m, f"the probe did not report (exit {proc.returncode}): {proc.stderr[-1500:]}"
    return json.loads(html.unescape(m.group(1)))


@pytest.fixture(scope="module")
def report_html(tmp_path_factory):
    root = tmp_path_factory.mktemp("browser")
    rec = root / "rec.tif"
    tifffile.imwrite(rec, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    csv = root / "force.csv"
    t = np.arange(-0.02, 0.03, 1e-4)
    csv.write_text("time_s,force_n\n" + "".join(f"{a:.5f},{4.5 + 0.5 * np.sin(300 * a):.6f}\n" for a in t))
    mp = pytest.MonkeyPatch()
    mp.setattr(A, "run_measurement", lambda r, **kw: fm.make())
    try:
        res = A.analyze(rec, pixel_size_m=fm.PX, frame_interval_s=fm.DT, v0_m_s=fm.V0, nu=fm.NU, progress=False,
                        shear_force=csv, shear_modulus_pa=0.6e6, contact_area_m2=25e-6)
        out = res.save(root / "out")
    finally:
        mp.undo()
    return (out / "report.html").read_text(encoding="utf-8")


@pytest.mark.parametrize("width", [420, 1400])
def test_report_in_chromium(report_html, width):
    r = _render(report_html, width)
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
