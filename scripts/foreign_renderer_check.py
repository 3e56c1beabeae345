#!/usr/bin/env python
"""Random recordings from the two independent renderers, measured against their truth.

* ``foreign``: tests/foreign_render.py — one to three waves crossing the view
  (speed 0.5-40 px/frame, zone 20-80 px, slip 4-40 px, either branch, random zone
  depth and texture contrast);
* ``train``: tests/train_render.py — a train of waves of one branch repeating at
  n = V0/Δx (short: 300-700 frames; ``long``: >= 2000 frames and >= 15 waves),
  markers carried into the view by the waves, waves nucleating inside the view,
  waves cut off by the start and the end, sliding along +x or -x, noise, vignetting.

A recording is "ok" when every complete wave is found (no false wave; a wave cut
off by the recording may be found or not, and must then be marked incomplete),
on the right branch, |c| within 1 %, Δx within 0.5 px, the zone width within
15 %, and for trains the frequency within 1 % and V0 from the images within 3 %
(with jittered wave times: or 3 stated standard errors; not checked when a wave
nucleated inside the view, as the slip rate then varies along x). A wave seen in
fewer than 8 frames may have |c| within 3 standard errors and no Δx.
An exception is an internal error, counted apart, and the run goes on.

Usage: ``python scripts/foreign_renderer_check.py [--quick] [--seed S] [-n N] [--start K]``
(``-n`` recordings, default 200; ``--quick``: 24 smaller recordings; ``--start K``:
recordings K..N-1 only, to split a run over several processes).
"""
from __future__ import annotations

import argparse
import sys
import time
import traceback
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from foreign_render import render  # noqa: E402
from train_render import render_train  # noqa: E402

from pipeline.measure import ArrayRecording, measure_recording  # noqa: E402

PX, DT = 2.8e-6, 2e-4


def draw_foreign(rng, i: int) -> dict:
    c = float(np.exp(rng.uniform(np.log(0.5), np.log(40))))
    zone, dx = float(rng.uniform(20, 80)), float(rng.uniform(4, 40))
    sign = int(rng.choice([1, -1]))
    n_waves = int(rng.choice([1, 1, 2, 3]))
    kw = dict(sign=sign, seed=i + 100, depth=float(rng.uniform(0.35, 0.8)), texture=float(rng.uniform(0.03, 0.12)),
              n_waves=n_waves, gap_frames=int(rng.integers(5, 30)) if n_waves > 1 else 0)
    frames = render(c, dx, zone, **kw)
    truth = [{"branch": "+" if sign > 0 else "-", "c_px": c, "dx_px": dx, "zone_px": zone, "complete": True}
             for _ in range(n_waves)]
    return {"kind": "foreign", "frames": frames, "waves": truth, "sign": +1, "train": None,
            "desc": f"c={sign * c:+.2f} zone={zone:.0f} dx={dx:.1f} waves={n_waves}"}


def draw_train(rng, i: int, long: bool, quick: bool) -> dict:
    width = int(rng.choice([384, 448, 512])) if not quick else 384
    height = int(rng.choice([64, 80, 96]))
    branch = str(rng.choice(["+", "-"]))
    dx = float(rng.uniform(6, 25))
    zone = dx * float(rng.uniform(0.8, 1.3))
    c = float(rng.uniform(7.0 if long else 4.0, 30.0))
    cross = (width + 2 * zone) / c
    period = cross + float(rng.uniform(8, 40))
    if long:
        n_frames = int(max(2000, 16 * period + 40))
    else:
        n_frames = int(min(max(300, 3 * period + 40), 700))
    direction = int(rng.choice([1, -1]))
    kw = dict(n_frames=n_frames, width=width, height=height, branch=branch, c_px_frame=c, dx_px=dx, zone_px=zone,
              period_frames=period, jitter=float(rng.choice([0.0, 0.1])), first_frame=float(rng.uniform(-25, 15)),
              n_inside=int(rng.integers(0, 3)), direction=direction, depth=float(rng.uniform(0.4, 0.8)),
              texture=float(rng.uniform(0.04, 0.1)), n_markers=int(rng.integers(20, 70)),
              marker_depth=float(rng.uniform(0.3, 0.7)), curvature=float(rng.uniform(0, 0.5)),
              noise=float(rng.uniform(0.5, 1.5)), vignetting=float(rng.uniform(0, 0.4)), seed=1000 + i,
              px_m=PX, dt_s=DT)
    frames, truth = render_train(**kw)
    waves = [{"branch": w["branch"], "c_px": w["c_px_frame"], "dx_px": w["dx_px"], "zone_px": w["zone_px"],
              "complete": w["complete"], "cut_px": w["cut_px"], "t_cross_s": w["t_cross_centre_s"], "frames": (w["frame_first"], w["frame_last"]),
              "inside": w["x_birth_px"] is not None} for w in truth["waves"]]
    return {"kind": "long" if long else "train", "frames": frames, "waves": waves, "sign": direction,
            "train": truth, "desc": f"{branch} c={c:.1f} dx={dx:.1f} zone={zone:.1f} period={period:.0f} "
                                    f"dir={direction:+d} frames={n_frames} waves={len(waves)}"}


