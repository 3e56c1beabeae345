"""theory.figures: each figure builds, shows the data it claims, and saves as PNG."""
import numpy as np
import pytest
from matplotlib.figure import Figure

from theory import existence, figures


def _lines(fig):
    return [ln for ax in fig.axes for ln in ax.get_lines()]


def test_bif_dig_draws_the_exact_boundary():
    """The drawn '+' curve is τ_max(V0/c) = 2(V0/c)/tan(πV0/2c) (ν = 0.5 closed form)."""
    fig = figures.bif_dig()
    plus = [ln for ln in _lines(fig) if "+ branch" in str(ln.get_label())][0]
    t, v = plus.get_data()
    np.testing.assert_allclose(t, 2 * v / np.tan(np.pi * v / 2), rtol=1e-9, atol=1e-11)
    assert isinstance(fig, Figure)


def test_interface_disp_goes_from_zero_ahead_to_one_behind_on_both_branches():
    fig = figures.interface_disp()
    left, right = fig.axes[:2]
    for ax, ahead_is_right in ((left, True), (right, False)):
        x, u = ax.get_lines()[0].get_data()
        ahead = u[np.argmax(x)] if ahead_is_right else u[np.argmin(x)]
        behind = u[np.argmin(x)] if ahead_is_right else u[np.argmax(x)]
        assert ahead == 0.0 and behind == 1.0


def test_stress_figures_have_no_line_across_the_detached_zone():
    alpha = np.pi * figures.V0_OVER_C
    for fn in (figures.norm_st, figures.shear_st):
        fig = fn()
        for ln in fig.axes[0].get_lines():
            x, y = (np.asarray(z, float) for z in ln.get_data())
            if len(x) < 10:
                continue
            inside = np.abs(x * np.pi) < alpha * 0.999
            assert not np.any(np.isfinite(y[inside]))


@pytest.mark.parametrize("name", ["bifDig", "phaseDig", "velX"])
def test_save_all_writes_png(tmp_path, name):
    (path,) = figures.save_all(tmp_path, [name])
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size < 400_000


def test_save_all_rejects_unknown_names(tmp_path):
    with pytest.raises(ValueError, match="names"):
        figures.save_all(tmp_path, ["nope"])
