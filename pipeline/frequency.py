"""Wave frequency per branch, V0 from the long-time drift of the texture, and the check n·Δx = V0.

Each wave slips the interface by Δx, so waves of one branch repeat at
``n = V0 / Δx``. The frequency is measured from the times the waves cross the
centre of the view; V0 from the displacement of the texture between the
beginning and the end of the recording (when it spans at least two waves).
"""
from __future__ import annotations

import numpy as np

from .masks import MaskModel
from .slip import FrameCache, _pick, clean_frames, prepare_texture, shift_scores, texture_shift

__all__ = ["branch_frequency", "texture_drift_v0", "frequency_summary"]


def branch_frequency(t_centre_s: np.ndarray) -> float:
    """Frequency (Hz) of a train of waves from their centre-crossing times (NaN if < 2).

    ``(N - 1) / (t_last - t_first)``: the mean period of the train.

    Examples
    --------
    >>> branch_frequency(np.array([0.1, 0.35, 0.6]))
    4.0
    """
    t = np.sort(np.asarray(t_centre_s, float))
    t = t[np.isfinite(t)]
    if t.size < 2 or t[-1] <= t[0]:
        return float("nan")
    return float((t.size - 1) / (t[-1] - t[0]))


def texture_drift_v0(mm: MaskModel, times: np.ndarray, covered: np.ndarray,
                     cache: FrameCache, n_avg: int = 4) -> tuple[float, float]:
    """V0 from the texture's displacement over whole stick-slip cycles.

    Between the clean frames just after the first wave and those just after the
    last wave, the interface has slipped by the sum of the unit slips in between
    during whole cycles: their ratio is the long-time sliding speed.

    Registers the whole width of the channel's inner rows; returns (the drift speed in
    px/s along the strip, signed along +x; the time span used). NaN when no clean frames exist at both ends.
    """
    ch = mm.channel
    w = ch.width
    clean = clean_frames(covered, 0, w)
    # same phase of the stick-slip cycle at both ends: just after the first wave and
    # just after the last one, so the span holds whole cycles (slip steps, stick phases)
    busy = np.flatnonzero(~clean)
    if busy.size == 0:
        return float("nan"), float("nan")
    runs = np.split(busy, np.flatnonzero(np.diff(busy) > 1) + 1)
    if len(runs) < 2:
        return float("nan"), float("nan")
    fb = _pick(clean, int(runs[0][-1]) + 1, +1, n_avg)
    fa = _pick(clean, int(runs[-1][-1]) + 1, +1, n_avg)
    if not fb or not fa or fa[0] <= fb[-1]:
        return float("nan"), float("nan")
    xs = np.array([0.0, w - 1.0])
    ra = int(np.ceil(max(ch.line_rows(0.12, xs)))) - cache.r0
    rb = int(np.floor(min(ch.line_rows(0.88, xs)))) + 1 - cache.r0
    if rb - ra < 4:
        return float("nan"), float("nan")
    ib_full = cache.mean(fb)
    ia_full = cache.mean(fa)
    # windows across the view, each searched over +-3/8 of the view in the after-band;
    # they vote (robust z-scores) for the common integer shift, which each refines
    # to sub-pixel; the median over windows is the drift
    win = int(np.clip(w // 5, 32, 96))
    search = max(int(0.375 * w), 8)
    y_pad = 2
    r_lo, r_hi = max(ra - y_pad, 0), min(rb + y_pad, ia_full.shape[0])
    wide = prepare_texture(ia_full[r_lo:r_hi], None, taper=False)
    cands = []
    for xa in range(0, w - win + 1, max(win // 2, 1)):
        xb = xa + win
        valid = mm.valid_mask[cache.r0 + ra:cache.r0 + rb, xa:xb]
        sc_full, dys_full = shift_scores(prepare_texture(ib_full[ra:rb, xa:xb], valid, taper=False), wide,
                                         xa, ra - r_lo, w, y_pad)
        # keep shifts within +-search, expressed on the common axis
        ks = np.arange(-w, w + 1)
        keep = np.abs(ks) <= search
        cands.append((xa, xb, valid, sc_full[keep], dys_full[keep]))
    Z = []
    for _, _, _, sc, _ in cands:
        f = np.isfinite(sc)
        if f.sum() >= 5:
            med = np.median(sc[f])
            mad = 1.4826 * np.median(np.abs(sc[f] - med)) + 1e-6
            Z.append(np.where(f, (sc - med) / mad, 0.0))
    if not Z:
        return float("nan"), float("nan")
    k_ref = int(np.argmax(np.sum(Z, axis=0))) - search
    shifts = []
    for xa, xb, valid, sc, dys in cands:
        lo, hi = k_ref - 2 + search, k_ref + 3 + search
        loc = sc[max(lo, 0):min(hi, sc.size)]
        if not np.isfinite(loc).any():
            continue
        j = max(lo, 0) + int(np.nanargmax(loc))
        kx, ky = j - search, int(dys[j])
        if not (0 <= xa + kx and xb + kx <= w and 0 <= ra + ky and rb + ky <= ia_full.shape[0]):
            continue
        va = mm.valid_mask[cache.r0 + ra + ky:cache.r0 + rb + ky, xa + kx:xb + kx]
        ry, rx, _ = texture_shift(prepare_texture(ib_full[ra:rb, xa:xb], valid),
                                  prepare_texture(ia_full[ra + ky:rb + ky, xa + kx:xb + kx], valid & va))
        if abs(rx) <= 2 and abs(ry) <= 2:
            shifts.append(((kx + rx) + (ky + ry) * ch.slope) * ch.cos_tilt)
    if not shifts:
        return float("nan"), float("nan")
    s = float(np.median(shifts))
    span = float(np.mean(times[fa]) - np.mean(times[fb]))
    return s / span, span


def frequency_summary(waves_df, v0_m_s: float | None, v0_measured_m_s: float | None) -> dict:
    """Frequencies per branch and the check n·Δx / V0 (1 when consistent)."""
    out = {}
    for br, key in (("+", "frequency_plus_hz"), ("-", "frequency_minus_hz")):
        sub = waves_df[waves_df["branch"] == br] if len(waves_df) else waves_df
        out[key] = branch_frequency(sub["t_center_s"].to_numpy()) if len(sub) else float("nan")
    v0 = v0_m_s if v0_m_s is not None else v0_measured_m_s
    checks = {}
    for br, key in (("+", "frequency_plus_hz"), ("-", "frequency_minus_hz")):
        n = out[key]
        if len(waves_df) and np.isfinite(n) and v0 is not None and np.isfinite(v0) and v0 != 0:
            dx = float(np.nanmedian(waves_df.loc[waves_df["branch"] == br, "dx_um"])) * 1e-6
            checks[br] = float(n * dx / v0) if np.isfinite(dx) else float("nan")
    out["n_dx_over_v0"] = checks
    out["v0_used_for_check_m_s"] = v0
    return out
