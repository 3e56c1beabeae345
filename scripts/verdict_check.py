#!/usr/bin/env python
"""Verdict classes against the truth: is a confident verdict ever wrong?

Random synthetic recordings (pipeline.synth) of waves of either branch whose
τ_r/G spans the existence domain's boundary (ν = 0.46), each analysed twice
by ``pipeline.analyze``: with its shear-force trace and without it (τ_r/G then
comes from the slip profile, or is missing). Every wave's class (yes / no /
marginal / undecided) is compared with the theory's verdict on the true
parameters (truth.json ``theory_admissible``). The product's promise: a
``yes`` or ``no`` is right; where the errors cannot decide, the class says so.

Usage: ``python scripts/verdict_check.py [N] [SEED]`` (default 24 recordings).
Prints one line per wave and the table of classes against the truth.
"""
from __future__ import annotations

import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

import pipeline
from pipeline.synth import SynthConfig, write
from pipeline.synth import WaveSpec

NU = 0.46


def _config(rng: np.random.Generator, seed: int) -> SynthConfig:
    branch = str(rng.choice(["+", "-"]))
    c = float(rng.choice([0.03, 0.05, 0.1])) * (1 if branch == "+" else -1)
    v0_over_c = float(np.exp(rng.uniform(np.log(0.02), np.log(0.3))))
    v0 = abs(c) * v0_over_c
    dx = float(rng.uniform(30e-6, 60e-6))
    dt = float(rng.choice([1e-4, 2e-4]))
    view = 384 * 2.8e-6
    cross = view / abs(c)                  # time a wave takes to cross the view
    t1 = 0.6 * cross + 4 * dt
    t2 = t1 + max(dx / v0, 1.2 * cross)
    n_frames = int((t2 + 0.6 * cross) / dt) + 4
    # τ_r/G on both sides of the boundary, denser near it
    taus = [float(np.clip(rng.normal(1.1, 0.25), 0.1, 1.27)) for _ in range(2)]
    waves = [WaveSpec(branch, c, dx, t_cross_s=t, tau_r_over_g=tau) for t, tau in zip((t1, t2), taus)]
    return SynthConfig(n_frames=min(n_frames, 1500), frame_interval_s=dt, v0_m_s=v0, waves=waves, nu=NU,
                       sigma_r_over_g=0.0, seed=seed)


def main(n: int = 24, seed: int = 11) -> int:
    rng = np.random.default_rng(seed)
    table: Counter = Counter()
    wrong = 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            cfg = _config(rng, seed * 1000 + i)
            for force in (True, False):
                folder = Path(tmp) / f"rec{i}_{int(force)}"
                truth = write(cfg, folder, fmt="tiff", shear_force=force)
                res = pipeline.analyze(folder, progress=False, workers=2, sigma_r_over_g=cfg.sigma_r_over_g)
                by_time = sorted(truth["waves"], key=lambda w: w["t_first_s"])
                for row in res.waves.to_dict("records"):
                    tw = min(by_time, key=lambda w: abs(w["t_first_s"] - row["t_first_s"]))
                    truth_ok = bool(tw["theory_admissible"])
                    cls = row["admissible"]
                    bad = (cls == "yes" and not truth_ok) or (cls == "no" and truth_ok)
                    wrong += bad
                    table[("force" if force else "no force", cls, truth_ok)] += 1
                    print(f"{'WRONG' if bad else 'ok   '} rec {i:2d} {'force' if force else 'fit  '} "
                          f"wave {row['wave_id']} {row['branch']} V0/c={row['v0_over_c']:+.3f} "
                          f"tau true {tw['tau_r_over_g']:.3f} used {row['tau_r_over_g_used']:.3f}"
                          f"±{row['tau_r_over_g_used_stderr']:.2g} -> {cls:9s} p={row['p_admissible']:.3f} "
                          f"(truth {'admissible' if truth_ok else 'not admissible'})", flush=True)
    print("\nclass counts (rows: how τ_r/G was known; columns: truth admissible / not):")
    print(f"{'':10s} {'class':10s} {'truth yes':>10s} {'truth no':>10s}")
    for src in ("force", "no force"):
        for cls in ("yes", "no", "marginal", "undecided"):
            print(f"{src:10s} {cls:10s} {table[(src, cls, True)]:10d} {table[(src, cls, False)]:10d}")
    print(f"\nconfident verdicts that are wrong: {wrong}")
    return 1 if wrong else 0


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:3]]
    sys.exit(main(*args))
