"""The paper's theory figures as matplotlib Figures (Agg backend, no pyplot state).

Every function returns a :class:`matplotlib.figure.Figure`; :func:`save_all`
writes them all as PNG. Unless stated otherwise the parameters are the
paper's: α = π/10 (``V0/c = ±0.1``), ``τ_r = 5σ_r`` with our choice
``σ_r/G = 0.1`` (``τ_r/G = 0.5``, inside the existence domain for every ν),
ν ∈ {0.2, 0.35, 0.5}.

Figures: :func:`bif_dig` (existence diagram, ν = 0.5), :func:`bif_dig_nu`
(its ν < 0.5 generalisation, both signs of σ_r), :func:`vel_z`, :func:`vel_x`,
:func:`norm_st`, :func:`shear_st`, :func:`interface_disp` (both branches),
:func:`process_zone`, :func:`phase_dig`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from . import existence as _ex
from . import phase as _phase
from . import process_zone as _pz

__all__ = ["SIGMA_R_OVER_G", "TAU_R_OVER_G", "V0_OVER_C", "NUS", "bif_dig", "bif_dig_nu", "vel_z",
           "vel_x", "norm_st", "shear_st", "interface_disp", "process_zone", "phase_dig",
           "FIGURES", "save_all"]

SIGMA_R_OVER_G = 0.1
TAU_R_OVER_G = 5 * SIGMA_R_OVER_G
V0_OVER_C = 0.1  # α = π |V0/c| = π/10
NUS = (0.2, 0.35, 0.5)
_COLORS = {0.0: "tab:purple", 0.2: "tab:red", 0.35: "tab:green", 0.45: "tab:orange", 0.5: "tab:blue"}


def _fig(w=6.4, h=4.4, **kw):
    fig = Figure(figsize=(w, h), layout="constrained", **kw)
    return fig


def _sol(nu, v=V0_OVER_C, tau=TAU_R_OVER_G, sig=SIGMA_R_OVER_G):
    from .solution import solve

    return solve(nu, v, tau, sig)


#: velocity figures stop at |η| = (1 − TIP_DRAW) α: closer to the edges the fields
#: are singular and, for ν < 0.5, oscillate in sign (see theory.existence)
TIP_DRAW = 1e-3


def _eta_inside(alpha, n=1201):
    # clustered towards the edges, edges excluded (fields are singular there)
    return (1 - TIP_DRAW) * alpha * np.sin(np.linspace(-np.pi / 2, np.pi / 2, n))


# --------------------------------------------------------------------------- existence
def bif_dig() -> Figure:
    """Fig. bifDig: admissible V0/c versus τ_r/G at ν = 0.5 (both branches)."""
    fig = _fig()
    ax = fig.add_subplot()
    tau = np.linspace(0.0, 1.4, 400)
    v = np.concatenate([-np.linspace(0.999, 0.001, 300), np.linspace(0.001, 0.999, 300)])
    grid = _ex.admissibility_grid(tau, v, 0.5)
    ax.contourf(tau, v, grid.astype(float), levels=[0.5, 1.5], colors=["#cfe3f3"])
    s = np.linspace(1e-4, 0.9999, 600)
    t_hi = _ex.tau_max_over_g(s, 0.5)
    ax.plot(t_hi, s, color="tab:blue", lw=2, label="+ branch (Schallamach), $c/V_0>0$")
    ax.plot(t_hi, -s, color="tab:orange", lw=2, label="− branch (separation), $c/V_0<0$")
    ax.axvline(4 / np.pi, ls="--", color="k", lw=1, label=r"$\tau_r/G = 4/\pi$")
    ax.axhline(0, color="0.5", lw=0.5)
    ax.set_xlabel(r"$\tau_r/G$")
    ax.set_ylabel(r"$V_0/c$")
    ax.set_xlim(0, 1.4)
    ax.set_ylim(-1, 1)
    ax.set_title(r"Existence of $\pm$ waves, $\nu=0.5$: $\tan x/x \leq 4G/(\pi\tau_r)$, $x=\pi|V_0/c|/2$",
                 fontsize=9)
    ax.text(0.3, 0.0, "admissible\n(between the curves)", ha="center", va="center", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    return fig


def bif_dig_nu(nus=(0.5, 0.45, 0.35, 0.2, 0.0), sigma_r_over_g=SIGMA_R_OVER_G) -> Figure:
    """Existence boundary for several ν: σ_r = 0 (left) and σ_r/G = ±0.1 (right)."""
    fig = _fig(10, 4.4)
    axs = fig.subplots(1, 2, sharey=True)
    s = np.concatenate([np.geomspace(1e-4, 0.01, 60), np.linspace(0.01, 0.9999, 500)])
    for ax, sig in zip(axs, (0.0, sigma_r_over_g)):
        for nu in nus:
            col = _COLORS.get(nu, None)
            tp = _ex.tau_max_over_g(s, nu, sig)
            tm = _ex.tau_max_over_g(-s, nu, sig)
            ax.plot(tp, s, color=col, lw=1.6, label=fr"$\nu={nu:g}$")
            ax.plot(tm, -s, color=col, lw=1.6)
        ax.axvline(4 / np.pi, ls="--", color="k", lw=0.8)
        ax.axhline(0, color="0.5", lw=0.5)
        ax.set_xlim(0, 1.4)
        ax.set_ylim(-1, 1)
        ax.set_xlabel(r"$\tau_r/G$")
        ax.set_title(fr"$\sigma_r/G = {sig:g}$ (tip zone $\delta={_ex.TIP_ZONE:g}$)", fontsize=9)
    axs[0].set_ylabel(r"$V_0/c$ (admissible: left of the curve)")
    axs[0].legend(fontsize=8, loc="lower left")
    return fig


def bif_dig_gap(cases=((0.46, 0.0), (0.46, 0.3), (0.35, 0.1))) -> Figure:
    """Existence diagram with each boundary: slip (solid), gap (dashed); admitted by both shaded."""
    fig = _fig(4.0 * len(cases), 4.4)
    axs = np.atleast_1d(fig.subplots(1, len(cases), sharey=True))
    tau = np.linspace(0.0, 1.3, 131)
    v = np.concatenate([-np.linspace(0.9999, 0.002, 200), np.linspace(0.002, 0.9999, 200)])
    for ax, (nu, sig) in zip(axs, cases):
        both = _ex.admissibility_grid(tau, v, nu, sig, condition="both")
        ax.contourf(tau, v, both.astype(float), levels=[0.5, 1.5], colors=["#cfe8cf"])
        for cond, ls in (("slip", "-"), ("gap", "--")):
            df = _ex.boundary(tau, nu, sig, condition=cond)
            for col, inner, c in (("v0_over_c_plus", "v0_over_c_plus_inner", "tab:blue"),
                                  ("v0_over_c_minus", "v0_over_c_minus_inner", "tab:orange")):
                ax.plot(df.tau_r_over_g, df[col], ls=ls, color=c, lw=1.4, label=f"{cond} {col[-5:].strip('_')}")
                ax.plot(df.tau_r_over_g, df[inner], ls=ls, color=c, lw=0.8)
        ax.axvline(4 / np.pi, ls=":", color="k", lw=0.8)
        ax.set_xlim(0, 1.3)
        ax.set_ylim(-1, 1)
        ax.set_xlabel(r"$\tau_r/G$")
        ax.set_title(fr"$\nu={nu:g}$, $\sigma_r/G={sig:g}$ (tension > 0)", fontsize=9)
    axs[0].set_ylabel(r"$V_0/c$ (shaded: slip and gap both hold)")
    axs[0].legend(fontsize=7, loc="lower left")
    return fig


# --------------------------------------------------------------------------- velocities
def vel_z(nus=NUS) -> Figure:
    """Fig. velZ: u̇_z/V0 in the detached zone versus η/α, with the stationary points."""
    fig = _fig()
    ax = fig.add_subplot()
    ins = ax.inset_axes([0.58, 0.58, 0.38, 0.36])
    alpha = np.pi * V0_OVER_C
    eta = _eta_inside(alpha)
    for nu in nus:
        sol = _sol(nu)
        y = sol.uz_velocity_over_v0_eta(eta)
        ax.plot(eta / alpha, y, color=_COLORS[nu], label=fr"$\nu={nu:g}$")
        ins.plot(eta / alpha, y, color=_COLORS[nu])
        i = np.flatnonzero(np.diff(np.sign(y[200:-200])) != 0) + 200
        if i.size:
            ins.plot(eta[i] / alpha, np.zeros(i.size), "o", color=_COLORS[nu], ms=4)
    ax.axhline(0, color="0.5", lw=0.5)
    ax.set_ylim(-15, 15)
    ins.set_xlim(-0.8, 0.2)
    ins.set_ylim(-0.6, 0.6)
    ins.axhline(0, color="0.5", lw=0.5)
    ins.tick_params(labelsize=7)
    ins.set_title("stationary points", fontsize=7)
    ax.set_xlabel(r"$\eta/\alpha$")
    ax.set_ylabel(r"$\dot u_z/V_0$")
    ax.set_title(fr"+ branch, $\alpha=\pi/10$, $\tau_r/G={TAU_R_OVER_G:g}$, $\sigma_r/G={SIGMA_R_OVER_G:g}$",
                 fontsize=9)
    ax.legend(loc="lower left", fontsize=8)
    return fig


def vel_x(nus=NUS) -> Figure:
    """Fig. velX: u̇_x/V0 in the detached zone versus η/α, inset near η ≈ 0.3α."""
    fig = _fig()
    ax = fig.add_subplot()
    ins = ax.inset_axes([0.35, 0.55, 0.3, 0.38])
    alpha = np.pi * V0_OVER_C
    eta = _eta_inside(alpha)
    for nu in nus:
        y = _sol(nu).ux_velocity_over_v0_eta(eta)
        ax.plot(eta / alpha, y, color=_COLORS[nu], label=fr"$\nu={nu:g}$")
        ins.plot(eta / alpha, y, color=_COLORS[nu])
    ax.set_ylim(0, 40)
    ins.set_xlim(0.2, 0.4)
    sel = (eta / alpha > 0.2) & (eta / alpha < 0.4)
    yy = _sol(0.5).ux_velocity_over_v0_eta(eta[sel])
    ins.set_ylim(yy.min() * 0.97, yy.max() * 1.03)
    ins.tick_params(labelsize=7)
    ins.set_title(r"near $\eta\approx0.3\alpha$", fontsize=7)
    ax.set_xlabel(r"$\eta/\alpha$")
    ax.set_ylabel(r"$\dot u_x/V_0$")
    ax.set_title(fr"+ branch, $\alpha=\pi/10$, $\tau_r/G={TAU_R_OVER_G:g}$, $\sigma_r/G={SIGMA_R_OVER_G:g}$",
                 fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    return fig


# --------------------------------------------------------------------------- stresses
def _eta_outside(alpha, n=1500):
    u = np.geomspace(1e-5, 1.0, n)
    right = alpha + (np.pi - alpha) * u
    # NaN separates the two sides so that no line is drawn across the detached zone
    return np.concatenate([-right[::-1], [np.nan], right])


def _nan_gap(f, eta):
    out = np.full(eta.shape, np.nan)
    ok = ~np.isnan(eta)
    out[ok] = f(eta[ok])
    return out


def norm_st(nus=NUS) -> Figure:
    """Fig. normSt: σ/σ_r along the interface (zero inside the detached zone)."""
    fig = _fig()
    ax = fig.add_subplot()
    alpha = np.pi * V0_OVER_C
    eta = _eta_outside(alpha)
    for nu in nus:
        y = _nan_gap(_sol(nu).sigma_over_g_eta, eta) / SIGMA_R_OVER_G
        ax.plot(eta / np.pi, y, color=_COLORS[nu], label=fr"$\nu={nu:g}$")
    ax.plot([-alpha / np.pi, alpha / np.pi], [0, 0], color="k", lw=2)
    ax.axhline(1, color="0.4", ls=":", lw=1)
    ax.set_ylim(-2, 8)
    ax.set_xlim(-1, 1)
    ax.set_xlabel(r"$\eta/\pi$")
    ax.set_ylabel(r"$\sigma/\sigma_r$")
    ax.set_title(fr"+ branch, $\alpha=\pi/10$, $\tau_r=5\sigma_r$, $\sigma_r/G={SIGMA_R_OVER_G:g}$", fontsize=9)
    ax.legend(fontsize=8)
    return fig


def shear_st(nus=NUS) -> Figure:
    """Fig. shearSt: τ/τ_r along the interface, insets at both edges."""
    fig = _fig(8, 4.6)
    gs = fig.add_gridspec(2, 3)
    ax = fig.add_subplot(gs[:, :2])
    axl = fig.add_subplot(gs[0, 2])
    axr = fig.add_subplot(gs[1, 2])
    alpha = np.pi * V0_OVER_C
    eta = _eta_outside(alpha)
    for nu in nus:
        y = _nan_gap(_sol(nu).tau_over_g_eta, eta) / TAU_R_OVER_G
        for a_ in (ax, axl, axr):
            a_.plot(eta / np.pi, y, color=_COLORS[nu], label=fr"$\nu={nu:g}$")
    for a_ in (ax, axl, axr):
        a_.axhline(1, color="0.4", ls=":", lw=1)
        a_.axhline(0, color="0.6", lw=0.5)
    ax.plot([-alpha / np.pi, alpha / np.pi], [0, 0], color="k", lw=2)
    ax.set_ylim(-8, 8)
    ax.set_xlim(-1, 1)
    axl.set_xlim(-0.5, -0.1)
    axl.set_ylim(0, 6)
    axr.set_xlim(0.1, 0.8)
    axr.set_ylim(-2, 1.2)
    axl.set_title(r"trailing side $\eta<-\alpha$", fontsize=8)
    axr.set_title(r"leading side $\eta>\alpha$", fontsize=8)
    for a_ in (axl, axr):
        a_.tick_params(labelsize=7)
    ax.set_xlabel(r"$\eta/\pi$")
    axr.set_xlabel(r"$\eta/\pi$", fontsize=8)
    ax.set_ylabel(r"$\tau/\tau_r$")
    ax.set_title(fr"+ branch, $\alpha=\pi/10$, $\tau_r/G={TAU_R_OVER_G:g}=5\sigma_r/G$", fontsize=9)
    ax.legend(fontsize=8, loc="lower left")
    return fig


# --------------------------------------------------------------------------- displacements
def interface_disp(nu=0.5, times=(0.0, 0.5, 1.0, 1.5, 2.0)) -> Figure:
    """Fig. interfaceDisp: u_x/Δx versus x/Δx at several t/t0 (t0 = Δx/|c|), both branches."""
    fig = _fig(10, 4.2)
    axs = fig.subplots(1, 2, sharey=True)
    x = np.linspace(-2.5, 2.5, 2001)
    cmap = ["#08306b", "#2171b5", "#41ab5d", "#fd8d3c", "#d94801"]
    for ax, v, name in zip(axs, (V0_OVER_C, -V0_OVER_C), ("+ wave (Schallamach)", "− wave (separation)")):
        sol = _sol(nu, v)
        alpha = sol.params.alpha
        b = np.sign(v)
        for j, t in enumerate(times):
            eta = 2 * alpha * (x - b * t)  # η = k(x − ct), kΔx = 2α, t0 = Δx/|c|
            ux = sol.ux_over_dx_eta(np.clip(eta, -np.pi, np.pi))
            ax.plot(x, ux, color=cmap[j % len(cmap)], lw=1.8, label=fr"$t/t_0={t:g}$")
        ax.annotate("", xy=(1.8, 0.5), xytext=(0.8, 0.5),
                    arrowprops=dict(arrowstyle="->", color="k"))
        ax.text(1.3, 0.55, r"$V_0$", ha="center", fontsize=9)
        ax.set_title(f"{name}, ν = {nu:g}, |V0/c| = {abs(v):g}", fontsize=9)
        ax.set_xlabel(r"$x/\Delta x$")
    axs[0].set_ylabel(r"$u_x/\Delta x$")
    axs[0].legend(fontsize=8, loc="upper left")
    return fig


# --------------------------------------------------------------------------- process zone, phase
def process_zone(xis=(1.5, 2.0, 3.0)) -> Figure:
    """Fig. processZone: σ/σ_r ahead of the leading edge with cut-offs (left), r_c(ν) (right)."""
    fig = _fig(10, 4.2)
    ax1, ax2 = fig.subplots(1, 2)
    r = np.geomspace(1e-4, 4.5, 800)
    for nu in NUS:
        ax1.plot(r, _pz.normal_stress_ahead(r, V0_OVER_C, TAU_R_OVER_G, nu, SIGMA_R_OVER_G),
                 color=_COLORS[nu], label=fr"$\nu={nu:g}$")
    for x in xis:
        ax1.axhline(x, color="0.3", ls="--", lw=0.8)
        ax1.text(3.0, x * 1.04, fr"$\xi={x:g}$", fontsize=8)
    rc = _pz.process_zone_size(xis[0], 0.35)
    ax1.axvspan(r[0], rc, color="tab:green", alpha=0.12)
    ax1.text(rc * 0.3, 0.3, fr"$r_c(\nu=0.35,\xi={xis[0]:g})$", color="tab:green", ha="right", fontsize=8)
    ax1.set_xscale("log")
    ax1.set_xlim(r[0], r[-1])
    ax1.set_ylim(0, 6)
    ax1.set_xlabel(r"distance ahead of the leading edge $r/\Delta x$")
    ax1.set_ylabel(r"$\sigma/\sigma_r$")
    ax1.legend(fontsize=8)
    ax1.set_title("stress cut-off and process zone", fontsize=9)
    t = _pz.process_zone_table(np.linspace(0.0, 0.5, 26), xis)
    for x in xis:
        ax2.plot(t.nu, t[f"rc_xi_{x:g}"], "o-", ms=3, label=fr"$\xi={x:g}$")
    ax2.set_xlabel(r"$\nu$")
    ax2.set_ylabel(r"$r_c/\Delta x$")
    ax2.legend(fontsize=8)
    ax2.set_title(fr"+ branch, $\alpha=\pi/10$, $\tau_r=5\sigma_r$, $\sigma_r/G={SIGMA_R_OVER_G:g}$", fontsize=9)
    return fig


def phase_dig() -> Figure:
    """Fig. phaseDig: τ_r/G versus Δx(G/Γ)² with the crack (blue) and wave (orange) thresholds."""
    fig = _fig()
    ax = fig.add_subplot()
    d = np.geomspace(1e-3, 10, 600)
    tw, tc = _phase.thresholds(d)
    lim = _phase.EXISTENCE_LIMIT
    dc = _phase.critical_slip()
    ax.fill_between(d, np.maximum(tw, 0), np.minimum(tc, lim), where=(tw < np.minimum(tc, lim)),
                    color="tab:orange", alpha=0.18, label="stick–slip by ± waves")
    ax.fill_between(d, tc, 6, color="tab:blue", alpha=0.12, label="steady sliding (rupture)")
    ax.plot(d, tc, color="tab:blue", lw=2, label=r"crack: $\tau_r\sqrt{\pi\Delta x/2}=\Gamma$")
    ax.plot(d, tw, color="tab:orange", lw=2, label=r"wave: $(\tau_r+4G/\pi)\sqrt{\pi\Delta x/2}=\Gamma$")
    ax.axhline(lim, color="k", ls="--", lw=1, label=r"$\tau_r/G=4/\pi$")
    ax.axvline(dc, color="0.3", ls=":", lw=1)
    ax.text(dc * 1.1, 4.5, r"$\Delta x_C=\pi\Gamma^2/(32G^2)$", fontsize=8)
    ax.set_xscale("log")
    ax.set_ylim(0, 5)
    ax.set_xlim(d[0], d[-1])
    ax.set_xlabel(r"$\Delta x\,(G/\Gamma)^2$")
    ax.set_ylabel(r"$\tau_r/G$")
    ax.legend(fontsize=7, loc="upper right")
    return fig


#: name -> figure function, in the order of the paper
FIGURES = {
    "bifDig": bif_dig,
    "bifDig_nu": bif_dig_nu,
    "bifDig_gap": bif_dig_gap,
    "velZ": vel_z,
    "velX": vel_x,
    "normSt": norm_st,
    "shearSt": shear_st,
    "interfaceDisp": interface_disp,
    "processZone": process_zone,
    "phaseDig": phase_dig,
}


def save_all(out_dir, names=None, dpi: int = 100) -> list[Path]:
    """Write the figures as ``<out_dir>/<name>.png``; returns the paths.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     [p.name for p in save_all(d, ["phaseDig"])]
    ['phaseDig.png']
    """
    names = list(FIGURES) if names is None else list(names)
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        raise ValueError(f"names: unknown figure(s) {unknown}; known: {list(FIGURES)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for n in names:
        fig = FIGURES[n]()
        path = out / f"{n}.png"
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths
