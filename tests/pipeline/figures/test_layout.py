"""No figure of the report has a clipped title: every title, axis label and legend of
every figure lies inside the figure's canvas, for 1, 3 and 12 waves.

Measured with matplotlib's own renderer (the text's drawn extent in pixels
against the canvas size), so the check does not depend on reading the PNG.
"""

import numpy as np
import pytest
import tifffile
from matplotlib.backends.backend_agg import FigureCanvasAgg

import _fake_measurement as fm

import pipeline.job as A


def _texts(fig):
    """Texts that must be whole: figure texts, axes titles and labels, legends (not data labels,
    which are clipped to their axes on purpose)."""
    out = [t for t in fig.texts]
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison:
            continue
        out += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label]
        if ax.get_legend() is not None:
            out.append(ax.get_legend())
    return [t for t in out if t.get_visible() and (not hasattr(t, "get_text") or t.get_text())]


def _result(tmp_path, truth):
    rec = tmp_path / "rec.tif"
    tifffile.imwrite(rec, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    csv = tmp_path / "force.csv"
    t = np.arange(-0.02, 0.03, 1e-4)
    csv.write_text("time_s,force_n\n" + "".join(f"{a:.5f},{4.5 + 0.5 * np.sin(300 * a):.6f}\n" for a in t))
    mp = pytest.MonkeyPatch()
    mp.setattr(A, "_measure_recording", lambda r, **kw: fm.make(truth=truth))
    try:
        return A.analyze(rec, pixel_size_m=fm.PX, frame_interval_s=fm.DT, v0_m_s=fm.V0, nu=fm.NU, progress=False,
                         shear_force=csv, shear_modulus_pa=0.6e6, contact_area_m2=25e-6)
    finally:
        mp.undo()


def _many(n):
    # n '+' waves like the first of the truth, spaced in time
    wid, br, c, dx, tau, tm = fm.TRUTH[0]
    return [(k, br, c, dx, tau, 0.002 + 0.0015 * k) for k in range(n)]


@pytest.mark.parametrize("truth", [fm.TRUTH[:1], fm.TRUTH, _many(12)], ids=["1 wave", "3 waves", "12 waves"])
def test_no_text_leaves_the_canvas(tmp_path, truth):
    res = _result(tmp_path, truth)
    for name in res.figures:
        fig = res.figures[name]
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        renderer = canvas.get_renderer()
        w, h = canvas.get_width_height()
        for t in _texts(fig):
            bb = t.get_window_extent(renderer)
            # 1 px: antialiasing at the border
            assert bb.x0 >= -1 and bb.y0 >= -1 and bb.x1 <= w + 1 and bb.y1 <= h + 1, \
                (name, getattr(t, "get_text", lambda: "legend")(), bb.bounds, (w, h))
