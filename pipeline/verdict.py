"""A wave's theory verdict with its uncertainty, and the verdict in words.

The theory (:mod:`theory.existence`) says whether a wave with a given signed
V0/c and remote shear stress τ_r/G exists on its branch. A measured wave knows
both only to within their standard errors, so its verdict is a probability:
the errors of V0/c (from c and V0) and of τ_r/G (force trace or slip fit) are
propagated by drawing the measured point from independent normal
distributions (a fixed seed: the same input gives the same verdict) and
counting the draws the theory admits.

``admissible`` is then one of

* ``"yes"`` — at least 97.5 % of the draws are admitted (the 95 % region of the
  measured point lies inside the domain),
* ``"no"`` — at most 2.5 % are (the region lies outside),
* ``"marginal"`` — the 95 % region straddles the boundary: the data cannot decide,
* ``"undecided"`` — no τ_r/G at all (no force trace, slip not resolved).

A ``marginal`` or ``undecided`` verdict comes with what would decide it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

__all__ = ["VERDICT_CLASSES", "CONFIDENCE", "Verdict", "theory_point", "uncertain_verdict", "tip_zone_of", "gap_and_tip",
           "deciding_frame_rate", "wave_sentence"]

#: The values of the ``admissible`` column.
VERDICT_CLASSES = ("yes", "no", "marginal", "undecided")

#: Probability of the region of the measured point that must lie on one side of the boundary.
CONFIDENCE = 0.95

#: Draws of the measured point: the probability's own error is below 0.4 % near the class limits.
N_DRAWS = 4000

#: One seed for every wave: a rerun gives the same verdicts, byte for byte.
SEED = 20240917

#: z of the two-sided CONFIDENCE interval of a normal distribution.
Z_CONFIDENCE = 1.959963984540054

#: Samples of the slip needed while the detached zone passes a point (pipeline.link's rule).
SLIP_FRAMES_NEEDED = 3

#: More slip samples than this factor is no practical way to decide a verdict.
MAX_SAMPLE_FACTOR = 100.0


@dataclass(frozen=True)
class Verdict:
    """The verdict on one wave (see the module docstring).

    Attributes
    ----------
    admissible : str
        One of :data:`VERDICT_CLASSES`.
    p_admissible : float
        Fraction of the draws of (V0/c, τ_r/G) the theory admits (NaN when undecided).
    margin : float
        ``theory.existence.margin`` at the measured point (> 0 inside, in |V0/c|).
    margin_stderr : float
        Its standard error, from the errors of V0/c and τ_r/G (linearised).
    """

    admissible: str
    p_admissible: float
    margin: float
    margin_stderr: float


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and math.isfinite(float(v))


def _se(v: Any) -> float:
    """A standard error; unknown counts as zero (the verdict then rests on the other errors)."""
    return float(v) if _finite(v) and float(v) > 0 else 0.0


def theory_point(v0_over_c: float, tau_r_over_g: float, *, nu: float, sigma_r_over_g: float = 0.0,
                 tip_zone: float | None = None):
    """The theory's verdict at the measured point: the one call of ``theory.existence.classify``
    a wave's verdict makes (slip and gap conditions, margins, smallest opening).

    Parameters
    ----------
    v0_over_c : float
        Signed V0/c, 0 < |V0/c| < 1.
    tau_r_over_g : float
        Remote shear stress over G.
    nu, sigma_r_over_g : float
        Poisson's ratio and remote normal stress over G.
    tip_zone : float, optional
        The tip rule's δ = 2ℓ/Δx (default: the theory's).

    Returns
    -------
    theory.existence.WaveVerdict

    Raises
    ------
    ValueError
        The theory refuses the parameters (e.g. |V0/c| >= 1).

    Examples
    --------
    >>> p = theory_point(0.1, 0.5, nu=0.46)
    >>> p.slip_ok, p.margin_slip > 0
    (True, True)
    """
    from theory import existence

    ell = None if tip_zone is None else float(tip_zone) / 2.0
    return existence.classify(v0_over_c, tau_r_over_g, nu=nu, sigma_r_over_g=sigma_r_over_g, tip_length_over_dx=ell)


def uncertain_verdict(v0_over_c: float, tau_r_over_g: float, *, v0_over_c_stderr: float = 0.0,
                      tau_r_over_g_stderr: float = 0.0, nu: float = 0.5, sigma_r_over_g: float = 0.0,
                      tip_zone: float | None = None, n_draws: int = N_DRAWS, point: Any = None) -> Verdict:
    """The class, probability and margin of a wave's verdict.

    Parameters
    ----------
    v0_over_c : float
        Signed V0/c (paper's symbol): > 0 on the + branch, < 0 on the − branch.
    tau_r_over_g : float
        Remote shear stress over G (paper's τ_r/G); NaN when unknown.
    v0_over_c_stderr, tau_r_over_g_stderr : float
        Standard errors (NaN or 0: exact).
    nu, sigma_r_over_g : float
        Poisson's ratio and remote normal stress over G.
    tip_zone : float, optional
        The theory's δ = 2ℓ/Δx of the tip rule (default: the theory's).
    n_draws : int
        Draws of the measured point.
    point : theory.existence.WaveVerdict, optional
        :func:`theory_point` of the same arguments, when the caller has it already.

    Returns
    -------
    Verdict

    Examples
    --------
    >>> uncertain_verdict(0.05, 0.5).admissible                 # far inside, exact
    'yes'
    >>> v = uncertain_verdict(0.05, 1.17, tau_r_over_g_stderr=0.07, nu=0.46)
    >>> v.admissible, 0.1 < v.p_admissible < 0.9
    ('marginal', True)
    >>> uncertain_verdict(0.05, float("nan")).admissible
    'undecided'
    """
    from theory import existence

    v = float(v0_over_c)
    if not (math.isfinite(v) and 0 < abs(v) < 1):
        cls = "no" if math.isfinite(v) and abs(v) >= 1 else "undecided"
        return Verdict(cls, 0.0 if cls == "no" else math.nan, math.nan, math.nan)
    if not _finite(tau_r_over_g):
        return Verdict("undecided", math.nan, math.nan, math.nan)
    tau = float(tau_r_over_g)
    se_v, se_t = _se(v0_over_c_stderr), _se(tau_r_over_g_stderr)
    kw = dict(nu=nu, sigma_r_over_g=sigma_r_over_g)
    if tip_zone is not None:
        kw["tip_zone"] = float(tip_zone)
    if point is None:
        point = theory_point(v, tau, nu=nu, sigma_r_over_g=sigma_r_over_g, tip_zone=tip_zone)
    # the verdict is the slip condition's (the gap condition is reported beside it, gap_and_tip)
    margin = float(point.margin_slip)
    if se_v == 0 and se_t == 0:
        ok = bool(point.slip_ok)
        return Verdict("yes" if ok else "no", float(ok), margin, 0.0)
    z = np.random.default_rng(SEED).standard_normal((2, int(n_draws)))
    # a draw keeps the wave's branch and stays a theory wave (|V0/c| < 1); τ_r/G >= 0
    s = np.clip(abs(v) + se_v * z[0], 1e-12, 1 - 1e-9)
    t = np.maximum(tau + se_t * z[1], 0.0)
    p = float(np.mean(existence.is_admissible(math.copysign(1.0, v) * s, t, **kw)))
    tail = (1 - CONFIDENCE) / 2
    cls = "yes" if p >= 1 - tail else ("no" if p <= tail else "marginal")
    return Verdict(cls, p, margin, _margin_stderr(v, tau, se_v, se_t, margin, kw))


def _margin_stderr(v: float, tau: float, se_v: float, se_t: float, m0: float, kw: dict) -> float:
    """Error of the margin from secants of ``theory.existence.margin`` over ±1 standard error.

    Secants, not derivatives: near the nose of the domain the boundary is steep
    and the margin not smooth, and a secant over the errors' own scale says how
    far the margin moves within them.
    """
    from theory import existence

    var = 0.0
    for value, se, name in ((v, se_v, "v"), (tau, se_t, "t")):
        # a step below the value's own rounding (a noiseless force trace) moves nothing: that
        # error is negligible, and counted as zero
        h = se
        if h <= 1e-12 * max(abs(value), 1e-12):
            continue
        if name == "v":
            hi = min(abs(v) + h, 1 - 1e-9)
            lo = max(abs(v) - h, 1e-12)
            d = (existence.margin(math.copysign(hi, v), tau, **kw)
                 - existence.margin(math.copysign(lo, v), tau, **kw)) / (hi - lo)
        else:
            lo = max(tau - h, 0.0)
            d = (existence.margin(v, tau + h, **kw) - existence.margin(v, lo, **kw)) / (tau + h - lo)
        var += (float(d) * se) ** 2
    return math.sqrt(var)


#: δ is rounded to two significant digits: each δ costs the theory a table, and the verdicts move
#: far less than that between neighbouring δ (docs/theory.md, the ℓ sensitivity table)
TIP_ZONE_DIGITS = 2


def tip_zone_of(dx_m: float, tip_length_m: float | None) -> float | None:
    """The theory's δ = 2ℓ/Δx for a wave of unit slip Δx (None: the theory's default δ).

    Examples
    --------
    >>> tip_zone_of(20e-6, 1e-7)
    0.01
    """
    if tip_length_m is None or not (math.isfinite(dx_m) and dx_m > 0):
        return None
    delta = 2.0 * float(tip_length_m) / abs(dx_m)
    delta = float(f"{delta:.{TIP_ZONE_DIGITS}g}")
    return min(delta, MAX_TIP_ZONE)


#: Largest δ used: beyond it the tip zones would cover most of the detached zone.
MAX_TIP_ZONE = 0.2


def gap_and_tip(v0_over_c: float, tau: float, delta: float | None, dx_m: float, nu: float,
                sigma: float, *, point: Any = None) -> dict[str, Any]:
    """The gap condition at the measured point and the ℓ (m) at which the slip verdict would flip.

    Returns the columns ``gap_ok, min_gap_over_dx, binding, tip_zone_delta,
    tip_length_flip_m`` (:func:`theory_point`, or ``point`` when the caller has
    it, and ``theory.existence.flip_tip_length``); a DetwaveWarning when the
    tip's oscillation zone is not much smaller than δ.

    Examples
    --------
    >>> g = gap_and_tip(-0.1, 0.5, 0.004, 40e-6, 0.46, 0.0)      # a pulse without tension
    >>> g["gap_ok"], g["binding"]
    (False, 'gap')
    """
    from theory import existence

    out: dict[str, Any] = {"gap_ok": None, "min_gap_over_dx": math.nan, "binding": "",
                           "tip_zone_delta": existence.TIP_ZONE if delta is None else float(delta),
                           "tip_length_flip_m": math.nan}
    if not (math.isfinite(v0_over_c) and 0 < abs(v0_over_c) < 1 and math.isfinite(tau)):
        return out
    ell = None if delta is None else delta / 2.0
    try:
        c = point if point is not None else theory_point(v0_over_c, tau, nu=nu, sigma_r_over_g=sigma, tip_zone=delta)
        flip = existence.flip_tip_length(v0_over_c, tau, nu=nu, sigma_r_over_g=sigma, tip_length_over_dx=ell,
                                         condition="slip")
    except ValueError:   # the theory refuses these parameters: the verdict's note says why
        return out
    if not c.oscillation_resolved:
        import warnings

        from .errors import DetwaveWarning

        warnings.warn(f"the tip's oscillation zone ({c.oscillation_zone:.2g} of the zone) is not much smaller than "
                      f"the tip length δ = {c.delta:.2g}: check --tip-length-um (or tip_length_um in recording.toml)",
                      DetwaveWarning, stacklevel=2)
    out.update(gap_ok=bool(c.gap_ok), min_gap_over_dx=float(c.min_gap_over_dx), binding=c.binding,
               tip_zone_delta=float(c.delta), tip_length_flip_m=float(flip) * dx_m)
    return out


def deciding_frame_rate(c_m_s: float, dx_m: float, frames: float = SLIP_FRAMES_NEEDED) -> float:
    """Frame rate (1/s) at which the slip at a point spans ``frames`` frames.

    The detached zone, Δx wide, passes a point in Δx/|c|; the slip profile
    there, hence τ_r/G from its shape, needs samples inside that time.

    Examples
    --------
    >>> round(deciding_frame_rate(0.05, 40e-6))      # 50 mm/s, 40 µm: 3 frames in 0.8 ms
    3750
    """
    if not (_finite(c_m_s) and _finite(dx_m) and dx_m > 0 and c_m_s != 0):
        return math.nan
    return float(frames * abs(c_m_s) / dx_m)


def _fmt(v: Any, digits: int = 3) -> str:
    return f"{float(v):.{digits}g}" if _finite(v) else "?"


def _rate(hz: float) -> str:
    return f"{hz / 1e3:.3g} kfps" if hz >= 1e3 else f"{hz:.3g} fps"


def _decide_text(row: Mapping[str, Any], frame_interval_s: float | None) -> str:
    """What measurement would decide a marginal or undecided verdict, in words."""
    c, dx = row.get("c_m_s"), row.get("dx_um")
    dx_m = float(dx) * 1e-6 if _finite(dx) else math.nan
    need = deciding_frame_rate(c, dx_m)
    now = 1.0 / frame_interval_s if frame_interval_s else math.nan
    seen = row.get("slip_ramp_points")
    if _finite(now) and _finite(seen) and _finite(need):
        # the samples a fit saw inside the ramp scale with the frame rate: one more than needed
        need = max(need, now * (SLIP_FRAMES_NEEDED + 1) / max(float(seen), 1.0))
    force = ("a shear-force trace (--shear-force with --contact-area-mm2 and --shear-modulus-mpa, "
             "or shear_force_csv in recording.toml)")
    if row.get("admissible") == "undecided":
        parts = [f"It would be decided by {force}"]
        if _finite(need):
            parts.append(f"or by a recording at ≥ {_rate(need)} (now {_rate(now) if _finite(now) else '?'}), "
                         f"at which the slip at a point spans ≥ {SLIP_FRAMES_NEEDED} frames and its shape "
                         "gives τr/G")
        return " ".join(parts) + "."
    tau, se_t = row.get("tau_r_over_g_used"), row.get("tau_r_over_g_used_stderr")
    tmax = row.get("tau_r_over_g_admissible_max")
    text = ""
    tau_decides = True
    if _finite(tau) and _finite(tmax) and _finite(se_t) and se_t > 0:
        need_se = abs(float(tau) - float(tmax)) / Z_CONFIDENCE
        tau_decides = need_se >= float(se_t)
        if not tau_decides:
            text = (f"The boundary at its V0/c is τr/G = {_fmt(tmax)}: τr/G would have to be known to "
                    f"±{_fmt(need_se, 2)} (now ±{_fmt(se_t, 2)}) to decide")
            factor = (float(se_t) / need_se) ** 2 if need_se > 0 else math.inf
            if row.get("tau_source") == "fit" and factor <= MAX_SAMPLE_FACTOR and _finite(now):
                text += (f" — {force}, or about {_fmt(factor, 2)}× more slip samples while the zone passes "
                         f"(≈ {_rate(now * factor)} with the same crossings)")
            elif row.get("tau_source") == "fit":
                text += f" — {force}; more slip samples alone would not get there"
            text += "."
    se_v, m = row.get("v0_over_c_stderr"), row.get("margin")
    if tau_decides and _finite(se_v) and se_v > 0 and _finite(m):
        text += (f" V0/c would have to be known to ±{_fmt(abs(float(m)) / Z_CONFIDENCE, 2)} "
                 f"(now ±{_fmt(se_v, 2)}): V0 and c more precisely.")
    return text.strip()


def wave_sentence(row: Mapping[str, Any], *, frame_interval_s: float | None = None) -> str:
    """One plain-words verdict for a wave (a row of waves.csv as a mapping).

    Examples
    --------
    >>> wave_sentence({"wave_id": 3, "branch": "+", "admissible": "yes", "v0_over_c": 0.05,
    ...                "max_abs_v0_over_c": 0.6, "tau_r_over_g_used": 0.5, "tau_source": "force",
    ...                "p_admissible": 1.0, "margin": 0.55, "margin_stderr": 0.01})[:55]
    'Wave 3, a Schallamach (+) wave: admitted by the theory '
    """
    branch = row.get("branch", "?")
    name = {"+": "Schallamach (+) wave", "-": "separation (−) wave"}.get(branch, "wave")
    head = f"Wave {row.get('wave_id')}, a {name}"
    cls = row.get("admissible")
    v0c, tau = row.get("v0_over_c"), row.get("tau_r_over_g_used")
    src = {"force": "from the shear-force trace", "fit": "fitted to the slip profile"}.get(row.get("tau_source"), "")
    bound = row.get("max_abs_v0_over_c")
    p = row.get("p_admissible")
    sure = f" (probability {_fmt(100 * float(p), 3)} %)" if _finite(p) else ""
    at = (f"|V0/c| = {_fmt(abs(float(v0c)) if _finite(v0c) else v0c)} ± {_fmt(row.get('v0_over_c_stderr'), 2)}, "
          f"τr/G = {_fmt(tau)} ± {_fmt(row.get('tau_r_over_g_used_stderr'), 2)} ({src})")
    margin = f"margin {_fmt(row.get('margin'))} ± {_fmt(row.get('margin_stderr'), 2)}"
    if cls == "undecided":
        why = row.get("link_note") or "no τ_r/G available"
        tmax = row.get("tau_r_over_g_admissible_max")
        cond = ""
        if _finite(tmax):
            cond = (f" The theory admits it if τr/G was at most {_fmt(tmax)} "
                    f"(|V0/c| = {_fmt(abs(float(v0c)) if _finite(v0c) else v0c)})."
                    if tmax > 0 else " The theory admits it at no τr/G.")
        text = f"{head}: undecided — no τr/G ({why}).{cond}"
    elif cls == "yes":
        text = f"{head}: admitted by the theory{sure} — {at} is within the bound {_fmt(bound)}, {margin}."
    elif cls == "no":
        where = ("no wave of this branch exists at that τr/G" if _finite(bound) and float(bound) == 0
                 else f"the bound at that τr/G is {_fmt(bound)}")
        text = f"{head}: NOT admitted by the theory{sure} — {at}; {where}, {margin}."
    else:
        text = (f"{head}: marginal — the data cannot decide{sure}: {at}; the 95 % region of this point "
                f"straddles the existence boundary ({margin}).")
    if cls in ("undecided", "marginal"):
        decide = _decide_text(row, frame_interval_s)
        if decide:
            text += " " + decide
    if cls in ("yes", "marginal") and row.get("gap_ok") is False:
        text += (f" Its zone would have to overlap the indenter, though (smallest opening "
                 f"{_fmt(row.get('min_gap_over_dx'), 2)} Δx at σr/G as given): the slip condition admits it, the "
                 "gap condition does not.")
    flip = row.get("tip_length_flip_m")
    if _finite(flip):
        text += f" The verdict would flip at a tip length ℓ = {_fmt(float(flip) * 1e6, 2)} µm (--tip-length-um)."
    rmse = row.get("slip_profile_rmse")
    if _finite(rmse):
        text += (f" Inside the slip ramp the predicted slip profile differs from the observed one by "
                 f"{100 * float(rmse):.1f}% of Δx (RMSE).")
    return text
