#!/usr/bin/env python
"""Accuracy of the wave measurement on a synthetic suite with known truth.

Regenerates recordings with the forward model (``pipeline.synth``) in memory
(or, for the timestamp/dropped-frame cases, as a TIFF in a temporary folder read
back with ``pipeline.io.open_recording``), measures them with
``pipeline.measure.measure_recording`` and prints, per case and overall:

* wave count exact, branch right, false waves (stick-only, steady sliding);
* |c| relative error (median, worst), and the fraction of waves whose stated
  standard error covers the true error (|err| <= 2 se, and <= 1 se);
* Δx error in pixels (median, worst) for the texture and the particle methods;
* the zone width's relative error (median, worst) against the synth's zone width.

Usage::

    python scripts/accuracy.py            # full suite (a few minutes)
    python scripts/accuracy.py --quick    # a small subset
    python scripts/accuracy.py -k minus   # cases whose name contains 'minus'
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
import warnings

import numpy as np

from pipeline.measure import ArrayRecording, measure_recording
from pipeline.synth import SynthConfig, WaveSpec, render, write

PX = 2.8e-6


def _view_and_frames(c, dt, dx, n_waves=1, width=None, period_frames=None):
    """A view wide enough for >= 5 frames of a fast wave, and frames for it to cross."""
    step = abs(c) * dt / PX                      # px per frame
    if width is None:
        width = int(np.clip(8 * step, 160, 1024))
        width = int(32 * math.ceil(width / 32))
    zone = dx / PX
    cross = (width + zone + 8) / step + 6        # frames to cross the view
    if period_frames is None:
        n = int(math.ceil(cross + 10))
    else:
        n = int(math.ceil(cross + (n_waves - 1) * period_frames + 10))
    return width, n


def suite(quick: bool = False) -> list[dict]:
    cases = []

    def add(name, **kw):
        cases.append({"name": name, **kw})

    # speed sweep at 0.2 and 1 ms frames, Δx sweep, default camera (vignetting, flicker, 12-bit)
    for c in (0.005, 0.02, 0.1, 0.5):
        for dt in (2e-4, 1e-3):
            for dx in ((40e-6,) if quick else (10e-6, 40e-6, 150e-6)):
                if quick and (c, dt) not in ((0.005, 2e-4), (0.1, 2e-4), (0.5, 1e-3), (0.02, 1e-3)):
                    continue
                w, n = _view_and_frames(c, dt, dx)
                if n > 1400:  # slow waves: keep the recording modest (narrow view)
                    w = 160
                    _, n = _view_and_frames(c, dt, dx, width=w)
                # the synth's default height (strip 48 px; a real 1 mm contact is ~360 px) when
                # the recording is short; narrow strips only for the long, slow recordings
                hgt = 96 if n * w <= 60000 else 48
                add(f"plus c={c} dt={dt * 1e3:g}ms dx={dx * 1e6:g}um", width=w, height=hgt, n_frames=n,
                    frame_interval_s=dt, v0_m_s=0.5e-3, seed=len(cases) + 1,
                    waves=[WaveSpec("+", c, dx, t_start_s=3 * dt)])
    for c in (-0.005, -0.03, -0.2):
        dt = 2e-4 if abs(c) > 0.01 else 1e-3
        dx = 30e-6
        w, n = _view_and_frames(c, dt, dx)
        add(f"minus c={c} dt={dt * 1e3:g}ms", width=w, height=48, n_frames=n, frame_interval_s=dt,
            v0_m_s=0.5e-3, seed=100 + len(cases), waves=[WaveSpec("-", c, dx, t_start_s=3 * dt)])
    # noise down to SNR 3, tilt, strong vignetting/flicker
    for snr in ((3.0,) if quick else (10.0, 5.0, 3.0)):
        for br, c in (("+", 0.05), ("-", -0.02)):
            dt = 2e-4
            w, n = _view_and_frames(c, dt, 40e-6)
            add(f"snr={snr:g} {br} c={c}", width=w, height=64, n_frames=n, frame_interval_s=dt, snr=snr,
                seed=200 + len(cases), waves=[WaveSpec(br, c, 40e-6, t_start_s=3 * dt)])
    for tilt in (3.0, -3.0):
        w, n = _view_and_frames(0.05, 2e-4, 40e-6)
        add(f"tilt={tilt:+g}deg snr=5", width=w, height=64, n_frames=n, frame_interval_s=2e-4, snr=5.0,
            strip_tilt_deg=tilt, seed=300 + len(cases), waves=[WaveSpec("+", 0.05, 40e-6, t_start_s=6e-4)])
    w, n = _view_and_frames(0.05, 2e-4, 40e-6)
    add("vignetting=0.5 flicker=0.08", width=w, height=64, n_frames=n, frame_interval_s=2e-4, vignetting=0.5,
        flicker=0.08, seed=400, waves=[WaveSpec("+", 0.05, 40e-6, t_start_s=6e-4)])
    # several waves, both branches in one recording, a wave entering mid-recording
    dt = 2e-4
    add("3 plus waves", width=256, height=48, n_frames=420, frame_interval_s=dt, v0_m_s=2e-3,
        seed=500, waves=[WaveSpec("+", 0.08, 40e-6, t_start_s=t) for t in (1e-3, 30e-3, 60e-3)])
    add("both branches", width=256, height=48, n_frames=420, frame_interval_s=dt, v0_m_s=1e-3,
        seed=501, waves=[WaveSpec("+", 0.06, 30e-6, t_start_s=1e-3), WaveSpec("-", -0.04, 30e-6, t_start_s=35e-3)])
    add("plus train 6 waves", width=192, height=64, n_frames=700, frame_interval_s=dt, v0_m_s=1.5e-3,
        seed=503, n_waves=6, wave_c_m_s=0.08, wave_dx_m=30e-6, waves=[])
    if not quick:
        add("minus train snr=5", width=256, height=48, n_frames=600, frame_interval_s=dt, v0_m_s=1e-3,
            snr=5.0, seed=502, waves=[WaveSpec("-", -0.03, 20e-6, t_start_s=t) for t in (1e-3, 40e-3, 80e-3)])
    # timestamps in row 0 and dropped frames (read back through pipeline.io from a TIFF)
    w, n = _view_and_frames(0.05, 2e-4, 40e-6)
    add("timestamps+dropped", width=w, height=48, n_frames=n, frame_interval_s=2e-4, timestamps=True,
        dropped_frames=4, seed=600, waves=[WaveSpec("+", 0.05, 40e-6, t_start_s=6e-4)], _via_file=True)
    # no waves: sticking, steady sliding, flicker only
    add("stick only snr=3", width=256, height=48, n_frames=200, snr=3.0, seed=700, waves=[])
    add("steady sliding snr=3", width=256, height=48, n_frames=300, snr=3.0, steady_sliding=True,
        v0_m_s=5e-3, seed=701, waves=[])
    add("flicker only 0.1", width=256, height=48, n_frames=200, flicker=0.1, flicker_hz=40.0, seed=702, waves=[])
    return cases


def _match(truth_waves, m):
    """Pair measured waves with true ones by the time their centre crosses the view centre."""
    pairs = []
    used = set()
    for _, r in m.waves.iterrows():
        t_meas = r["t_center_s"]
        best, bd = None, np.inf
        for tw in truth_waves:
            if tw["wave_id"] in used:
                continue
            if np.isfinite(t_meas):
                d = abs(t_meas - tw["t_cross_centre_s"])
            else:
                d = abs(0.5 * (r["t_first_s"] + r["t_last_s"]) - tw["t_cross_centre_s"])
            if d < bd:
                best, bd = tw, d
        if best is not None:
            used.add(best["wave_id"])
            pairs.append((r, best))
    return pairs


def _true_frequency(truth: dict, branch: str) -> float:
    t = sorted(w["t_cross_centre_s"] for w in truth["waves"] if w["branch"] == branch)
    return (len(t) - 1) / (t[-1] - t[0]) if len(t) >= 2 else float("nan")


def _true_drift(truth: dict) -> float:
    """Slip of the waves after the first over the time between the first and the last."""
    ws = sorted(truth["waves"], key=lambda w: w["t_cross_centre_s"])
    if len(ws) < 2:
        return float("nan")
    return sum(w["dx_m"] for w in ws[1:]) / (ws[-1]["t_cross_centre_s"] - ws[0]["t_cross_centre_s"])


def run_case(case: dict, progress: bool = False) -> dict:
    kw = {k: v for k, v in case.items() if k not in ("name", "_via_file")}
    waves = kw.pop("waves", None)
    cfg = SynthConfig(waves=waves or None, **kw)
    t0 = time.perf_counter()
    if case.get("_via_file"):
        from pipeline.io import open_recording
        tmp = tempfile.mkdtemp(prefix="detwave_acc_")
        truth = write(cfg, tmp + "/rec", fmt="tiff", sidecar=True)
        rec = open_recording(tmp + "/rec/rec.tif")
    else:
        frames, truth = render(cfg)
        rec = ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
        # a camera file states its exposure: the zone width's fit then knows the motion blur
        rec.metadata.exposure_s = cfg.exposure
    t_render = time.perf_counter() - t0
    t0 = time.perf_counter()
    m = measure_recording(rec, sliding_sign=cfg.direction_sign, progress=progress)
    t_meas = time.perf_counter() - t0
    pairs = _match(truth["waves"], m)
    out = {"name": case["name"], "n_true": truth["n_waves"], "n_found": int(m.summary["n_waves"]),
           "t_render": t_render, "t_measure": t_meas, "waves": [], "shape": truth["shape"],
           "reason": m.summary.get("reason", ""),
           "freq": {br: (m.summary["frequency_plus_hz" if br == "+" else "frequency_minus_hz"],
                         _true_frequency(truth, br)) for br in truth["wave_frequency_hz"]},
           "v0": (m.summary["v0_measured_m_s"], _true_drift(truth)),
           "check": m.summary["n_dx_over_v0"]}
    for r, tw in pairs:
        ec = (r["c_m_s"] - tw["c_m_s"]) / abs(tw["c_m_s"])
        se = r["c_stderr_m_s"] / abs(tw["c_m_s"])
        out["waves"].append({
            "branch_ok": r["branch"] == tw["branch"],
            "c_true": tw["c_m_s"], "c_err": ec, "c_se": se,
            "dx_err_px": (r["dx_um"] - tw["dx_um"]) / (PX * 1e6),
            "dx_se_px": r["dx_stderr_um"] / (PX * 1e6),
            "dxt_err_px": (r["dx_tracks_um"] - tw["dx_um"]) / (PX * 1e6),
            "px_per_frame": tw["speed_px_per_frame"],
            # the zone width on the centre line against the synth's zone width
            "zw_err": r["zone_width_um"] / tw["zone_width_um"] - 1,
        })
    return out


def _fmt(x, f="{:+.3f}"):
    return "   n/a" if x is None or not np.isfinite(x) else f.format(x)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a small subset of the suite")
    ap.add_argument("-k", default=None, help="only cases whose name contains this text")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    cases = suite(args.quick)
    if args.k:
        cases = [c for c in cases if args.k in c["name"]]
    results = []
    hdr = (f"{'case':38s} {'shape':>15s} {'px/fr':>6s} {'n':>5s} {'br':>3s} {'c err %':>8s} {'se %':>6s} "
           f"{'dx err px':>9s} {'se px':>6s} {'trk px':>7s} {'time s':>6s}")
    hdr = hdr.replace(f"{'n':>5s} ", f"{'n':>5s} {'zw %':>6s} ")
    print(hdr)
    print("-" * len(hdr))
    for case in cases:
        res = run_case(case)
        results.append(res)
        shape = "x".join(str(s) for s in res["shape"])
        if not res["waves"]:
            print(f"{res['name']:38s} {shape:>15s} {'':>6s} {res['n_found']}/{res['n_true']:<3d} "
                  f"{'':>3s} {'':>8s} {'':>6s} {'':>9s} {'':>6s} {'':>7s} {res['t_measure']:6.1f}")
        for j, wv in enumerate(res["waves"]):
            name = res["name"] if j == 0 else ""
            cnt = f"{res['n_found']}/{res['n_true']}" if j == 0 else ""
            print(f"{name:38s} {shape if j == 0 else '':>15s} {wv['px_per_frame']:6.2f} {cnt:>5s} "
                  f"{_fmt(100 * wv['zw_err'], '{:+6.1f}')} "
                  f"{'ok' if wv['branch_ok'] else 'NO':>3s} {_fmt(100 * wv['c_err'], '{:+8.3f}')} "
                  f"{_fmt(100 * wv['c_se'], '{:6.3f}')} {_fmt(wv['dx_err_px'], '{:+9.3f}')} "
                  f"{_fmt(wv['dx_se_px'], '{:6.3f}')} {_fmt(wv['dxt_err_px'], '{:+7.2f}')} "
                  f"{res['t_measure'] if j == 0 else 0:6.1f}")
        sys.stdout.flush()
    # ---- summary
    W = [w for r in results for w in r["waves"]]
    count_ok = sum(r["n_found"] == r["n_true"] for r in results)
    no_wave = [r for r in results if r["n_true"] == 0]
    false_waves = sum(r["n_found"] for r in no_wave)
    ce = np.array([abs(w["c_err"]) for w in W])
    cov2 = np.mean([abs(w["c_err"]) <= 2 * w["c_se"] for w in W]) if W else np.nan
    cov1 = np.mean([abs(w["c_err"]) <= w["c_se"] for w in W]) if W else np.nan
    de = np.array([abs(w["dx_err_px"]) for w in W if np.isfinite(w["dx_err_px"])])
    dte = np.array([abs(w["dxt_err_px"]) for w in W if np.isfinite(w["dxt_err_px"])])
    n_dx_missing = sum(not np.isfinite(w["dx_err_px"]) for w in W)
    print()
    print("| metric | target | measured |")
    print("| --- | --- | --- |")
    print(f"| wave count exact (recordings) | 100 % | {count_ok}/{len(results)} |")
    print(f"| branch right (matched waves) | 100 % | {sum(w['branch_ok'] for w in W)}/{len(W)} |")
    print(f"| false waves in stick/steady/flicker-only | 0 | {false_waves} (in {len(no_wave)} recordings) |")
    if ce.size:
        print(f"| abs c error, median | <= 0.5 % | {100 * np.median(ce):.3f} % |")
        print(f"| abs c error, worst | <= 2 % | {100 * np.max(ce):.3f} % |")
        print(f"| stated c stderr covers error (abs err <= 2 se) | >= 90 % | {100 * cov2:.0f} % |")
        print(f"| ... (abs err <= 1 se) | | {100 * cov1:.0f} % |")
    if de.size:
        print(f"| dx error (texture), median | <= 0.25 px | {np.median(de):.3f} px |")
        print(f"| dx error (texture), worst | <= 1 px | {np.max(de):.3f} px |")
    if n_dx_missing:
        print(f"| waves without a texture dx | 0 | {n_dx_missing} |")
    if dte.size:
        print(f"| dx error (particles), median / worst | | {np.median(dte):.3f} / {np.max(dte):.3f} px "
              f"({dte.size}/{len(W)} waves) |")
    zw = np.array([abs(w["zw_err"]) for w in W if np.isfinite(w["zw_err"])])
    if zw.size:
        print(f"| zone width error, median / worst | <= 5 % / 15 % | {100 * np.median(zw):.1f} / "
              f"{100 * np.max(zw):.1f} % ({zw.size}/{len(W)} waves) |")
    print(f"| measure time, total | | {sum(r['t_measure'] for r in results):.0f} s for {len(results)} recordings |")
    # ---- trains: frequency, V0 from the texture drift, n dx / V0
    trains = [r for r in results if "train" in r["name"]]
    if trains:
        print()
        print("| train | n measured / true (Hz) | V0 measured / true drift (mm/s) | n dx / V0 (V0 measured) |")
        print("| --- | --- | --- | --- |")
        for r in trains:
            fr = "; ".join(f"{br}: {a:.2f} / {b:.2f}" for br, (a, b) in r["freq"].items())
            ck = "; ".join(f"{br}: {v:.3f}" for br, v in r["check"].items())
            print(f"| {r['name']} | {fr} | {1e3 * r['v0'][0]:.3f} / {1e3 * r['v0'][1]:.3f} | {ck} |")
    # ---- by speed class (px per frame), where the difficulties are
    print()
    print("| speed class (px/frame) | waves | abs c err median | abs c err worst | covered (2 se) | dx err median / worst (px) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for lo, hi in ((0, 1), (1, 10), (10, 50), (50, 1e9)):
        sub = [w for w in W if lo <= w["px_per_frame"] < hi]
        if not sub:
            continue
        e = np.array([abs(w["c_err"]) for w in sub])
        cv = np.mean([abs(w["c_err"]) <= 2 * w["c_se"] for w in sub])
        d = np.array([abs(w["dx_err_px"]) for w in sub if np.isfinite(w["dx_err_px"])])
        rng = f"{lo:g}-{hi:g}" if hi < 1e9 else f">= {lo:g}"
        dtxt = f"{np.median(d):.3f} / {np.max(d):.3f}" if d.size else "n/a"
        print(f"| {rng} | {len(sub)} | {100 * np.median(e):.3f} % | {100 * np.max(e):.3f} % | {100 * cv:.0f} % | {dtxt} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
