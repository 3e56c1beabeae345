"""``detwave theory``: the elastodynamic theory of detachment waves from the shell.

Sub-commands: ``solve`` (fields of one wave, optional CSV), ``existence``
(existence boundary of both branches, or a verdict for one wave), ``sif``
(stress intensity factors at both edges), ``process-zone``, ``phase`` (phase
diagram numbers) and ``figures`` (the paper's theory figures as PNG).
Lab units on the command line (µm, MPa); the theory itself is dimensionless.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from ..errors import OutputError, ParameterError

_EPILOG = """\
examples:
  detwave theory solve --nu 0.35 --v0-over-c 0.1 --tau-r-over-g 0.5 --sigma-r-over-g 0.1 --csv fields.csv
  detwave theory existence --nu 0.35 --sigma-r-over-g 0.1
  detwave theory existence --nu 0.35 --v0-over-c -0.2 --tau-r-over-g 0.6
  detwave theory sif --nu 0.46 --v0-over-c 0.1 --tau-r-over-g 0.5 --dx-um 80 --shear-modulus-mpa 0.5
  detwave theory process-zone --nu 0.2 0.35 0.5 --xi 1.5 2 3
  detwave theory phase --dx-um 80 --shear-modulus-mpa 0.5 --toughness-pa-sqrt-m 200
  detwave theory figures --out figs
