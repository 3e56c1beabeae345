"""``detwave batch``: analyse many recordings on dask.distributed.

Exit status: 0 when every recording was analysed, 1 when at least one failed
(the others are still analysed and written; see ``batch_summary.json``), 2 for
bad usage (bad option, output exists without ``--force``, scheduler
unreachable).
"""
from __future__ import annotations

import argparse
import sys

from ..errors import ParameterError, escape_for_message
from .analyze import check_lab_minimum

EXIT_OK = 0
EXIT_SOME_FAILED = 1

_EPILOG = """\
exit status: 0 all recordings analysed; 1 some recordings failed (the others
are written; see DIR/batch_summary.json); 2 bad usage.

examples:
  detwave batch runs/*.tif --out results --pixel-size-um 5 --frame-interval-ms 0.1
  detwave batch runs/*.tif --out results --scheduler tcp://10.0.0.5:8786
"""


def register(subparsers) -> None:
    """Add the ``batch`` subcommand to ``detwave``'s subparsers."""
    p = subparsers.add_parser(
        "batch",
        help="analyse many recordings in parallel (dask.distributed)",
        description="Analyse every RECORDING as one task on a dask.distributed cluster "
        "(a local loopback-only cluster by default) and write DIR/<name>/ per recording, "
        "DIR/all_waves.csv and DIR/batch_summary.json. A failing recording is reported "
        "and does not stop the others.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("recordings", nargs="+", metavar="RECORDING",
                   help="multi-page TIFF/BigTIFF, numbered-sequence folder or .b16 file")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="address (tcp://host:8786) or scheduler-file (.json) of a running "
                   "dask scheduler; default: start a LocalCluster on this machine")
    p.add_argument("--n-workers", type=int, default=2, metavar="N",
                   help="worker processes of the local cluster (default 2)")
    p.add_argument("--threads-per-worker", type=int, default=1, metavar="N",
                   help="threads per worker of the local cluster, and threads each analysis "
                   "uses (with --scheduler: only the latter; the cluster's workers keep theirs) "
                   "(default 1)")
    g = p.add_argument_group("analysis options, the same for every recording",
                             "as for detwave analyze; each recording's recording.toml "
                             "sidecar still applies where a flag is not given")
    g.add_argument("--pixel-size-um", type=_number, metavar="UM",
                   help="pixel size in the object plane (µm)")
    g.add_argument("--frame-interval-ms", type=_number, metavar="MS",
                   help="time between frames (ms)")
    g.add_argument("--v0-mm-s", type=_number, metavar="MM_S",
                   help="sliding speed V0 (mm/s); measured if not given")
    g.add_argument("--sliding-direction", choices=("+x", "-x"),
                   help="direction of V0 in the image (default +x)")
    g.add_argument("--nu", type=_number, help="Poisson's ratio (default 0.46, PDMS)")
    g.add_argument("--shear-modulus-mpa", type=_number, metavar="MPA", help="shear modulus G (MPa)")
    g.add_argument("--sigma-r-over-g", type=_number, metavar="X",
                   help="remote normal stress over G (default 0)")
    p.add_argument("--force", action="store_true", help="replace existing results in DIR")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.add_argument("--progress", action="store_true", help="a progress bar even when stderr is not a terminal")
    p.set_defaults(func=run)


# flag dest -> (analyze parameter, factor lab -> SI, flag): the options that make
# sense for every recording of a batch (material and camera constants).
_NUMERIC_FLAGS = {
    "pixel_size_um": ("pixel_size_m", 1e-6, "--pixel-size-um"),
    "frame_interval_ms": ("frame_interval_s", 1e-3, "--frame-interval-ms"),
    "v0_mm_s": ("v0_m_s", 1e-3, "--v0-mm-s"),
    "nu": ("nu", 1.0, "--nu"),
    "shear_modulus_mpa": ("shear_modulus_pa", 1e6, "--shear-modulus-mpa"),
    "sigma_r_over_g": ("sigma_r_over_g", 1.0, "--sigma-r-over-g"),
}


def _number(text: str) -> "float | str":
    # keep non-numbers so the error names the flag (ParameterError, exit 2)
    try:
        return float(text)
    except ValueError:
        return text


def analyze_kwargs_from_args(args) -> dict:
    """The SI-unit options of :func:`pipeline.analyze` given on the command line.

    Each value is checked here, naming its flag, so that a bad value is a usage
    error (exit 2) before any cluster starts rather than N identical failures.
    """
    from ..job import check_parameter

    kwargs = {}
    for dest, (name, factor, flag) in _NUMERIC_FLAGS.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        kwargs[name] = check_parameter(name, value, flag, lab_factor=factor) * factor
        check_lab_minimum(dest, value, flag)
    if args.sliding_direction is not None:
        kwargs["sliding_direction"] = args.sliding_direction
    return kwargs


def run(args) -> int:
    """Run the batch; print one line per recording; return the exit status."""
    from ..batch import SUMMARY_NAME, WAVES_NAME, run_batch

    for flag, value in (("--n-workers", args.n_workers),
                        ("--threads-per-worker", args.threads_per_worker)):
        if value < 1:
            raise ParameterError(flag, f"must be >= 1, got {value}.")
    table = run_batch(args.recordings, args.out, scheduler=args.scheduler,
                      n_workers=args.n_workers, threads_per_worker=args.threads_per_worker,
                      force=args.force, progress=not args.quiet and (args.progress or sys.stderr.isatty()),
                      source_label="flag", **analyze_kwargs_from_args(args))
    names = [escape_for_message(n, limit=200) for n in table["recording"]]
    width = max(len(n) for n in names)
    for name, row in zip(names, table.itertuples()):
        if row.status == "ok":
            detail = f"{int(row.n_waves)} waves  {row.task_s:.1f} s"
        else:
            detail = f"FAILED ({row.error_type}): {escape_for_message(row.error, limit=500)}"
        print(f"{name:<{width}}  {detail}")
    n_failed = int((table["status"] != "ok").sum())
    n_waves = int(table["n_waves"].fillna(0).sum())
    out = escape_for_message(args.out, limit=2000)
    print(f"{len(table) - n_failed} of {len(table)} recordings analysed, {n_waves} waves; "
          f"wrote {out}/{WAVES_NAME} and {out}/{SUMMARY_NAME}")
    if n_failed:
        print(f"detwave batch: {n_failed} recording(s) failed; see {out}/{SUMMARY_NAME}",
              file=sys.stderr)
        return EXIT_SOME_FAILED
    return EXIT_OK
