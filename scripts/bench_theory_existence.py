#!/usr/bin/env python
"""Timing of theory.existence (prints numbers; not a test).

Targets (issue 2): a full existence boundary (200 τ_r values) for one ν in
well under a second; a 200 × 200 (τ_r/G, V0/c) admissibility grid in under a
second. Each timing is the best of ``--repeat`` runs after one warm-up call.

    python scripts/bench_theory_existence.py [--repeat 5]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from theory import existence


def best(fn, repeat):
    fn()  # warm-up (caches, imports)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    tau = np.linspace(0.0, 1.3, 200)
    v = np.concatenate([-np.linspace(0.995, 0.005, 100), np.linspace(0.005, 0.995, 100)])
    print(f"{'nu':>5} {'sigma_r/G':>9} {'max_abs 200 (1 branch) s':>25} {'boundary 200 (both, both ends) s':>33} "
          f"{'grid 200x200 s':>15} {'is_admissible x1000 s':>22}")
    for nu, sig in ((0.5, 0.0), (0.35, 0.1), (0.2, 0.1), (0.0, 0.0)):
        t_max = best(lambda: existence.max_abs_v0_over_c(tau, nu, sig, branch="+"), args.repeat)
        t_bnd = best(lambda: existence.boundary(tau, nu, sig), args.repeat)
        t_grid = best(lambda: existence.admissibility_grid(tau, v, nu, sig), args.repeat)
        vv = np.linspace(0.01, 0.99, 1000)
        t_pt = best(lambda: existence.is_admissible(vv, 0.5, nu, sig), args.repeat)
        print(f"{nu:5.2f} {sig:9.2f} {t_max:25.3f} {t_bnd:33.3f} {t_grid:15.4f} {t_pt:22.4f}")
    # accuracy of the ν = 0.5 boundary against the root of tan x / x = 4G/(π τ_r)
    t = np.linspace(0.01, 1.27, 200)
    err = np.max(np.abs(existence.max_abs_v0_over_c(t) - existence.incompressible_max_abs_v0_over_c(t)))
    print(f"max |boundary - root of tan x/x = 4G/(pi tau_r)| over 200 tau_r (nu = 0.5): {err:.2e}")


if __name__ == "__main__":
    main()
