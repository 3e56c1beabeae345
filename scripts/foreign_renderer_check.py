#!/usr/bin/env python
"""Random recordings from the second renderer (tests/foreign_render.py), measured against their truth.

Each recording has one wave (speed 0.5-40 px/frame, zone 20-80 px, slip 4-40 px,
either branch, zone depth and texture contrast drawn at random); a case is
"ok" when exactly that wave is found, on the right branch, |c| within 1 % and
Δx within 0.5 px. Usage: ``python scripts/foreign_renderer_check.py [SEED] [N]``.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from foreign_render import render  # noqa: E402

from pipeline.measure import ArrayRecording, measure_recording  # noqa: E402

PX, DT = 2.8e-6, 2e-4


def main(seed: int = 7, n: int = 16) -> int:
    rng = np.random.default_rng(seed)
    bad = 0
    for i in range(n):
        c = float(np.exp(rng.uniform(np.log(0.5), np.log(40))))
        zone, dx = float(rng.uniform(20, 80)), float(rng.uniform(4, 40))
        sign = int(rng.choice([1, -1]))
        depth, tex = float(rng.uniform(0.35, 0.8)), float(rng.uniform(0.03, 0.12))
        frames = render(c, dx, zone, sign=sign, seed=i + 100, depth=depth, texture=tex)
        m = measure_recording(ArrayRecording(frames, PX, DT), progress=False)
        found = [(r.branch, r.c_m_s / PX * DT, r.dx_um * 1e-6 / PX) for r in m.waves.itertuples()]
        ok = (len(found) == 1 and found[0][0] == ("+" if sign > 0 else "-")
              and abs(abs(found[0][1]) / c - 1) < 0.01 and abs(found[0][2] - dx) < 0.5)
        bad += not ok
        shown = ", ".join(f"{b} c={v:+.3f} dx={d:.2f}" for b, v, d in found) or "none"
        print(f"{'ok ' if ok else 'BAD'} c={sign * c:+7.2f} px/frame zone={zone:5.1f} dx={dx:5.1f} "
              f"depth={depth:.2f} texture={tex:.2f} frames={len(frames)} -> {shown}", flush=True)
    print(f"{n - bad}/{n} recordings measured right")
    return 1 if bad else 0


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:3]]
    sys.exit(main(*args))
