"""Convergence of the paper's Jacobi scheme to the exact Riemann--Hilbert solution.

Prints, for nu = 0.2 and 0.35 and alpha = pi/40, pi/10, pi/4, pi/2 ('+'
branch, V0/c = alpha/pi, tau_r/G = 0.5, sigma_r/G = 0.1, i.e. tau_r = 5 sigma_r
as in the paper), the max over |p| < 1 of |Phi_n - Phi| sqrt(1-p^2) and
|Psi_n - Psi| sqrt(1-p^2), relative to max |chi sqrt(1-p^2)|, versus the
number of terms n = 1..16; then the fitted rate per term and tan(alpha/4).

Usage: python scripts/theory_convergence.py [--tau 0.5] [--sigma 0.1]
"""
import argparse
import math

import numpy as np

from theory import solve


def table(nu, tau, sig, alphas, ns, p):
    wt = np.sqrt(1 - p * p)
    rows = {}
    for alpha in alphas:
        r = alpha / math.pi
        ex = solve(nu, r, tau, sig)
        c_ex = ex.chi(p) * wt
        scale = np.max(np.abs(c_ex))
        e_phi, e_psi = [], []
        for n in ns:
            c = solve(nu, r, tau, sig, method="jacobi", n_terms=n).chi(p) * wt
            e_phi.append(np.max(np.abs(c.real - c_ex.real)) / scale)
            e_psi.append(np.max(np.abs(c.imag - c_ex.imag)) / scale)
        rows[alpha] = (np.array(e_phi), np.array(e_psi))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tau", type=float, default=0.5)
    ap.add_argument("--sigma", type=float, default=0.1)
    args = ap.parse_args(argv)
    alphas = [math.pi / 40, math.pi / 10, math.pi / 4, math.pi / 2]
    names = ["pi/40", "pi/10", "pi/4", "pi/2"]
    ns = list(range(1, 17))
    p = np.linspace(-1, 1, 4003)[1:-1]
    for nu in (0.2, 0.35):
        rows = table(nu, args.tau, args.sigma, alphas, ns, p)
        print(f"\nnu = {nu}: relative weighted max error, Phi | Psi")
        print("  n | " + " | ".join(f"{nm:^19s}" for nm in names))
        for i, n in enumerate(ns):
            cells = [f"{rows[a][0][i]:8.1e} {rows[a][1][i]:8.1e}" for a in alphas]
            print(f"{n:3d} | " + " | ".join(f"{c:^19s}" for c in cells))
        print("rate per term (geometric fit of max(Phi,Psi) error above 1e-13) vs tan(alpha/4):")
        for a, nm in zip(alphas, names):
            e = np.maximum(*rows[a])
            ok = e > 1e-13
            ok[:2] = False  # pre-asymptotic
            if ok.sum() >= 2:
                slope = np.polyfit(np.array(ns)[ok], np.log(e[ok]), 1)[0]
                print(f"  alpha = {nm:5s}: fitted {math.exp(slope):.4f}   tan(alpha/4) = {math.tan(a / 4):.4f}")
            else:
                print(f"  alpha = {nm:5s}: converged to round-off by n = 3")
    # the paper's claim: n = 2 suffices when a << 1 (checked at nu = 0.5 in the paper)
    print("\npaper's claim 'n = 2 suffices for a << 1' (relative weighted error at n = 2):")
    for nu in (0.5, 0.35, 0.2):
        rows = table(nu, args.tau, args.sigma, alphas, [2], p)
        print(f"  nu = {nu}: " + ", ".join(
            f"alpha={nm}: {max(rows[a][0][0], rows[a][1][0]):.1e}" for a, nm in zip(alphas, names)))


if __name__ == "__main__":
    main()
