"""What an analysis returns: :class:`Result`, and how it writes its folder.

:func:`pipeline.analyze` returns a :class:`Result`; :meth:`Result.save` writes
the result folder atomically (:mod:`pipeline.atomic`)::

    DIR/waves.csv        one row per wave: measured columns + theory link columns
    DIR/summary.json     counts, frequencies, V0, verdicts, parameters with their
                         sources, provenance; everything run-specific (dates,
                         timings, command line) under the single key "run"
    DIR/figures/*        montage, space-time diagrams, existence diagram, slip
                         profiles, shear-force trace (when given)
    DIR/report.html      one self-contained page with all of it
    DIR/spacetime/*.tif, bands.csv, tracks.csv, slip_profiles.csv
                         for Fiji, trackpy, pandas (:mod:`pipeline.exports`)

Examples
--------
>>> from pipeline import analyze                          # doctest: +SKIP
>>> result = analyze("sample_data/plus_wave")              # doctest: +SKIP
>>> result.figures["existence"]                            # doctest: +SKIP
>>> result.save("results/plus_wave", force=True)           # doctest: +SKIP
"""
from __future__ import annotations

import io
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np
import pandas as pd

from .figures import DRAW_COST, FIGURE_NAMES, FIGURE_TITLES
from .forcetrace import ForceTrace
from .jsonable import dumps_json

__all__ = ["Result", "FIGURE_NAMES"]

_FLOAT_FORMAT = "%.9g"


