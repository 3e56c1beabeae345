"""Benchmark: exact solve + evaluation of every field at 10^6 points.

Prints wall times (best of 3) for nu = 0.35 and nu = 0.5 ('+' branch,
V0/c = 0.1, tau_r/G = 0.5, sigma_r/G = 0.1): solve(), velocities (Phi, Psi
on |p| < 1), tractions (sigma, tau on |p| > 1, eta grid), displacements
(u_x, u_z; "ux 1st" includes building the antiderivative table on first
use) and the eta-based evaluation of all six fields on (-pi, pi].

Usage: python scripts/bench_theory_solve.py [--n 1000000] [--cpu]
"""
import argparse
import time

import numpy as np

from theory import solve


CLOCK = time.perf_counter


def best(f, repeat=3):
    t = []
    for _ in range(repeat):
        t0 = CLOCK()
        f()
        t.append(CLOCK() - t0)
    return min(t)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--cpu", action="store_true",
                    help="report process CPU time instead of wall time (useful on a loaded machine)")
    args = ap.parse_args(argv)
    global CLOCK
    if args.cpu:
        CLOCK = time.process_time
    n = args.n
    p_in = np.linspace(-1, 1, n + 2)[1:-1]
    eta = np.linspace(-np.pi, np.pi, n)
    print(f"{n} points, {'CPU' if args.cpu else 'wall'} times in s (best of 3)")
    print(f"{'nu':>5} {'solve':>8} {'phi+psi':>8} {'sig+tau':>8} {'ux+uz':>8} {'ux 1st':>8} {'all6(eta)':>9}")
    for nu in (0.35, 0.5):
        t_solve = best(lambda: solve(nu, 0.1, 0.5, 0.1))
        sol = solve(nu, 0.1, 0.5, 0.1)
        t_vel = best(lambda: (sol.phi(p_in), sol.psi(p_in)))
        p_out = sol.params.p_from_eta(eta)
        t_str = best(lambda: (sol.sigma_over_g(p_out), sol.tau_over_g(p_out)))
        fresh = solve(nu, 0.1, 0.5, 0.1)
        t0 = CLOCK()
        fresh.ux_over_dx(p_in)
        t_first = CLOCK() - t0
        t_disp = best(lambda: (sol.ux_over_dx(p_in), sol.uz_over_dx(p_in)))

        def all6():
            for f in (sol.phi_eta, sol.psi_eta, sol.sigma_over_g_eta, sol.tau_over_g_eta,
                      sol.ux_over_dx_eta, sol.uz_over_dx_eta):
                f(eta)

        t_all = best(all6)
        print(f"{nu:5.2f} {t_solve:8.5f} {t_vel:8.3f} {t_str:8.3f} {t_disp:8.3f} {t_first:8.3f} {t_all:9.3f}")


if __name__ == "__main__":
    main()
