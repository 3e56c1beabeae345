#!/usr/bin/env python
"""Render the paper's theory figures as PNG (same as ``detwave theory figures``).

    python scripts/theory_figures.py [--out docs/figures/theory] [--only velZ velX] [--dpi 100]

Parameters: α = π/10 (V0/c = ±0.1), τ_r = 5σ_r with σ_r/G = 0.1, ν ∈ {0.2, 0.35, 0.5}
(see theory/figures.py).
"""
from __future__ import annotations

import argparse
import time

import matplotlib

matplotlib.use("Agg")

from theory import figures  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures/theory")
    ap.add_argument("--only", nargs="+", default=None, choices=list(figures.FIGURES))
    ap.add_argument("--dpi", type=int, default=100)
    args = ap.parse_args()
    for name in args.only or list(figures.FIGURES):
        t0 = time.perf_counter()
        (path,) = figures.save_all(args.out, [name], dpi=args.dpi)
        print(f"{path}  ({path.stat().st_size / 1024:.0f} KiB, {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
