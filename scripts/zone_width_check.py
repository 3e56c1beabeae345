#!/usr/bin/env python
"""The detached zone's width against the truth of three renderers.

Definition measured (``pipeline.zone.zone_width``): the extent along x of the
detached zone on the strip's centre line at the wave's mid-crossing, with its
standard error. The renderers:

* ``synth`` — ``pipeline.synth`` (the project's forward model: chevron '+' zones
  with wrinkles and a wake, lens-shaped '−' zones, exposure-averaged frames, the
  camera model). The zone width is set apart from the unit slip (Δx = 30 µm) at
  10, 20, 40 and 80 µm, on both branches, with an exposure of the whole frame
  interval and a short one (a tenth of it); the camera states its exposure
  (``rec.metadata.exposure_s``), and for some cases it does not (``exp=?``);
  plus a train of 6 waves.
* ``foreign`` — tests/foreign_render.py (a soft dark ellipse, instantaneous frames,
  exposure not stated): the same widths, both directions.
* ``train`` — tests/train_render.py (lens-shaped zones, instantaneous frames): a
  long train of each branch, zone ≠ Δx.

Per wave it prints the true width, the measured one with its standard error,
the error, whether |error| < 2 standard errors, and the ratio to the unit slip
(the theory predicts 1; here the renderer's own ratio); then per renderer the
median and the worst |error| of the widths measured (targets: 5 % and 15 %), how
many were covered by 2 standard errors, and how many were not measured (a zone
smeared over more than 1.5 widths: NaN, by design).

Usage: ``python scripts/zone_width_check.py [--quick] [-k NAME]``
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from foreign_render import render as foreign_render  # noqa: E402
from train_render import render_train  # noqa: E402

from pipeline.measure import ArrayRecording, measure_recording  # noqa: E402
from pipeline.synth import SynthConfig, WaveSpec, render  # noqa: E402

PX, DT = 2.8e-6, 2e-4
WIDTHS_UM = (10.0, 20.0, 40.0, 80.0)


def cases(quick: bool = False) -> list[dict]:
    out = []
    widths = (10.0, 40.0) if quick else WIDTHS_UM
    for br, c in (("+", 0.08), ("-", -0.04)):
        for w in widths:
            for exp_frac, stated in ((1.0, True), (0.1, True), (1.0, False)):
                if not stated and w not in (10.0, 40.0):
                    continue
                name = f"{br} W={w:g}um exp={exp_frac:g}dt" + ("" if stated else " exp=?")
                out.append({"renderer": "synth", "name": name, "branch": br, "c": c, "w_um": w,
                            "exp": exp_frac * DT, "stated": stated, "seed": len(out) + 1})
    out.append({"renderer": "synth", "name": "+ train 6 waves W=dx=30um", "train": True, "seed": 503})
    for sign in (+1, -1):
        for w in widths:
            out.append({"renderer": "foreign", "name": f"{'+' if sign > 0 else '-'} W={w:g}um",
                        "sign": sign, "w_um": w, "seed": 40 + len(out)})
    for br in ("+", "-"):
        out.append({"renderer": "train", "name": f"{br} long train W=34um dx=25um", "branch": br,
                    "seed": 7 if br == "+" else 8, "frames": 900 if quick else 2000})
    return out


def _pairs_by_time(rows, truths):
    """Measured rows paired with true waves by the time their centre crosses the view centre."""
    pairs, used = [], set()
    for _, r in rows.iterrows():
        t = r["t_center_s"] if np.isfinite(r["t_center_s"]) else 0.5 * (r["t_first_s"] + r["t_last_s"])
        j = min((k for k in range(len(truths)) if k not in used),
                key=lambda k: abs(truths[k]["t"] - t), default=None)
        if j is not None:
            used.add(j)
            pairs.append((r, truths[j]))
    return pairs


def run(case: dict) -> list[dict]:
    kind = case["renderer"]
    if kind == "synth":
        if case.get("train"):
            cfg = SynthConfig(width=192, height=64, n_frames=700, frame_interval_s=DT, v0_m_s=1.5e-3,
                              seed=case["seed"], n_waves=6, wave_c_m_s=0.08, wave_dx_m=30e-6)
            stated = True
        else:
            c, w = case["c"], case["w_um"] * 1e-6
            step = abs(c) * DT / PX
            width = 256
            n = int(np.ceil((width + w / PX + 8) / step + 16))
            cfg = SynthConfig(width=width, height=64, n_frames=n, frame_interval_s=DT, exposure_s=case["exp"],
                              v0_m_s=0.5e-3, seed=case["seed"],
                              waves=[WaveSpec(case["branch"], c, 30e-6, t_start_s=3 * DT, zone_width_m=w)])
            stated = case["stated"]
        frames, truth = render(cfg)
        rec = ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
        if stated:
            rec.metadata.exposure_s = cfg.exposure
        truths = [{"t": tw["t_cross_centre_s"], "w_um": tw["zone_width_um"], "dx_um": tw["dx_um"]}
                  for tw in truth["waves"]]
        sign = cfg.direction_sign
    elif kind == "foreign":
        zone = case["w_um"] * 1e-6 / PX
        c_px, dx = 6.0, 30e-6 / PX
        frames = foreign_render(c_px, dx, zone, sign=case["sign"], width=384, height=96, seed=case["seed"])
        rec = ArrayRecording(frames, PX, DT)
        x_first = -zone if case["sign"] > 0 else 384 + zone
        t_mid = abs(0.5 * (384 - 1) - x_first) / c_px * DT
        truths = [{"t": t_mid, "w_um": case["w_um"], "dx_um": 30.0}]
        sign = +1
    else:
        frames, truth = render_train(n_frames=case["frames"], width=448, height=96, branch=case["branch"],
                                     c_px_frame=9.0, dx_px=25e-6 / PX, zone_px=34e-6 / PX, period_frames=120.0,
                                     n_markers=20, seed=case["seed"])
        rec = ArrayRecording(frames, PX, DT)
        truths = [{"t": tw["t_cross_centre_s"], "w_um": tw["zone_px"] * PX * 1e6, "dx_um": tw["dx_px"] * PX * 1e6,
                   "complete": tw["complete"]} for tw in truth["waves"]]
        sign = +1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = measure_recording(rec, sliding_sign=sign, progress=False, workers=1)
    rows = []
    for r, tw in _pairs_by_time(m.waves, truths):
        if not tw.get("complete", True) or not bool(r["complete"]):
            continue
        w, se = float(r["zone_width_um"]), float(r["zone_width_stderr_um"])
        rows.append({"renderer": kind, "case": case["name"], "true": tw["w_um"], "meas": w, "se": se,
                     "err": w / tw["w_um"] - 1, "ratio": float(r["zone_width_over_dx"]),
                     "true_ratio": tw["w_um"] / tw["dx_um"]})
    if not rows:
        rows.append({"renderer": kind, "case": case["name"], "true": truths[0]["w_um"], "meas": np.nan,
                     "se": np.nan, "err": np.nan, "ratio": np.nan, "true_ratio": np.nan})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer widths, a shorter train")
    ap.add_argument("-k", default="", help="only cases whose renderer or name contains this")
    a = ap.parse_args(argv)
    todo = [c for c in cases(a.quick) if a.k in c["renderer"] + " " + c["name"]]
    print("| renderer | case | true µm | measured µm | stderr µm | error % | < 2 se | W/Δx (true) |")
    print("|---|---|---|---|---|---|---|---|")
    allrows = []
    t0 = time.perf_counter()
    for c in todo:
        for r in run(c):
            allrows.append(r)
            cover = "yes" if abs(r["meas"] - r["true"]) < 2 * r["se"] else "NO"
            print(f"| {r['renderer']} | {r['case']} | {r['true']:.1f} | {r['meas']:.2f} | {r['se']:.2f} "
                  f"| {100 * r['err']:+.1f} | {cover if np.isfinite(r['meas']) else 'not measured'} "
                  f"| {r['ratio']:.3f} ({r['true_ratio']:.3f}) |", flush=True)
    print(f"\n({time.perf_counter() - t0:.0f} s)\n")
    print("| renderer | waves | not measured | median abs error % | worst abs error % | covered by 2 se |")
    print("|---|---|---|---|---|---|")
    for kind in dict.fromkeys(r["renderer"] for r in allrows):
        rs = [r for r in allrows if r["renderer"] == kind]
        ok = [r for r in rs if np.isfinite(r["meas"])]
        e = np.abs([r["err"] for r in ok]) if ok else np.array([np.nan])
        cov = sum(abs(r["meas"] - r["true"]) < 2 * r["se"] for r in ok)
        print(f"| {kind} | {len(rs)} | {len(rs) - len(ok)} | {100 * np.median(e):.1f} | {100 * np.max(e):.1f} "
              f"| {cov}/{len(ok)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
