#!/usr/bin/env python
"""Open a detwave ``report.html`` in headless Chromium and save a screenshot.

Usage::

    python scripts/screenshot_report.py results/plus_wave/report.html [-o shot.png]
    python scripts/screenshot_report.py --analyze sample_data/plus_wave -o shot.png

With ``--analyze RECORDING`` the recording is analysed first (into a temporary
folder) and its report is shot. Chromium comes from the system packages
(Debian: ``apt-get install chromium``); it runs fully offline with a throw-away
profile. The script checks that the screenshot is a PNG of the requested size
with more than a blank page in it and prints its path; it exits 1 otherwise.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "chrome")


def find_chromium() -> str | None:
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(html: Path, png: Path, width: int = 1280, height: int = 2400, timeout: float = 120.0) -> Path:
    """Render ``html`` with headless Chromium into ``png``; returns ``png``."""
    exe = find_chromium()
    if exe is None:
        raise SystemExit("chromium not found: apt-get update && apt-get install -y chromium")
    html = html.resolve()
    png = png.resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="detwave-chromium-") as profile:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--hide-scrollbars", f"--user-data-dir={profile}", f"--screenshot={png}",
               f"--window-size={width},{height}", html.as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0 or not png.is_file():
        raise SystemExit(f"chromium failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return png


def check_png(png: Path, width: int, height: int) -> dict:
    """Size and content of the screenshot: not blank, the expected size."""
    import numpy as np
    from matplotlib import image

    img = image.imread(png)
    h, w = img.shape[:2]
    grey = img[..., :3].mean(axis=2) if img.ndim == 3 else img
    # rows with something drawn (not the uniform page background)
    busy = float(np.mean(grey.std(axis=1) > 0.02))
    info = {"width": w, "height": h, "busy_row_fraction": round(busy, 3), "distinct_levels": int(len(np.unique((grey * 255).astype(int))))}
    if (w, h) != (width, height) or busy < 0.2 or info["distinct_levels"] < 50:
        raise SystemExit(f"screenshot {png} looks wrong: {info}")
    return info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", nargs="?", help="report.html to shoot")
    ap.add_argument("--analyze", metavar="RECORDING", help="analyse this recording first and shoot its report")
    ap.add_argument("-o", "--output", default="report_screenshot.png", help="PNG to write")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=2400)
    args = ap.parse_args(argv)
    if bool(args.report) == bool(args.analyze):
        ap.error("give either a report.html or --analyze RECORDING")
    with tempfile.TemporaryDirectory(prefix="detwave-report-") as tmp:
        if args.analyze:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
            from pipeline import analyze

            result = analyze(args.analyze, progress=False)
            out = result.save(Path(tmp) / "result")
            report = out / "report.html"
        else:
            report = Path(args.report)
            if not report.is_file():
                ap.error(f"{report}: not found")
        png = screenshot(report, Path(args.output), args.width, args.height)
        info = check_png(png, args.width, args.height)
    print(f"{png}  {info}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
