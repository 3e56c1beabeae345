"""Tables of docs/theory.md §10a–10c: the gap condition, the tip length, the numerical edges.

Usage: python scripts/theory_gap_tables.py
"""
import math
import time
import warnings

import numpy as np

from theory import existence as ex
from theory import solve


def min_sigma(v, tau, nu, lo=-1.0, hi=1.0):
    """Smallest σ_r/G at which the zone of (V0/c, τ_r/G) is open (bisection; the opening is linear in σ_r)."""
    f = lambda s: ex.is_admissible(v, tau, nu, s, condition="gap")  # noqa: E731
    if not f(hi):
        return float("nan")
    if f(lo):
        return lo
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if f(mid) else (mid, hi)
    return hi


def main():
    print("minimum sigma_r/G for an open zone (tau_r/G = 0.5 unless stated)")
    print("| nu | |V0/c| | '+' | '-' | '+' tau=0.2 | '-' tau=0.2 | '+' tau=0.9 | '-' tau=0.9 |")
    for nu in (0.5, 0.46, 0.35, 0.2):
        for s in (0.05, 0.1, 0.3):
            cells = [min_sigma(b * s, t, nu) for t in (0.5, 0.2, 0.9) for b in (1, -1)]
            print(f"| {nu} | {s} | " + " | ".join(f"{c:+.4f}" for c in cells) + " |")
    print("\nlargest |V0/c| admitted by slip / gap / both, tau_r/G = 0.5, per branch")
    print("| nu | sigma_r/G | '+' slip | gap | both | '-' slip | gap | both |")
    for nu in (0.5, 0.46, 0.35, 0.2):
        for sig in (-0.05, 0.0, 0.05, 0.1):
            cells = [ex.max_abs_v0_over_c(0.5, nu, sig, branch=b, condition=c)
                     for b in ("+", "-") for c in ex.CONDITIONS]
            print(f"| {nu} | {sig} | " + " | ".join(f"{c:.4f}" for c in cells) + " |")
    print("\nlargest admissible tau_r/G (slip; the nose) versus the tip length l/dx (delta = 2l/dx), sigma_r = 0")
    ratios = (5e-5, 5e-4, 5e-3, 5e-2)
    print("| nu | oscillation zone 1-|p| | " + " | ".join(f"l/dx = {r:g}" for r in ratios) + " |")
    taus = np.linspace(0.0, 4 / np.pi, 600)
    for nu in (0.2, 0.35, 0.45, 0.46, 0.49):
        cells = []
        for r in ratios:
            m = ex.max_abs_v0_over_c(taus, nu, 0.0, branch="+", tip_zone=2 * r)
            cells.append(f"{taus[m > 0].max():.4f}" if np.any(m > 0) else "none")
        print(f"| {nu} | {ex.oscillation_zone(nu):.1e} | " + " | ".join(cells) + " |")
    print("\nflip of the verdict (condition both) within 10x of l/dx = 0.005, sigma_r/G = 0.1, '+' branch")
    print("| nu | V0/c | tau_r/G | admissible at 0.005 | l/dx at flip |")
    for nu, v, tau in ((0.2, 0.1, 0.55), (0.35, 0.1, 0.75), (0.45, 0.1, 0.9), (0.46, 0.1, 0.9), (0.49, 0.1, 1.0),
                       (0.35, 0.05, 0.96)):
        ok = ex.is_admissible(v, tau, nu, 0.1, condition="both", tip_zone=0.01)
        fl = ex.flip_tip_length(v, tau, nu=nu, sigma_r_over_g=0.1, tip_length_over_dx=0.005)
        print(f"| {nu} | {v} | {tau} | {ok} | {fl:.3g} |")
    print("\nJacobi convergence to n = 256 (relative weighted max |chi_n - chi| sqrt(1-p^2), nu = 0.35, "
          "tau = 0.5, sigma = 0.1)")
    warnings.simplefilter("ignore")
    p = np.linspace(-1, 1, 4003)[1:-1]
    wt = np.sqrt(1 - p * p)
    alphas = (math.pi / 10, math.pi / 2, 0.9 * math.pi)
    print("| n | alpha = pi/10 | pi/2 | 0.9 pi | seconds (3 solves + fields) |")
    for n in (16, 32, 64, 90, 100, 128, 160, 192, 256):
        t0 = time.perf_counter()
        cells = []
        for a in alphas:
            ref = solve(0.35, a / math.pi, 0.5, 0.1).chi(p) * wt
            got = solve(0.35, a / math.pi, 0.5, 0.1, method="jacobi", n_terms=n).chi(p) * wt
            cells.append(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))
        print(f"| {n} | " + " | ".join(f"{c:.1e}" for c in cells) + f" | {time.perf_counter() - t0:.2f} |")
    print("\nfirst displacement call (build + 1001 points u_x and u_z), best of 3")
    print("| |V0/c| | nu = 0.35 | nu = 0.5 |")
    for v in (0.9, 0.9999, 0.99999, 1 - 1e-9):
        cells = []
        for nu in (0.35, 0.5):
            best = 1e9
            for _ in range(3):
                t0 = time.perf_counter()
                sol = solve(nu, v, 1e-3, 0.1)
                pp = np.linspace(-0.999, 0.999, 1001)
                sol.ux_over_dx(pp), sol.uz_over_dx(pp)
                best = min(best, time.perf_counter() - t0)
            cells.append(f"{best * 1e3:.1f} ms")
        print(f"| {v} | " + " | ".join(cells) + " |")
    print("\nmargin on 2000 Monte-Carlo samples of one wave (nu = 0.46, V0/c = 0.1 +- 0.005, tau = 0.5 +- 0.02)")
    rng = np.random.default_rng(0)
    v = 0.1 + 0.005 * rng.standard_normal(2000)
    tau = 0.5 + 0.02 * rng.standard_normal(2000)
    for c in ex.CONDITIONS:
        ex.margin(0.1, 0.5, 0.46, condition=c)
        best = min(_timed(lambda: ex.margin(v, tau, 0.46, condition=c)) for _ in range(3))
        best_a = min(_timed(lambda: ex.is_admissible(v, tau, 0.46, condition=c)) for _ in range(3))
        print(f"| {c} | margin {best * 1e3:.0f} ms | is_admissible {best_a * 1e3:.0f} ms |")


def _timed(f):
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