def check(case: dict, m) -> tuple[bool, list[str], list[float]]:
    """(ok, problems, zone-width relative errors of the complete waves)."""
    W = m.waves
    probs, zerr = [], []
    found = [dict(r._asdict()) for r in W.itertuples()]
    complete_truth = [w for w in case["waves"] if w["complete"]]
    # match measured waves to the truth: by crossing time for trains, in order for the foreign renderer
    if case["train"] is not None:
        pairs, used = [], set()
        for tw in case["waves"]:
            best, bd = None, np.inf
            for j, r in enumerate(found):
                if j in used:
                    continue
                if not (r["frame_last"] >= tw["frames"][0] - 2 and r["frame_first"] <= tw["frames"][1] + 2):
                    continue
                d = abs(r["frame_first"] - tw["frames"][0]) + abs(r["frame_last"] - tw["frames"][1])
                if d < bd:
                    best, bd = j, d
            if best is not None:
                used.add(best)
                pairs.append((tw, found[best]))
            elif tw["complete"]:
                probs.append(f"missed a wave at frames {tw['frames']}")
        extra = len(found) - len(used)
    else:
        pairs = list(zip(case["waves"], found))
        extra = max(0, len(found) - len(case["waves"]))
        if len(found) < len(case["waves"]):
            probs.append(f"found {len(found)} of {len(case['waves'])} waves")
    if extra:
        probs.append(f"{extra} false wave(s)")
    for tw, r in pairs:
        if not tw["complete"]:
            # a zone reaching less than 2 px into the first/last frame: either is right
            if bool(r["complete"]) and tw["cut_px"] > 2:
                probs.append("a cut-off wave marked complete")
            continue
        if r["branch"] != tw["branch"]:
            probs.append("wrong branch")
            continue
        c = abs(r["c_m_s"]) / PX * DT
        # a wave seen in few frames (nucleated near the edge): within 3 stated standard errors
        tol = 0.01 if r["n_frames_fit"] >= 8 else max(0.01, 3 * r["c_stderr_m_s"] / abs(r["c_m_s"]))
        if not abs(c / tw["c_px"] - 1) < tol:
            probs.append(f"c {c:.3f} vs {tw['c_px']:.3f}")
        dx = r["dx_um"] * 1e-6 / PX
        # a wave seen in few frames (nucleated near the edge) may sweep too little
        # texture for a slip: absent (NaN) is allowed there, wrong is not
        if not abs(dx - tw["dx_px"]) < 0.5 and not (np.isnan(dx) and r["n_frames_fit"] < 8):
            probs.append(f"dx {dx:.2f} vs {tw['dx_px']:.2f}")
        zw = r["zone_width_um"] * 1e-6 / PX / tw["zone_px"] - 1
        zerr.append(zw)
        if not abs(zw) < 0.15:
            probs.append(f"zone width {100 * zw:+.0f} %")
        if not bool(r["complete"]) and tw.get("cut_px", 0) == 0 and min(tw.get("frames", (9, 9))) > 1 \
                and tw.get("frames", (0, 0))[1] < len(case["frames"]) - 2:
            probs.append("a complete wave marked cut off")
    if case["train"] is not None and len(complete_truth) >= 3:
        t = case["train"]
        key = "frequency_plus_hz" if case["waves"][0]["branch"] == "+" else "frequency_minus_hz"
        n = m.summary.get(key, np.nan)
        jitter_free = all(abs(a["t_cross_s"] - b["t_cross_s"] - (case["waves"][1]["t_cross_s"]
                                                                  - case["waves"][0]["t_cross_s"])) < 1e-9
                          for a, b in zip(case["waves"][1:], case["waves"][:-1]))
        n_true = t["frequency_hz"]
        if jitter_free and not abs(n / n_true - 1) < 0.01:
            probs.append(f"n {n:.3f} vs {n_true:.3f} Hz")
        v0 = m.summary.get("v0_measured_m_s", np.nan)
        # with jittered wave times the chain's span is not a whole number of mean periods:
        # the true drift over the complete waves
        ct = sorted(w["t_cross_s"] for w in complete_truth)
        v0_true = t["v0_m_s"] if jitter_free else (len(ct) - 1) * complete_truth[0]["dx_px"] * PX / (ct[-1] - ct[0])
        v0_se = m.summary.get("v0_measured_stderr_m_s", np.nan)
        # a wave nucleated inside the view slips only the material it sweeps: the slip
        # rate then varies along x and V0 = n dx holds nowhere in particular
        inside = any(w.get("inside") for w in case["waves"])
        if not inside and not abs(v0 / v0_true - 1) < (0.03 if jitter_free else max(0.03, 3 * v0_se / v0_true)):
            probs.append(f"V0 {v0 * 1e3:.4f} vs {v0_true * 1e3:.4f} mm/s")
    return not probs, probs, zerr


