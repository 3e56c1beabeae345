"""``detwave synth``: render a synthetic recording with known truth.

Lab units on the command line (µm, ms, mm/s); converted once here to SI.

Examples::

    detwave synth out/plus --branch + --c-mm-s 100 --dx-um 25 --v0-mm-s 0.5 --frames 200
    detwave synth out/none --branch none --frames 100 --format b16 --timestamps
    detwave synth out/camware --frames 100 --format pcoraw --no-sidecar
    detwave synth out/slide --steady-sliding --v0-mm-s 5 --frames 300
    detwave synth out/force --branch - --c-mm-s 40 --dx-um 40 --v0-mm-s 2 --shear-force --tau-r-over-g 0.6
"""
from __future__ import annotations

import argparse
import math
import sys

from ..errors import ParameterError

__all__ = ["register", "run", "config_from_args"]


def _number(text: str) -> float | str:
    # keep the raw text of a non-number so config_from_args names the flag in one line (exit 2)
    try:
        return float(text)
    except ValueError:
        return text


def _integer(text: str) -> int | str:
    try:
        return int(text)
    except ValueError:
        return text


def _check_types(args) -> None:
    """Every numeric flag parsed: a one-line ParameterError naming the flag otherwise."""
    for action in getattr(args, "_synth_actions", []):
        dest, flag, kind = action
        value = getattr(args, dest, None)
        values = value if isinstance(value, list) else [value]
        for v in values:
            if isinstance(v, str):
                what = "a whole number" if kind == "int" else "a number"
                raise ParameterError(flag, f"must be {what}, not {v!r}")


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "synth",
        help="render a synthetic recording of detachment waves with its truth.json",
        description="Render a synthetic PCO-dimax-like recording of +/- detachment waves at a soft "
        "adhesive contact, with recording.toml and truth.json. Lab units: um, ms, mm/s.",
    )
    p.add_argument("out_dir", metavar="OUT_DIR", help="folder to create (must be empty unless --force)")
    p.add_argument("--branch", choices=["+", "-", "both", "none"], default=None,
                   help="'+' Schallamach waves, '-' separation waves, 'both' alternating, 'none' pure sticking "
                   "(default: from the sign of --c-mm-s, else '+')")
    p.add_argument("--c-mm-s", type=_number, nargs="+", default=None, metavar="C",
                   help="wave speed(s), mm/s, signed along V0 or as magnitudes (with --branch both: '+' then "
                   "'-'); default 100 for '+', 30 for '-'")
    p.add_argument("--dx-um", type=_number, default=20.0, help="unit slip (and zone width) per wave, um")
    p.add_argument("--zone-width-um", type=_number, default=None, help="detached zone width, um (default: dx)")
    p.add_argument("--v0-mm-s", type=_number, default=0.5, help="sliding speed V0, mm/s")
    p.add_argument("--direction", choices=["+x", "-x"], default="+x", help="direction of V0 in the image")
    p.add_argument("--n-waves", type=_integer, default=None,
                   help="number of waves (default: as many as fit, one every dx/V0)")
    p.add_argument("--period-ms", type=_number, default=None, help="time between waves, ms (default dx/V0)")
    p.add_argument("--frames", type=_integer, default=200, help="number of frames written")
    p.add_argument("--width", type=_integer, default=384)
    p.add_argument("--height", type=_integer, default=96)
    p.add_argument("--pixel-size-um", type=_number, default=2.8)
    p.add_argument("--frame-interval-ms", type=_number, default=0.2)
    p.add_argument("--exposure-ms", type=_number, default=None, help="exposure, ms (default: the frame interval)")
    p.add_argument("--tilt-deg", type=_number, default=0.0, help="tilt of the contact strip, degrees")
    p.add_argument("--strip-width-px", type=_number, default=None)
    p.add_argument("--snr", type=_number, default=None,
                   help="(contact - detached level) / noise std; default: camera noise only (~100)")
    p.add_argument("--nu", type=_number, default=0.5, help="Poisson ratio used for the slip profile")
    p.add_argument("--tau-r-over-g", type=_number, default=0.5, help="tau_r/G used for the slip profile")
    p.add_argument("--bit-depth", type=_integer, default=12)
    p.add_argument("--msb-aligned", action="store_true", help="store data MSB-aligned in uint16")
    p.add_argument("--timestamps", action="store_true", help="PCO binary timestamp in row 0, pixels 0-13")
    p.add_argument("--dropped", type=_integer, default=0, help="number of frames the camera drops")
    p.add_argument("--format", choices=["tiff", "sequence", "b16", "pcoraw"], default="tiff", dest="fmt",
                   help="tiff: one multi-page TIFF; sequence: numbered TIFF files; b16: numbered PCO .b16 files; "
                   "pcoraw: one uncompressed BigTIFF named .pcoraw with camera tags (frame rate in tag 50495)")
    p.add_argument("--compress", action="store_true", help="zlib-compress TIFF pages")
    p.add_argument("--bigtiff", action="store_true", help="write the multi-page TIFF as BigTIFF")
    p.add_argument("--jitter-px", type=_number, default=0.0, help="rms camera vibration, px (default 0)")
    p.add_argument("--steady-sliding", action="store_true",
                   help="no waves: everything translates uniformly at V0")
    p.add_argument("--shear-force", action="store_true",
                   help="also write shear_force.csv, the dynamometer's shear-force trace (time_s, force_n), "
                   "referenced from recording.toml")
    p.add_argument("--shear-modulus-mpa", type=_number, default=0.6, help="shear modulus G for the force trace, MPa")
    p.add_argument("--contact-area-mm2", type=_number, default=25.0, help="nominal contact area for the force trace, mm2")
    p.add_argument("--seed", type=_integer, default=0)
    p.add_argument("--description", default="")
    p.add_argument("--no-sidecar", action="store_true",
                   help="write no recording.toml (the reader then has only what the files themselves say)")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty OUT_DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    typed = [(a.dest, a.option_strings[0] if a.option_strings else a.dest,
              "int" if a.type is _integer else "float")
             for a in p._actions if a.type in (_number, _integer)]
    p.set_defaults(func=run, _synth_actions=typed)
    return p