class _LazyFigures(Mapping):
    """Figures created on first access (name -> matplotlib Figure)."""

    def __init__(self, result: "Result"):
        self._result = result
        self._cache: dict[str, Any] = {}

    def _names(self) -> list[str]:
        names = list(FIGURE_NAMES)
        if self._result.force_trace is None:
            names.remove("force_trace")
        return names

    def __getitem__(self, name: str):
        if name not in self._names():
            raise KeyError(name)
        if name not in self._cache:
            import warnings

            from . import figures

            with warnings.catch_warnings():
                # matplotlib's cosmetic complaints (empty contours, layout) must not reach a --quiet terminal
                warnings.simplefilter("ignore", UserWarning)
                self._cache[name] = figures.make_figure(name, self._result)
        return self._cache[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    def made(self) -> list[str]:
        """The names of the figures made and kept so far, in the order they were made."""
        return list(self._cache)

    def close(self) -> None:
        """Forget the figures made so far (they are plain Figures, unknown to pyplot)."""
        self._cache.clear()

    def _drop(self, name: str) -> None:
        self._cache.pop(name, None)


@dataclass
class Result:
    """What :func:`analyze` found in one recording.

    Attributes
    ----------
    waves : DataFrame
        One row per wave: the measured columns then :data:`pipeline.link.LINK_COLUMNS`.
    summary : dict
        What ``summary.json`` holds.
    measurement : Measurement
        The full measurement (space-time diagrams, bands, slip profiles, tracks).
    recording : Recording
        The (read-only) recording, kept open for the frame montage.
    force_trace : ForceTrace or None
    parameters : dict
        Resolved parameter values (SI) by name.
    figures : Mapping[str, matplotlib.figure.Figure]
        Created lazily on first access and kept; the ones :meth:`save` draws
        only for their PNG are not kept (memory), and are made again if asked for.
    """

    waves: pd.DataFrame
    summary: dict
    measurement: Any
    recording: Any = None
    force_trace: ForceTrace | None = None
    parameters: dict = field(default_factory=dict)
    _figures: _LazyFigures | None = field(default=None, repr=False)

    @property
    def figures(self) -> _LazyFigures:
        if self._figures is None:
            self._figures = _LazyFigures(self)
        return self._figures

    def waves_csv(self) -> str:
        """``waves.csv`` as text: stable column order and float format (byte-reproducible)."""
        df = self.waves.copy()
        for col in df.columns:
            if df[col].dtype == object:
                df[col] = df[col].map(lambda v: "" if v is None or (isinstance(v, float) and not math.isfinite(v))
                                      else (str(bool(v)).lower() if isinstance(v, (bool, np.bool_)) else v))
            elif pd.api.types.is_bool_dtype(df[col]):
                df[col] = df[col].map(lambda v: str(bool(v)).lower())
        buf = io.StringIO()
        df.to_csv(buf, index=False, float_format=_FLOAT_FORMAT, lineterminator="\n", na_rep="")
        return buf.getvalue()

    def summary_json(self) -> str:
        """``summary.json`` as text."""
        return dumps_json(self.summary)

    def save(self, out_dir: "str | os.PathLike[str]", force: bool = False, *, progress: bool = False,
             csv_comment: bool = False, figure_formats: "Sequence[str] | str" = ("png",),
             dpi: int | None = None) -> Path:
        """Write the result folder atomically.

        Parameters
        ----------
        out_dir : path
            The result folder; its parents are created.
        force : bool
            Replace an existing folder (only once the new one is complete).
        progress : bool
            Show a progress bar over the figures on stderr.
        csv_comment : bool
            Start bands.csv, tracks.csv and slip_profiles.csv with a ``# detwave <version>``
            line (:mod:`pipeline.exports`; waves.csv never has one).
        figure_formats : sequence of {"png", "svg", "pdf"} or str
            Formats of ``figures/*`` (``"png,svg"`` also accepted); the report embeds PNGs
            drawn at the default resolution whatever is chosen here.
        dpi : int, optional
            Resolution of the PNG (and the images inside PDF/SVG) files; default
            :data:`pipeline.figures.DPI`, whose PNGs are the report's own.

        Returns
        -------
        Path
            The absolute path of the folder.

        Raises
        ------
        OutputError
            ``out_dir`` exists and ``force`` is false (nothing is touched), or
            it cannot be written.
        """
        from . import atomic, exports, figures, report

        formats, dpi = figures.check_figure_options(figure_formats, dpi)
        t0 = time.perf_counter()
        with atomic.terminate_as_exception(), \
                atomic.atomic_folder(out_dir, force=force, protect=self.input_paths()) as tmp:
            (tmp / "waves.csv").write_text(self.waves_csv(), encoding="utf-8", newline="\n")
            (tmp / "figures").mkdir()
            pngs = self.render_pngs(progress=progress)
            for rel, data in figures.render_files(self.figures, formats, dpi=dpi, pngs=pngs).items():
                (tmp / rel).write_bytes(data)
            exports.write_exports(tmp, self, comment=csv_comment)
            from .provenance import text_paths_visible, utc_now

            run = self.summary.setdefault("run", {})
            run.setdefault("timings_s", {})["save"] = round(time.perf_counter() - t0, 3)
            run["finished_utc"] = utc_now()
            (tmp / "summary.json").write_text(self.summary_json(), encoding="utf-8", newline="\n")
            (tmp / "report.html").write_text(text_paths_visible(report.render_html(self, pngs)), encoding="utf-8",
                                             newline="\n")
            final = Path(os.path.abspath(os.fspath(out_dir)))
        return final

    def input_paths(self) -> list[str]:
        """Every input file or folder of this result (a result folder may not hold one)."""
        paths = [self.parameters.get("_path")]
        files = list(getattr(self.recording, "files", []) or [])
        paths += [os.fspath(f) for f in files[:1] + files[-1:]]
        files_used = self.summary.get("files", {})
        paths += [files_used.get("config"), files_used.get("sidecar")]
        if self.force_trace is not None:
            paths.append(self.force_trace.source)
        return [p for p in paths if p and not str(p).startswith("<")]

    def render_pngs(self, progress: bool = False, workers: int | None = None, *,
                    reuse: bool = True) -> dict[str, bytes]:
        """Every figure as PNG bytes (name -> bytes), in report order (rendered once per result).

        ``workers`` figures are drawn at once, on forked processes where available
        (:mod:`pipeline.parallel`; matplotlib holds the GIL, threads would not help);
        default: the analysis' own ``workers``. The bytes do not depend on it.
        ``reuse=False`` draws them again rather than return those drawn before.
        """
        from . import figures
        from .parallel import gc_frozen, parallel_map, processes_available

        cached = getattr(self, "_pngs", None)
        if cached is not None and reuse:
            return dict(cached)
        names = list(self.figures)
        if workers is None:
            workers = int(self.summary.get("run", {}).get("workers", 1) or 1)
        if not processes_available():
            workers = 1     # threads would not help: matplotlib holds the GIL
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(names), desc="figures", unit="fig", leave=False)
        import gc

        # the costliest figures first, so that the workers finish together (wall s on the
        # 20-wave benchmark: slip profiles 0.7, space-time 0.55, existence 0.45, montage 0.25)
        order = sorted(range(len(names)), key=lambda i: -DRAW_COST.get(names[i], 1))

        def draw(j):
            name = names[order[j]]
            made_here = name not in self.figures.made()
            try:
                png, problem = figures.to_png(self.figures[name]), None
            except Exception as exc:  # a figure that cannot be drawn must not cost the result
                problem = f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:300]
                png = figures.placeholder_png(FIGURE_TITLES.get(name, name), problem)
            if made_here:
                # a figure drawn only for its PNG is dropped at once: the figures of a
                # result are not all held in memory together (it is remade if asked for)
                self.figures._drop(name)
                gc.collect()     # a figure and its canvas form a cycle: free its buffers now
            return png, problem

        try:
            with gc_frozen():
                pngs = parallel_map(draw, len(names), workers,
                                    on_done=(lambda i, _png: bar.update(1)) if bar is not None else None)
        finally:
            if bar is not None:
                bar.close()
        out = {names[i]: pngs[j][0] for j, i in sorted(enumerate(order), key=lambda t: t[1])}
        failed = [f"the figure {names[i]!r} could not be drawn ({pngs[j][1]}); a placeholder stands in its place"
                  for j, i in sorted(enumerate(order), key=lambda t: t[1]) if pngs[j][1]]
        if failed:
            warned = self.summary.setdefault("warnings", [])
            warned.extend(w for w in failed if w not in warned)
        self._pngs = dict(out)
        return out

    def report_html(self) -> str:
        """The self-contained HTML report as a string."""
        from . import report

        return report.render_html(self, self.render_pngs())