def _full_job(case: dict) -> list[str]:
    """Run the whole job (analyze + save) on the recording; problems it reports, as strings."""
    import tempfile

    import tifffile

    import pipeline

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "rec"
        folder.mkdir()
        tifffile.imwrite(folder / "rec.tif", case["frames"])
        direction = "+x" if case["sign"] > 0 else "-x"
        (folder / "recording.toml").write_text(f"pixel_size_um = {PX * 1e6}\nframe_interval_ms = {DT * 1e3}\n"
                                               f'sliding_direction = "{direction}"\n')
        res = pipeline.analyze(folder, progress=False, workers=1)
        out = res.save(Path(tmp) / "out")
        missing = [f for f in ("waves.csv", "summary.json", "report.html") if not (out / f).exists()]
        warned = [w for w in res.summary.get("warnings", []) if "could not be drawn" in w]
    return [f"job: missing {missing}"] if missing else [f"job: {w}" for w in warned]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("-n", type=int, default=200, help="number of random recordings")
    ap.add_argument("--quick", action="store_true", help="24 smaller recordings")
    ap.add_argument("--only", type=int, nargs="*", default=None, help="measure only these recording numbers")
    ap.add_argument("--start", type=int, default=0, help="first recording number (to split a run)")
    ap.add_argument("--full", action="store_true",
                    help="also run the whole job on each recording (written as a TIFF with its recording.toml): "
                         "pipeline.analyze, the theory link, every figure and the result folder; an exception "
                         "there is an internal error too")
    args = ap.parse_args(argv)
    n = 24 if args.quick else args.n
    warnings.filterwarnings("ignore")
    tally = {"ok": 0, "bad": 0, "error": 0}
    by_kind: dict = {}
    zerrs: dict = {}
    n_long = 0
    t_start = time.perf_counter()
    for i in range(args.start, n):
        # one generator per recording: any subset (--start, --only) draws the same cases
        rng = np.random.default_rng([args.seed, i])
        u = i % 8
        kind = "foreign" if u in (0, 1, 2) else ("long" if u in (3, 7) and not args.quick else "train")
        if args.quick and u == 7:
            kind = "long"
        if args.only is not None and i not in args.only:
            continue
        t0 = time.perf_counter()
        try:
            if kind == "foreign":
                case = draw_foreign(rng, i)
            else:
                case = draw_train(rng, i, kind == "long", args.quick)
            m = measure_recording(ArrayRecording(case["frames"], PX, DT), sliding_sign=case["sign"], progress=False,
                                  workers=1)
            ok, probs, zerr = check(case, m)
            if args.full:
                probs += _full_job(case)
                ok = ok and not any(p.startswith("job:") for p in probs)
        except Exception as exc:  # an internal error: report it and go on
            tally["error"] += 1
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            print(f"ERR {kind:7s} #{i}: {type(exc).__name__}: {exc} ({tb.filename}:{tb.lineno})", flush=True)
            continue
        n_long += kind == "long"
        tally["ok" if ok else "bad"] += 1
        by_kind.setdefault(kind, [0, 0])
        by_kind[kind][0] += ok
        by_kind[kind][1] += 1
        zerrs.setdefault(kind, []).extend(zerr)
        print(f"{'ok ' if ok else 'BAD'} {kind:7s} #{i:3d} {case['desc']} -> {len(m.waves)} found "
              f"({time.perf_counter() - t0:.1f} s){'; ' + '; '.join(probs) if probs else ''}", flush=True)
    print()
    print(f"{n - args.start} recordings ({n_long} long trains): {tally['ok']} ok, {tally['bad']} wrong, "
          f"{tally['error']} internal errors; {time.perf_counter() - t_start:.0f} s")
    for k, (a, b) in sorted(by_kind.items()):
        z = np.abs(np.array(zerrs.get(k, []), float))
        z = z[np.isfinite(z)]
        zt = f"zone width error median {100 * np.median(z):.1f} %, worst {100 * np.max(z):.1f} %" if z.size else ""
        print(f"  {k:7s}: {a}/{b} ok; {zt}")
    return 0 if tally["bad"] == 0 and tally["error"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