def _positive(name: str, v: float | None) -> None:
    if v is not None and (not math.isfinite(v) or v <= 0):
        raise ParameterError(name, f"must be a positive number, got {v!r}")


def config_from_args(args):
    """Build a :class:`pipeline.synth.SynthConfig` from parsed arguments (lab units -> SI)."""
    from ..synth import SynthConfig, WaveSpec

    _check_types(args)
    for name in ("dx_um", "v0_mm_s", "pixel_size_um", "frame_interval_ms", "exposure_ms", "period_ms",
                 "zone_width_um", "snr", "shear_modulus_mpa", "contact_area_mm2"):
        _positive("--" + name.replace("_", "-"), getattr(args, name))
    if args.c_mm_s is not None:
        for c in args.c_mm_s:
            if not math.isfinite(c) or c == 0:
                raise ParameterError("--c-mm-s", f"wave speed must be finite and non-zero, got {c!r}")
    if args.frames < 1:
        raise ParameterError("--frames", "must be at least 1")
    if args.steady_sliding and args.branch not in (None, "none"):
        raise ParameterError("--steady-sliding", "steady sliding has no waves; drop --branch")
    px = args.pixel_size_um * 1e-6
    dt = args.frame_interval_ms * 1e-3
    v0 = args.v0_mm_s * 1e-3
    dx = args.dx_um * 1e-6
    waves: list = []
    branch = args.branch
    if branch is None:
        branch = "-" if args.c_mm_s and all(c < 0 for c in args.c_mm_s) else "+"
    if args.steady_sliding:
        branch = "none"
    if branch == "+" and args.c_mm_s:
        for c in args.c_mm_s:  # magnitudes or signed speeds; a negative one is the '-' branch
            if c < 0:
                raise ParameterError("--c-mm-s", f"a negative speed ({c}) is the '-' branch, not '+'")
    if branch == "both" and args.c_mm_s and len(args.c_mm_s) >= 2 and args.c_mm_s[1] > 0 and args.c_mm_s[0] < 0:
        raise ParameterError("--c-mm-s", "with --branch both give the '+' speed first, then the '-' speed")
    if branch != "none":
        speeds = {"+": 100.0, "-": 30.0}
        cs = args.c_mm_s or []
        if branch == "both":
            if len(cs) >= 1:
                speeds["+"] = abs(cs[0])
            if len(cs) >= 2:
                speeds["-"] = abs(cs[1])
        elif cs:
            if len(cs) > 1:
                raise ParameterError("--c-mm-s", "give one speed unless --branch both")
            speeds[branch] = abs(cs[0])
        period = args.period_ms * 1e-3 if args.period_ms else dx / v0
        n_total = args.frames + max(0, args.dropped)
        duration = n_total * dt
        order = ["+", "-"] if branch == "both" else [branch]
        view = args.width * px
        # first wave enters the view at the start; then one every period
        t = None
        n = args.n_waves
        i = 0
        while True:
            br = order[i % len(order)]
            c = speeds[br] * 1e-3 * (1 if br == "+" else -1)
            if t is None:
                t = (0.5 * view + 0.5 * dx) / abs(c) + 2 * dt
            else:
                t += period
            if n is None and t - 0.5 * view / abs(c) > duration:
                break
            waves.append(WaveSpec(br, c, dx, t_cross_s=t,
                                  zone_width_m=None if args.zone_width_um is None else args.zone_width_um * 1e-6))
            i += 1
            if n is not None and i >= n:
                break
            if i > 10000:
                raise ParameterError("--period-ms", "more than 10000 waves; use a longer period")
    cfg = SynthConfig(
        width=args.width, height=args.height, n_frames=args.frames, pixel_size_m=px, frame_interval_s=dt,
        exposure_s=None if args.exposure_ms is None else args.exposure_ms * 1e-3,
        v0_m_s=v0, sliding_direction=args.direction, steady_sliding=args.steady_sliding,
        strip_tilt_deg=args.tilt_deg, strip_width_px=args.strip_width_px,
        waves=waves, nu=args.nu, tau_r_over_g=args.tau_r_over_g, snr=args.snr,
        bit_depth=args.bit_depth, msb_aligned=args.msb_aligned, timestamps=args.timestamps,
        dropped_frames=args.dropped, seed=args.seed, jitter_px=args.jitter_px,
        description=args.description or f"synthetic recording: detwave synth --branch {branch}",
    )
    return cfg.validate()


def run(args) -> int:
    from ..synth import write

    cfg = config_from_args(args)
    force = {"shear_modulus_pa": args.shear_modulus_mpa * 1e6, "contact_area_m2": args.contact_area_mm2 * 1e-6} \
        if args.shear_force else False
    truth = write(cfg, args.out_dir, fmt=args.fmt, compress=args.compress, overwrite=args.force,
                  progress=not args.quiet, bigtiff=True if args.bigtiff else None, shear_force=force,
                  sidecar=not args.no_sidecar)
    if not args.quiet:
        print(f"wrote {truth['n_files']} file(s), {truth['shape'][0]} frames of {truth['shape'][2]}x{truth['shape'][1]} "
              f"px, {truth['n_waves']} wave(s) ({truth['n_plus']} '+', {truth['n_minus']} '-'), "
              f"SNR {truth['camera']['snr']:.1f} -> {args.out_dir}", file=sys.stderr)
    return 0
