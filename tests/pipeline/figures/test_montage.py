"""pipeline.figures.montage: the outline drawn from contourpy, compared with matplotlib's
own ax.contour of the same mask."""
import numpy as np
from matplotlib.figure import Figure

from pipeline.figures.montage import outline


def test_outline_is_the_contour_of_the_mask():
    """The same 0.5 level, in the same pixel-centre coordinates, as ax.contour draws."""
    mask = np.zeros((40, 60), bool)
    mask[10:30, 5:50] = True
    mask[18:22, 20:24] = False                              # a hole: two closed lines
    fig = Figure()
    ax = fig.add_subplot()
    outline(ax, mask, "cyan")
    ours = sorted((np.round(seg, 9) for seg in ax.collections[0].get_segments()), key=lambda s: s.size)
    ref = ax.contour(mask.astype(float), levels=[0.5])
    theirs = sorted((np.round(p, 9) for p in ref.get_paths()[0].to_polygons(closed_only=False)),
                    key=lambda s: s.size)
    assert len(ours) == len(theirs) == 2
    for a, b in zip(ours, theirs):
        assert {tuple(v) for v in a} == {tuple(v) for v in b}
