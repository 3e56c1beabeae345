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
from ..parameters import SPECS, add_flags, kwargs_from_flags

#: The analysis parameters with a flag, the same for every recording (the shear force is a pattern).
BATCH_PARAMETERS = tuple(n for n, p in SPECS.items() if p.flag and n != "shear_force")

_SHEAR_FORCE_HELP = ("each recording's shear-force trace (time, force), a pattern: {stem} is the "
                     "recording's name (file name without extension, or folder name), {folder} the folder "
                     "holding it (the recording itself for a folder); a relative pattern starts at {folder}. "
                     "Default: each recording's shear_force_csv (--config, else its recording.toml)")

EXIT_OK = 0
EXIT_SOME_FAILED = 1

_EPILOG = """\
exit status: 0 all recordings analysed; 1 some recordings failed (the others
are written; see DIR/batch_summary.json); 2 bad usage.

examples:
  detwave batch runs/*.tif --out results --pixel-size-um 5 --frame-interval-ms 0.1
  detwave batch runs/*.tif --out results --scheduler tcp://10.0.0.5:8786
  detwave batch runs/*.tif --out results --config lab.toml --shear-force '{stem}_force.csv'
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
                             "sidecar still applies where neither a flag nor --config gives a value")
    g.add_argument("--config", metavar="TOML", help="a recording.toml with parameters in lab units, "
                   "for every recording (its own recording.toml still fills in what this one lacks)")
    add_flags(g, BATCH_PARAMETERS)
    g.add_argument("--shear-force", metavar="PATTERN", help=_SHEAR_FORCE_HELP)
    p.add_argument("--force", action="store_true", help="replace existing results in DIR")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.add_argument("--progress", action="store_true", help="a progress bar even when stderr is not a terminal")
    p.set_defaults(func=run)


def analyze_kwargs_from_args(args) -> dict:
    """The SI-unit options of :func:`pipeline.analyze` given on the command line.

    Each value is checked here, naming its flag, so that a bad value is a usage
    error (exit 2) before any cluster starts rather than N identical failures.
    """
    return kwargs_from_flags(args, BATCH_PARAMETERS)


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
                      config=args.config, shear_force_pattern=args.shear_force,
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
