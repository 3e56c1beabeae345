"""``detwave view RESULT``: a result folder in napari (the optional ``[viewer]`` extra).

Exit status: 0 when the viewer was closed; 2 for bad usage: not a result folder,
the recording gone or another one, napari not installed (one line saying
``install detwave[viewer]``), or no display to open a window on.
"""
from __future__ import annotations

import argparse

_EPILOG = """\
what is shown: the recording (read lazily, frame by frame), the detached zone
(recomputed per frame with the analysis's mask model), the P-lines and the
strip's edges, the tracked particles (tracks.csv); the space-time diagrams
(spacetime/*.tif) with each wave's fitted bands in a second window.
t in ms, x and y in µm.

examples:
  detwave view results/plus_wave
  detwave view results/run12 --recording /data/moved/run12.tif --no-masks
"""


def register(subparsers) -> None:
    """Add the ``view`` subcommand to ``detwave``'s subparsers."""
    p = subparsers.add_parser(
        "view",
        help="look at a result in napari (needs the [viewer] extra)",
        description="Open napari on RESULT, a folder written by 'detwave analyze': the recording "
        "with its detached zones, lines and particles, and the space-time diagrams beside it.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("result", metavar="RESULT", help="result folder of 'detwave analyze'")
    p.add_argument("--recording", metavar="PATH", default=None,
                   help="where the analysed recording is now (default: where the analysis read it)")
    p.add_argument("--no-masks", action="store_true",
                   help="do not show the detached zone (it is recomputed frame by frame)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import ResourceError
    from ..viewer import display_problem, napari_or_error, open_viewer

    napari = napari_or_error()          # before reading anything: the missing extra is the likely error
    problem = display_problem()
    if problem:                         # (Qt would abort the interpreter with several lines)
        raise ResourceError("display", problem)
    open_viewer(args.result, recording=args.recording, masks=not args.no_masks, show=True)
    napari.run()
    return 0