"""


def _number(text: str) -> float:
    # non-finite values pass here and are rejected in _checked() with the flag's
    # name, so that the dispatcher prints one line (argparse would print usage)
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def _checked(run):
    """Wrap a sub-command: reject NaN/inf in any numeric option, naming the flag."""

    def wrapper(args) -> int:
        for dest, value in vars(args).items():
            values = value if isinstance(value, list) else [value]
            for x in values:
                if isinstance(x, float) and not math.isfinite(x):
                    raise ParameterError("--" + dest.replace("_", "-"), f"must be a finite number, got {x!r}")
        return run(args)

    wrapper.__name__ = run.__name__
    wrapper.__doc__ = run.__doc__
    return wrapper


def _wave_args(p, need_v=True):
    p.add_argument("--nu", type=_number, default=0.5, help="Poisson ratio in [0, 0.5] (default 0.5)")
    p.add_argument("--v0-over-c", type=_number, required=need_v, metavar="X",
                   help="signed V0/c, 0 < |V0/c| < 1; the sign is the branch (+: Schallamach, −: separation)")
    p.add_argument("--tau-r-over-g", type=_number, required=need_v, metavar="X",
                   help="remote shear stress over the shear modulus G")
    p.add_argument("--sigma-r-over-g", type=_number, default=0.0, metavar="X",
                   help="remote normal stress over G (default 0)")


def register(subparsers) -> None:
    """Add the ``theory`` subcommand (with its sub-commands) to ``detwave``."""
    p = subparsers.add_parser(
        "theory",
        help="elastodynamic theory: fields, existence, SIFs, process zone, phase diagram, figures",
        description="Exact solutions of the detachment-wave integral equations (every Poisson "
        "ratio) and the quantities derived from them. Stresses are in units of G, lengths "
        "of the unit slip Δx unless a lab-unit option is given.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="theory_command", metavar="WHAT")
    sub.required = True

    s = sub.add_parser("solve", help="fields of one wave (summary; --csv for the profiles)")
    _wave_args(s)
    s.add_argument("--method", choices=("exact", "jacobi"), default="exact")
    s.add_argument("--n-terms", type=int, default=8, metavar="N", help="Jacobi terms (method jacobi)")
    s.add_argument("--n", type=int, default=401, metavar="N", help="points per zone in the CSV (default 401)")
    s.add_argument("--csv", metavar="FILE",
                   help="write eta, p, Φ, Ψ, velocities, tractions, displacements ('-': standard output)")
    s.set_defaults(func=_checked(_run_solve))

    e = sub.add_parser("existence", help="existence boundary of both branches, or one wave's verdict")
    e.add_argument("--nu", type=_number, default=0.5, help="Poisson ratio (default 0.5)")
    e.add_argument("--sigma-r-over-g", type=_number, default=0.0, metavar="X")
    e.add_argument("--v0-over-c", type=_number, metavar="X", help="check one wave (with --tau-r-over-g)")
    e.add_argument("--tau-r-over-g", type=_number, nargs="+", metavar="X",
                   help="τ_r/G value(s); default 21 values from 0 to 1.3")
    e.add_argument("--tip-zone", type=_number, default=None, metavar="D",
                   help="relative tip-zone size δ of the admissibility rule (default 0.01)")
    e.add_argument("--condition", choices=("slip", "gap", "both"), default="slip",
                   help="slip: u_x'/V0 >= 0 (the paper's rule, default); gap: the zone is open "
                        "(-u_z >= 0, sigma tension positive); both")
    e.add_argument("--csv", metavar="FILE", help="write the boundary table ('-': standard output)")
    e.set_defaults(func=_checked(_run_existence))

    k = sub.add_parser("sif", help="exact stress intensity factors at both edges")
    _wave_args(k)
    k.add_argument("--dx-um", type=_number, metavar="UM", help="unit slip Δx (µm), for Pa·√m values")
    k.add_argument("--shear-modulus-mpa", type=_number, metavar="MPA", help="G (MPa), for Pa·√m values")
    k.set_defaults(func=_checked(_run_sif))

    z = sub.add_parser("process-zone", help="process-zone size r_c/Δx for cut-off stresses ξ = σ/σ_r")
    z.add_argument("--nu", type=_number, nargs="+", default=[0.2, 0.35, 0.5])
    z.add_argument("--xi", type=_number, nargs="+", default=[1.5, 2.0, 3.0])
    z.add_argument("--v0-over-c", type=_number, default=0.1, metavar="X", help="default 0.1 (α = π/10)")
    z.add_argument("--tau-r-over-g", type=_number, default=0.5, metavar="X", help="default 0.5")
    z.add_argument("--sigma-r-over-g", type=_number, default=0.1, metavar="X", help="default 0.1")
    z.set_defaults(func=_checked(_run_process_zone))

    h = sub.add_parser("phase", help="phase diagram: wave and crack thresholds, Δx_C")
    h.add_argument("--dx-scaled", type=_number, nargs="+", metavar="D", help="Δx (G/Γ)² value(s)")
    h.add_argument("--dx-um", type=_number, metavar="UM", help="unit slip Δx (µm)")
    h.add_argument("--shear-modulus-mpa", type=_number, metavar="MPA")
    h.add_argument("--toughness-pa-sqrt-m", type=_number, metavar="K", help="interface toughness Γ (Pa·√m)")
    h.set_defaults(func=_checked(_run_phase))

    f = sub.add_parser("figures", help="write the paper's theory figures as PNG")
    f.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    f.add_argument("--only", nargs="+", metavar="NAME", help="subset of the figure names")
    f.add_argument("--dpi", type=int, default=100)
    f.add_argument("--force", action="store_true", help="replace figures that already exist in DIR")
    f.set_defaults(func=_checked(_run_figures))


# --------------------------------------------------------------------------- helpers
def _write_csv(df, path) -> None:
    """The table as CSV: ``-`` is standard output; a file is written whole or not at all."""
    if str(path) == "-":
        df.to_csv(sys.stdout, index=False, float_format="%.12g")
        return
    path = Path(path)
    if not path.parent.exists():
        raise OutputError(path, "the folder for the CSV file does not exist")
    if path.exists() and not path.is_file():
        raise OutputError(path, "exists and is not a file")
    tmp = path.with_name(f".{path.name}.detwave-tmp-{os.getpid()}")
    try:
        df.to_csv(tmp, index=False, float_format="%.12g")
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(path, f"cannot write the CSV file ({exc.strerror or exc})") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    print(f"wrote {path}", file=sys.stderr)


def _print(text: str, args=None) -> None:
    """Text for the reader: on standard output, unless the CSV goes there (``--csv -``)."""
    to_stderr = args is not None and str(getattr(args, "csv", None) or "") == "-"
    print(text, file=sys.stderr if to_stderr else sys.stdout)


# --------------------------------------------------------------------------- sub-commands
def _run_solve(args) -> int:
    import numpy as np
    import pandas as pd

    from theory import existence, sif, solve

    if args.n < 3:
        raise ParameterError("--n", "needs at least 3 points per zone")
    sol = solve(args.nu, args.v0_over_c, args.tau_r_over_g, args.sigma_r_over_g,
                method=args.method, n_terms=args.n_terms)
    pr = sol.params
    ok = existence.is_admissible(args.v0_over_c, args.tau_r_over_g, args.nu, args.sigma_r_over_g)
    mg = existence.margin(args.v0_over_c, args.tau_r_over_g, args.nu, args.sigma_r_over_g)
    lines = [
        f"{sol!r}",
        f"branch {pr.branch}   alpha = {pr.alpha:.6g}   a = tan(alpha/2) = {pr.a:.6g}",
        f"k1 = {pr.k1:.6g}   k2 = {pr.k2:.6g}   m = {pr.m:.6g}   omega = {pr.omega:.6g}",
        f"admissible (u_x'/V0 >= 0): {ok}   margin (max|V0/c| - |V0/c|): {mg:.6g}",
    ]
    si = sol.side_integrals()
    lines.append(f"side integrals: int Phi = {si[0]:.3e}, int Psi = {si[1]:.12g} "
                 f"(pi V0/(a c) = {math.pi * pr.v0_over_c / pr.a:.12g})")
    _print("\n".join(lines), args)
    _print(sif.edges_table(args.v0_over_c, args.tau_r_over_g, args.nu, args.sigma_r_over_g)
           .to_string(index=False, float_format=lambda x: f"{x:.6g}"), args)
    if args.csv:
        alpha = pr.alpha
        inside = (1 - 1e-6) * alpha * np.sin(np.linspace(-np.pi / 2, np.pi / 2, args.n))
        out = alpha + (np.pi - alpha) * np.linspace(1e-6, 1.0, args.n)
        eta = np.concatenate([-out[::-1], inside, out])
        p = pr.p_from_eta(eta)
        df = pd.DataFrame({
            "eta": eta, "eta_over_alpha": eta / alpha, "p": p,
            "phi": sol.phi(p), "psi": sol.psi(p),
            "ux_dot_over_v0": sol.ux_velocity_over_v0(p), "uz_dot_over_v0": sol.uz_velocity_over_v0(p),
            "sigma_over_g": sol.sigma_over_g(p), "tau_over_g": sol.tau_over_g(p),
            "ux_over_dx": sol.ux_over_dx(p), "uz_over_dx": sol.uz_over_dx(p),
        })
        _write_csv(df, args.csv)
    return 0


def _run_existence(args) -> int:
    import numpy as np

    from theory import existence

    kw = {} if args.tip_zone is None else {"tip_zone": args.tip_zone}
    kw["condition"] = args.condition
    if args.v0_over_c is not None:
        if not args.tau_r_over_g or len(args.tau_r_over_g) != 1:
            raise ParameterError("--tau-r-over-g", "give exactly one value with --v0-over-c")
        tau = args.tau_r_over_g[0]
        ok = existence.is_admissible(args.v0_over_c, tau, args.nu, args.sigma_r_over_g, **kw)
        mg = existence.margin(args.v0_over_c, tau, args.nu, args.sigma_r_over_g, **kw)
        lo, hi = existence.tau_range(args.v0_over_c, args.nu, args.sigma_r_over_g, **kw)
        branch = "+" if args.v0_over_c > 0 else "-"
        s1, s2 = existence.v0_over_c_interval(tau, args.nu, args.sigma_r_over_g, branch=branch, **kw)
        w = existence.classify(args.v0_over_c, tau, nu=args.nu, sigma_r_over_g=args.sigma_r_over_g,
                               tip_length_over_dx=None if args.tip_zone is None else args.tip_zone / 2)
        _print(f"branch {branch}  V0/c = {args.v0_over_c:g}  tau_r/G = {tau:g}  nu = {args.nu:g}  "
               f"sigma_r/G = {args.sigma_r_over_g:g}  condition {args.condition}\n"
               f"admissible: {ok}\nmargin (units of V0/c): {mg:.6g}\n"
               f"slip ok: {w.slip_ok}  gap ok: {w.gap_ok}  binding: {w.binding}  "
               f"min gap/dx: {w.min_gap_over_dx:.6g}\nverdict: {w.sentence}\n"
               f"admissible |V0/c| at this tau_r: [{float(s1):.6g}, {float(s2):.6g}]\n"
               f"admissible tau_r/G at this V0/c: [{float(lo):.6g}, {float(hi):.6g}]")
        return 0
    tau = np.linspace(0.0, 1.3, 21) if not args.tau_r_over_g else np.asarray(args.tau_r_over_g, float)
    df = existence.boundary(tau, args.nu, args.sigma_r_over_g, **kw)
    _print(f"existence boundary ({args.condition}), nu = {args.nu:g}, sigma_r/G = {args.sigma_r_over_g:g} "
           f"(admissible: inner <= |V0/c| <= max)", args)
    _print(df.to_string(index=False, float_format=lambda x: f"{x:.6g}"), args)
    if args.csv:
        _write_csv(df, args.csv)
    return 0


def _run_sif(args) -> int:
    from theory import sif

    t = sif.edges_table(args.v0_over_c, args.tau_r_over_g, args.nu, args.sigma_r_over_g)
    have = [args.dx_um is not None, args.shear_modulus_mpa is not None]
    if any(have) and not all(have):
        raise ParameterError("--dx-um" if not have[0] else "--shear-modulus-mpa",
                             "give both --dx-um and --shear-modulus-mpa for Pa·√m values")
    if all(have):
        scale = args.shear_modulus_mpa * 1e6 * math.sqrt(math.pi * args.dx_um * 1e-6 / 2)
        t["KI_pa_sqrt_m"] = t.KI_hat * scale
        t["KII_pa_sqrt_m"] = t.KII_hat * scale
    _print("K = K_I + i K_II, sigma + i tau ~ K (r/dx)^(i eps)/sqrt(2 pi r); *_hat = K/(G sqrt(pi dx/2))")
    _print(t.to_string(index=False, float_format=lambda x: f"{x:.6g}"))
    return 0


def _run_process_zone(args) -> int:
    from theory import process_zone

    t = process_zone.process_zone_table(args.nu, tuple(args.xi), args.v0_over_c, args.tau_r_over_g,
                                        args.sigma_r_over_g)
    _print("r_c/dx: extent ahead of the leading edge where sigma >= xi sigma_r")
    _print(t.to_string(index=False, float_format=lambda x: f"{x:.6g}"))
    return 0


def _run_phase(args) -> int:
    import numpy as np

    from theory import phase

    lines = [f"critical slip D_C = dx_C (G/Gamma)^2 = pi/32 = {phase.critical_slip():.6g}; "
             f"existence limit tau_r/G = 4/pi = {phase.EXISTENCE_LIMIT:.6g}"]
    d = [] if not args.dx_scaled else list(args.dx_scaled)
    dims = [args.dx_um, args.shear_modulus_mpa, args.toughness_pa_sqrt_m]
    if any(x is not None for x in dims):
        if not all(x is not None for x in dims):
            raise ParameterError("--toughness-pa-sqrt-m",
                                 "give --dx-um, --shear-modulus-mpa and --toughness-pa-sqrt-m together")
        g = args.shear_modulus_mpa * 1e6
        dxc = phase.critical_slip_m(g, args.toughness_pa_sqrt_m)
        lines.append(f"dx_C = {dxc * 1e6:.6g} um for G = {args.shear_modulus_mpa:g} MPa, "
                     f"Gamma = {args.toughness_pa_sqrt_m:g} Pa sqrt(m)")
        d.append(args.dx_um * 1e-6 * (g / args.toughness_pa_sqrt_m) ** 2)
    for di in d:
        tw, tc = phase.thresholds(di)
        mode = phase.onset_mode(np.array([di]))[0]
        lines.append(f"D = {di:.6g}: wave threshold tau_r/G = {tw:.6g}, crack threshold {tc:.6g} "
                     f"-> onset: {mode}")
    _print("\n".join(lines))
    return 0


def _run_figures(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from theory import figures

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise OutputError(out, "exists and is not a folder")
    names = args.only or list(figures.FIGURES)
    there = [n for n in names if (out / f"{n}.png").exists()]
    if there and not args.force:
        raise OutputError(out, f"already holds {', '.join(f'{n}.png' for n in there[:3])}"
                               f"{' …' if len(there) > 3 else ''}: give --force to replace them")
    try:
        paths = figures.save_all(out, args.only, dpi=args.dpi)
    except OSError as exc:
        raise OutputError(out, f"cannot write the figures ({exc.strerror or exc})") from None
    for pth in paths:
        _print(str(pth))
    return 0
