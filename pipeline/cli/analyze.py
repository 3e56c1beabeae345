"""``detwave analyze RECORDING --out DIR``: the main job, from a recording to a report.

Lab units are read here and converted once to SI for :func:`pipeline.analysis.analyze`; the
parameter flags are those of the table :mod:`pipeline.parameters`.
"""
from __future__ import annotations

import argparse
import sys

from ..errors import ParameterError, escape_for_message
from ..parameters import METADATA, SPECS, add_flags, flag_number, kwargs_from_flags

#: The parameters of the "recording" group of flags (those the recording may tell); every other
#: flagged parameter of the table (pipeline.parameters) is in "experiment and theory".
RECORDING_PARAMETERS = METADATA
THEORY_PARAMETERS = tuple(n for n, p in SPECS.items() if p.flag and n not in RECORDING_PARAMETERS)


def register(subparsers) -> argparse.ArgumentParser:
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
    add_flags(g, RECORDING_PARAMETERS)
    g.add_argument("--config", metavar="TOML", help="a recording.toml with parameters in lab units")
    add_flags(p.add_argument_group("experiment and theory"), THEORY_PARAMETERS)
    g = p.add_argument_group("run")
    g.add_argument("--workers", type=flag_number, default=2,
                   help="worker processes (threads where forking is unavailable); results do not depend on it; default 2")
    g.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    g.add_argument("--progress", action="store_true",
                   help="progress bars even when stderr is not a terminal (a log file, a pipe)")
    # figure files (issue 15): formats and resolution, checked in run() by pipeline.figures
    g = p.add_argument_group("figures")
    g.add_argument("--figure-format", default="png", metavar="FMT[,FMT]",
                   help="formats of figures/*: any of png,svg,pdf, comma-separated (default png)")
    g.add_argument("--dpi", type=flag_number, metavar="DPI", help="resolution of the figure files (default 100)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Execute ``detwave analyze``; returns the exit status."""
    from .. import atomic
    from ..analysis import analyze

    kwargs = kwargs_from_flags(args, RECORDING_PARAMETERS + THEORY_PARAMETERS)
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
