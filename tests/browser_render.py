"""Headless Chromium's view of an HTML page at a given viewport width, for the browser
tests of report.html and of the batch index. Not a test module.

The page is put, with a small probe script, into the ``srcdoc`` of an iframe
exactly W px wide, so the page sees a W px viewport (headless Chromium's own
window is at least 500 px wide). The probe hooks ``console.error`` and the
error events before the page loads, measures after ``load``, then opens one
figure (``location.hash``, what a click on it does) and measures again; the
parent copies the result into its DOM, which ``chromium --dump-dom`` prints.
"""
import html
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

#: the Chromium found on PATH (None: the browser tests are skipped)
CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)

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


def render(report_html: str, width: int) -> dict:
    """The probe's measurements of ``report_html`` at ``width`` px: ``page`` and ``opened``."""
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
