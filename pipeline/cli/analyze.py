"""``detwave analyze RECORDING --out DIR``: the main job, from a recording to a report.

Lab units are read here and converted once to SI for :func:`pipeline.job.analyze`.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any

from ..errors import ParameterError, escape_for_message

#: lab-unit minimum of a flag beyond check_parameter's range: V0 below 1 nm/s underflows the
#: theory's V0/c (ZeroDivisionError at 1e-300 mm/s) and is no sliding a camera could see
LAB_MINIMUM = {"v0_mm_s": 1e-6}


def check_lab_minimum(dest: str, value: float, flag: str) -> None:
    low = LAB_MINIMUM.get(dest)
    if low is not None and float(value) < low:
        raise ParameterError(flag, f"must be at least {low:g} (1 nm/s), not {float(value):.10g}")

# flag dest -> (parameter name, factor lab -> SI)
_NUMERIC_FLAGS = {
    "pixel_size_um": ("pixel_size_m", 1e-6, "--pixel-size-um"),
    "frame_interval_ms": ("frame_interval_s", 1e-3, "--frame-interval-ms"),
    "v0_mm_s": ("v0_m_s", 1e-3, "--v0-mm-s"),
    "nu": ("nu", 1.0, "--nu"),
    "shear_modulus_mpa": ("shear_modulus_pa", 1e6, "--shear-modulus-mpa"),
    "contact_area_mm2": ("contact_area_m2", 1e-6, "--contact-area-mm2"),
    "sigma_r_over_g": ("sigma_r_over_g", 1.0, "--sigma-r-over-g"),
    "tip_length_um": ("tip_length_m", 1e-6, "--tip-length-um"),
}


def _number(text: str) -> float | str:
    # keep the raw text when it is not a number so the error names the flag (ParameterError, exit 2)
    try:
        return float(text)
    except ValueError:
        return text


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``analyze`` subcommand."""
    p = subparsers.add_parser(
        "analyze",
        help="measure the detachment waves of a recording and check them against the theory",
        description="Measure the detachment waves of a recording, link every wave to the "
        "elastodynamic theory and write waves.csv, summary.json, figures/ and report.html "
        "into DIR (atomically). Parameters: flags override --config, which overrides the "
        "recording.toml next to the data.",
    )
    p.add_argument("recording", metavar="RECORDING",
                   help="multi-page TIFF, numbered TIFF folder/glob, PCO .pcoraw (uncompressed) or PCO .b16")
    p.add_argument("--out", "-o", required=True, metavar="DIR", help="result folder to create")
    p.add_argument("--force", action="store_true", help="replace DIR if it exists (only once the new result is complete)")
    g = p.add_argument_group("recording")
    g.add_argument("--pixel-size-um", type=_number, metavar="UM", help="pixel size in the object plane (µm)")
    g.add_argument("--frame-interval-ms", type=_number, metavar="MS", help="time between frames (ms)")
    g.add_argument("--bit-depth", type=_number, metavar="BITS", help="significant bits of the camera data (e.g. 12)")
    g.add_argument("--config", metavar="TOML", help="a recording.toml with parameters in lab units")
    g = p.add_argument_group("experiment and theory")
    g.add_argument("--v0-mm-s", type=_number, metavar="MM_S", help="sliding speed V0 (mm/s); measured if not given")
    g.add_argument("--sliding-direction", metavar="{+x,-x}",
                   help="direction of V0 in the image (default +x); write --sliding-direction=-x")
    g.add_argument("--nu", type=_number, help="Poisson's ratio (default 0.46, PDMS)")
    g.add_argument("--shear-modulus-mpa", type=_number, metavar="MPA", help="shear modulus G (MPa)")
    g.add_argument("--sigma-r-over-g", type=_number, metavar="X",
                   help="remote normal stress over G, tension positive (default 0, or −normal_stress_kpa/G)")
    g.add_argument("--tip-length-um", type=_number, metavar="UM",
                   help="tip (cohesive) length ℓ of the detached zone's edges (µm, default 0.1): the theory "
                        "judges the edges' slip by their leading singular term within ℓ")
    g.add_argument("--shear-force", metavar="CSV",
                   help="shear-force trace: time, force (s, N unless the header says); default: the "
                   "shear_force_csv of --config, else of the recording.toml next to the data")
    g.add_argument("--contact-area-mm2", type=_number, metavar="MM2", help="nominal contact area A (mm²)")
    g = p.add_argument_group("run")
    g.add_argument("--workers", type=_number, default=2,
                   help="worker processes (threads where forking is unavailable); results do not depend on it; default 2")
    g.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    g.add_argument("--progress", action="store_true",
                   help="progress bars even when stderr is not a terminal (a log file, a pipe)")
    # figure files (issue 15): formats and resolution, checked in run() by pipeline.figures
    g = p.add_argument_group("figures")
    g.add_argument("--figure-format", default="png", metavar="FMT[,FMT]",
                   help="formats of figures/*: any of png,svg,pdf, comma-separated (default png)")
    g.add_argument("--dpi", type=_number, metavar="DPI", help="resolution of the figure files (default 100)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Execute ``detwave analyze``; returns the exit status."""
    from .. import atomic
    from ..job import analyze, check_parameter

    kwargs: dict[str, Any] = {}
    for dest, (name, factor, flag) in _NUMERIC_FLAGS.items():
        value = getattr(args, dest)
        if value is None:
            continue
        check_parameter(name, value, flag, lab_factor=factor)
        check_lab_minimum(dest, value, flag)
        kwargs[name] = float(value) * factor
    if args.sliding_direction is not None:
        check_parameter("sliding_direction", args.sliding_direction, "--sliding-direction")
    if args.bit_depth is not None:
        bits = args.bit_depth
        if isinstance(bits, str) or not float(bits).is_integer():
            raise ParameterError("--bit-depth", f"must be an integer from 1 to 32, not {bits!r}")
        kwargs["bit_depth"] = check_parameter("bit_depth", int(bits), "--bit-depth")
    workers = args.workers
    if isinstance(workers, str) or not float(workers).is_integer() or not 1 <= workers <= 256:
        raise ParameterError("--workers", f"must be an integer from 1 to 256, not {workers!r}")
    from ..figures import check_figure_options

    figure_formats, dpi = check_figure_options(args.figure_format, args.dpi, where=("--figure-format", "--dpi"))
    # fail before the long analysis if DIR cannot be used (nothing is touched)
    from ..inputfiles import input_root

    atomic.check_output_target(args.out, force=args.force,
                               protect=[input_root(args.recording), args.config, args.shear_force])
    # bars only where someone watches them: a log file or a pipe would fill with carriage returns
    progress = not args.quiet and (args.progress or sys.stderr.isatty())
    with atomic.terminate_as_exception():
        result = analyze(
            args.recording,
            sliding_direction=args.sliding_direction,
            shear_force=args.shear_force,
            config=args.config,
            workers=int(workers),
            progress=progress,
            source_label="flag",
            argv=["detwave", *sys.argv[1:]] if sys.argv and sys.argv[0] else None,
            **kwargs,
        )
        out = result.save(args.out, force=args.force, progress=progress, figure_formats=figure_formats, dpi=dpi)
    s = result.summary
    for text in s.get("warnings", []):    # printed even with --quiet: each names what to check
        print(f"detwave: warning: {text}", file=sys.stderr)
    if not args.quiet:
        print(f"detwave: {s['theory']['overall']}", file=sys.stderr)
        print(f"detwave: wrote {escape_for_message(out, limit=2000)}/ (open report.html)", file=sys.stderr)
    return 0
