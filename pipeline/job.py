"""The main job: from a recording to theory verdicts, figures and a report.

:func:`analyze` opens a recording (read-only), measures its waves
(:func:`pipeline.measure.measure_recording`), links every wave to the theory
(:mod:`pipeline.link`) and returns a :class:`Result`. :meth:`Result.save`
writes the result folder atomically (:mod:`pipeline.atomic`)::

    DIR/waves.csv        one row per wave: measured columns + theory link columns
    DIR/summary.json     counts, frequencies, V0, verdicts, parameters with their
                         sources, provenance; everything run-specific (dates,
                         timings, command line) under the single key "run"
    DIR/figures/*.png    montage, space-time diagrams, existence diagram, slip
                         profiles, shear-force trace (when given)
    DIR/report.html      one self-contained page with all of it
    DIR/spacetime/*.tif, bands.csv, tracks.csv, slip_profiles.csv
                         for Fiji, trackpy, pandas (:mod:`pipeline.exports`)

Parameters are taken, for each one, from the first of: an explicit argument
(a command-line flag for ``detwave analyze``), the ``config`` file, the
``recording.toml`` sidecar next to the data, the recording itself (PCO
timestamps, TIFF tags) and the documented default. ``summary.json`` says which.

Examples
--------
>>> from pipeline import analyze                          # doctest: +SKIP
>>> result = analyze("sample_data/plus_wave")              # doctest: +SKIP
>>> result.waves[["branch", "c_m_s", "admissible"]]        # doctest: +SKIP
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

from . import link as _link
from .errors import ParameterError
from .figures import DRAW_COST, FIGURE_NAMES, FIGURE_TITLES
from .inputfiles import input_root
from .jsonable import dumps_json
from .forcetrace import ForceTrace, read_force_csv, stick_phase_stress
from .summary import COLUMN_DOC, build_summary, v0_estimates

from theory.verdict import DEFAULT_TIP_LENGTH_M

__all__ = ["analyze", "Result", "PARAMETERS", "check_parameter", "FIGURE_NAMES"]

#: Parameters of an analysis: name -> (SI unit, default, lab flag, recording.toml key).
PARAMETERS: dict[str, tuple[str, Any, str | None, str | None]] = {
    "pixel_size_m": ("m", None, "--pixel-size-um", "pixel_size_um"),
    "frame_interval_s": ("s", None, "--frame-interval-ms", "frame_interval_ms"),
    "bit_depth": ("bits", None, None, "bit_depth"),
    "v0_m_s": ("m/s", None, "--v0-mm-s", "v0_mm_s"),
    "sliding_direction": ("", "+x", "--sliding-direction", "sliding_direction"),
    "nu": ("", 0.46, "--nu", "nu"),
    "shear_modulus_pa": ("Pa", None, "--shear-modulus-mpa", "shear_modulus_mpa"),
    "contact_area_m2": ("m^2", None, "--contact-area-mm2", "contact_area_mm2"),
    "sigma_r_over_g": ("", 0.0, "--sigma-r-over-g", None),
    "shear_force": ("", None, "--shear-force", "shear_force_csv"),
    "normal_stress_pa": ("Pa", None, None, "normal_stress_kpa"),
    "tip_length_m": ("m", DEFAULT_TIP_LENGTH_M, "--tip-length-um", "tip_length_um"),
    "description": ("", None, None, "description"),
}

# plausible ranges in SI: (low, high, low_inclusive)
_RANGES = {
    "pixel_size_m": (1e-9, 1e-2, True),
    "frame_interval_s": (1e-9, 1e3, True),
    "v0_m_s": (0.0, 10.0, False),
    "nu": (0.0, 0.5, True),
    "shear_modulus_pa": (0.0, 1e11, False),
    "contact_area_m2": (0.0, 1.0, False),
    "sigma_r_over_g": (-10.0, 10.0, True),   # tension positive (docs/theory.md)
    "normal_stress_pa": (0.0, 1e9, False),
    "tip_length_m": (0.0, 1e-3, False),
}

#: Units and meaning of the theory columns of waves.csv (kept under its former name).
LINK_COLUMN_DOC = COLUMN_DOC

_FLOAT_FORMAT = "%.9g"


def check_parameter(name: str, value: Any, where: str | None = None, *, lab_factor: float = 1.0) -> Any:
    """Validate one analysis parameter (SI units); None passes through.

    Parameters
    ----------
    name : str
        A key of :data:`PARAMETERS`.
    value : any
        The value, in SI units divided by ``lab_factor`` (lab units from the CLI).
    where : str, optional
        What to name in the error (a flag, a file); defaults to ``name``.
    lab_factor : float
        Factor from the unit of ``value`` to SI.

    Raises
    ------
    ParameterError
        For a non-number, NaN, infinite, zero/negative or absurd value.
    """
    where = where or name
    if value is None:
        return None
    if name == "sliding_direction":
        if value not in ("+x", "-x"):
            raise ParameterError(where, f'must be "+x" or "-x", not {value!r}')
        return value
    if name in ("shear_force", "description"):
        return value
    if name == "bit_depth":
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= int(value) <= 32:
            raise ParameterError(where, f"must be an integer from 1 to 32, not {value!r}")
        return int(value)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(where, f"must be a number, not {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(where, f"must be a finite number, not {value!r}")
    low, high, low_incl = _RANGES[name]
    si = v * lab_factor
    if si < low or (si == low and not low_incl):
        what = "must be positive" if low == 0 and not low_incl else f"must be at least {low / lab_factor:.10g}"
        raise ParameterError(where, f"{what}, not {v:.10g}")
    if si > high:
        raise ParameterError(where, f"must be at most {high / lab_factor:.10g}, not {v:.10g}")
    return v


# ----------------------------------------------------------------------------- parameters
def _resolve_parameters(path: str, explicit: Mapping[str, Any], config: Any, label: str) -> tuple[dict, dict, dict]:
    """Values and sources of every parameter: explicit > config > sidecar > default.

    Returns (values, sources, files) with files = {"config": path|None, "sidecar": path|None}.
    """
    from .config import config_to_si, find_sidecar, load_config

    layers: list[tuple[str, dict]] = []
    files: dict[str, str | None] = {"config": None, "sidecar": None}
    layers.append((label, {k: v for k, v in explicit.items() if v is not None}))
    if config is not None:
        if isinstance(config, Mapping):
            from .config import validate_config

            cfg = validate_config(dict(config), "config")
            files["config"] = "<dict>"
        else:
            cfg = load_config(config)
            files["config"] = os.fspath(config)
        layers.append(("config", _si_layer(config_to_si(cfg))))
    sidecar = find_sidecar(path)
    if sidecar is not None:
        if files["config"] is not None and Path(files["config"]).resolve() == Path(sidecar).resolve():
            pass  # the same file given twice: it counts as --config
        else:
            layers.append(("sidecar", _si_layer(config_to_si(load_config(sidecar)))))
            files["sidecar"] = os.fspath(sidecar)
    values: dict[str, Any] = {}
    sources: dict[str, str | None] = {}
    for name, (_unit, default, _flag, _key) in PARAMETERS.items():
        for source, layer in layers:
            if name in layer:
                values[name], sources[name] = layer[name], source
                break
        else:
            values[name] = default
            sources[name] = "default" if default is not None else None
    return values, sources, files


def _si_layer(si: dict) -> dict:
    out = {k: v for k, v in si.items() if k in PARAMETERS}
    if "sliding_sign" in si:
        out["sliding_direction"] = "+x" if si["sliding_sign"] > 0 else "-x"
    if "shear_force_path" in si:  # recording.toml key shear_force_csv
        out["shear_force"] = si["shear_force_path"]
    return out


# ----------------------------------------------------------------------------- Result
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

    def render_pngs(self, progress: bool = False, workers: int | None = None) -> dict[str, bytes]:
        """Every figure as PNG bytes (name -> bytes), in report order (rendered once per result).

        ``workers`` figures are drawn at once, on forked processes where available
        (:mod:`pipeline.parallel`; matplotlib holds the GIL, threads would not help);
        default: the analysis' own ``workers``. The bytes do not depend on it.
        """
        from . import figures
        from .parallel import parallel_map, processes_available

        cached = getattr(self, "_pngs", None)
        if cached is not None:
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
            made_here = name not in self.figures._cache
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

        # the objects alive now (data frames, the measurement, modules: ~10^5) are left out of
        # the garbage collector's passes while the figures are drawn; those passes otherwise
        # cost up to a third of the drawing time (frozen before a fork, they also stay shared)
        gc.freeze()
        try:
            pngs = parallel_map(draw, len(names), workers,
                                on_done=(lambda i, _png: bar.update(1)) if bar is not None else None)
        finally:
            gc.unfreeze()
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


# ----------------------------------------------------------------------------- analyze
def _measure_recording(rec, **kwargs):
    from .measure import measure_recording

    return measure_recording(rec, **kwargs)


def analyze(
    path: "str | os.PathLike[str]",
    *,
    pixel_size_m: float | None = None,
    frame_interval_s: float | None = None,
    v0_m_s: float | None = None,
    sliding_direction: str | None = None,
    nu: float | None = None,
    shear_modulus_pa: float | None = None,
    sigma_r_over_g: float | None = None,
    shear_force: "str | os.PathLike[str] | ForceTrace | None" = None,
    contact_area_m2: float | None = None,
    config: "str | os.PathLike[str] | Mapping[str, Any] | None" = None,
    bit_depth: int | None = None,
    tip_length_m: float | None = None,
    workers: int = 2,
    progress: bool = True,
    source_label: str = "argument",
    argv: Sequence[str] | None = None,
) -> Result:
    """Measure the waves of a recording and link each to the theory.

    Parameters
    ----------
    path : path
        A recording (multi-page TIFF, numbered TIFF sequence folder or glob, PCO ``.b16``).
    pixel_size_m, frame_interval_s : float, optional
        Override the recording's metadata (SI).
    v0_m_s : float, optional
        Sliding speed magnitude; measured from the waves if not given anywhere.
    sliding_direction : {"+x", "-x"}, optional
        Direction of V0 in the image (default "+x").
    nu : float, optional
        Poisson's ratio (default 0.46, PDMS as in the paper).
    shear_modulus_pa : float, optional
        Shear modulus G; needed for τ_r/G from a force trace.
    sigma_r_over_g : float, optional
        Remote normal stress over G for the theory (default 0).
    shear_force : path or ForceTrace, optional
        Shear-force trace (time, force); needs ``contact_area_m2`` and ``shear_modulus_pa``.
        Default: the ``shear_force_csv`` of ``config``, else of the sidecar
        (with its ``shear_modulus_mpa`` and ``contact_area_mm2``).
    contact_area_m2 : float, optional
        Nominal contact area A.
    config : path or mapping, optional
        A ``recording.toml`` (lab units); explicit arguments override it, it
        overrides the sidecar next to the data.
    bit_depth : int, optional
        Significant bits of the data.
    tip_length_m : float, optional
        Tip (cohesive) length ℓ of the detached zone's edges for the theory's
        tip rule, δ = 2ℓ/Δx (default ``theory.verdict.DEFAULT_TIP_LENGTH_M``).
    workers : int
        Worker processes of the measurement and the figures (threads where forking
        is not available, :mod:`pipeline.parallel`); results do not depend on it.
    progress : bool
        Progress bars on stderr.
    source_label : str
        How explicit arguments are named in ``summary.json`` ("argument"; the CLI says "flag").
    argv : sequence of str, optional
        Command line to record in the provenance.

    Returns
    -------
    Result

    Raises
    ------
    RecordingError, MetadataError, ConfigError, AnalysisError, ParameterError
        Bad input, each naming the file or parameter.
    """
    from .errors import collect_warnings

    with collect_warnings() as seen:
        result = _analyze(path, pixel_size_m=pixel_size_m, frame_interval_s=frame_interval_s, v0_m_s=v0_m_s,
                          sliding_direction=sliding_direction, nu=nu, shear_modulus_pa=shear_modulus_pa,
                          sigma_r_over_g=sigma_r_over_g, shear_force=shear_force, contact_area_m2=contact_area_m2,
                          config=config, bit_depth=bit_depth, tip_length_m=tip_length_m, workers=workers,
                          progress=progress,
                          source_label=source_label, argv=argv)
    result.summary["warnings"] = list(seen)
    return result


def _analyze(path, *, pixel_size_m, frame_interval_s, v0_m_s, sliding_direction, nu, shear_modulus_pa,
             sigma_r_over_g, shear_force, contact_area_m2, config, bit_depth, tip_length_m, workers, progress,
             source_label, argv) -> Result:
    """:func:`analyze` without its warnings' collection."""
    from . import provenance
    from .io import open_recording

    t_start = time.perf_counter()
    run = provenance.run_info(argv)
    timings: dict[str, float] = {}
    path = os.fspath(path)
    explicit = {
        "pixel_size_m": pixel_size_m, "frame_interval_s": frame_interval_s, "bit_depth": bit_depth,
        "v0_m_s": v0_m_s, "sliding_direction": sliding_direction, "nu": nu,
        "shear_modulus_pa": shear_modulus_pa, "contact_area_m2": contact_area_m2,
        "sigma_r_over_g": sigma_r_over_g, "shear_force": shear_force, "tip_length_m": tip_length_m,
    }
    for name, value in explicit.items():
        check_parameter(name, value)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1 or workers > 256:
        raise ParameterError("workers", f"must be an integer from 1 to 256, not {workers!r}")
    values, sources, files = _resolve_parameters(path, explicit, config, source_label)
    for name in ("v0_m_s", "nu", "shear_modulus_pa", "contact_area_m2"):
        if sources[name] in ("config", "sidecar"):
            where = files[sources[name]] or name
            check_parameter(name, values[name], f"{where}: {PARAMETERS[name][3]}")

    _sigma_from_normal_stress(values, sources, files)

    # the force trace first: a malformed file should fail before the long measurement
    trace: ForceTrace | None = None
    if values["shear_force"] is not None:
        sf = values["shear_force"]
        trace = sf if isinstance(sf, ForceTrace) else read_force_csv(sf)
        if values["contact_area_m2"] is None:
            raise ParameterError("--contact-area-mm2" if source_label == "flag" else "contact_area_m2",
                                 "is needed with a shear-force trace (to turn force into stress)")
        if values["shear_modulus_pa"] is None:
            raise ParameterError("--shear-modulus-mpa" if source_label == "flag" else "shear_modulus_pa",
                                 "is needed with a shear-force trace (τ_r/G needs G)")

    t0 = time.perf_counter()
    rec = open_recording(path, pixel_size_m=values["pixel_size_m"], frame_interval_s=values["frame_interval_s"],
                         bit_depth=values["bit_depth"])
    md = rec.metadata
    for name in ("pixel_size_m", "frame_interval_s", "bit_depth"):
        src = (md.sources or {}).get(name)
        values[name] = getattr(md, name)
        sources[name] = sources[name] if src == "argument" else src
    timings["open"] = time.perf_counter() - t0

    sliding_sign = +1 if values["sliding_direction"] == "+x" else -1
    t0 = time.perf_counter()
    m = _measure_recording(rec, v0_m_s=values["v0_m_s"], sliding_sign=sliding_sign, workers=int(workers),
                           progress=progress)
    timings["measure"] = time.perf_counter() - t0
    # the measurement's own stages (mask model, streaming pass, detection, per-wave stage)
    timings.update({f"measure.{k.removesuffix('_s')}": float(v)
                    for k, v in (getattr(m, "timings", None) or {}).items()})

    msum = dict(getattr(m, "summary", {}) or {})
    waves = m.waves.copy() if m.waves is not None else pd.DataFrame()
    v0 = v0_estimates(msum, values["v0_m_s"], sources["v0_m_s"])

    t0 = time.perf_counter()
    tau_force: dict[Any, float] = {}
    tau_force_se: dict[Any, float] = {}
    if trace is not None and len(waves):
        from .forcetrace import stick_phase_stress_stderr

        starts, ends = waves["t_first_s"].to_numpy(float), waves["t_last_s"].to_numpy(float)
        g = values["shear_modulus_pa"]
        stress = stick_phase_stress(trace, values["contact_area_m2"], starts, ends)
        stress_se = stick_phase_stress_stderr(trace, values["contact_area_m2"], starts, ends)
        tau_force = dict(zip(waves["wave_id"].tolist(), (stress / g).tolist()))
        tau_force_se = dict(zip(waves["wave_id"].tolist(), (stress_se / g).tolist()))
    sigma = float(values["sigma_r_over_g"])
    linked = _link.link_waves(waves, getattr(m, "slip_profiles", None), v0_m_s=v0["used_m_s"],
                              v0_stderr_m_s=v0["used_stderr_m_s"], nu=float(values["nu"]),
                              sigma_r_over_g=sigma, tau_r_over_g_force=tau_force,
                              tau_r_over_g_force_stderr=tau_force_se, tip_length_m=float(values["tip_length_m"]),
                              sliding_sign=sliding_sign, progress=progress) \
        if len(waves) else _empty_linked(waves)
    fits = linked.attrs.get("fits", {})
    linked.attrs = {}
    timings["link"] = time.perf_counter() - t0

    duration = _duration(rec)
    summary = build_summary(rec, msum, linked, values, sources, files, v0, duration, trace, PARAMETERS)
    from .exports import FORMAT_VERSION

    summary = {"schema": summary.pop("schema"), "format_version": FORMAT_VERSION, **summary}
    summary["provenance"] = {"software": provenance.software_versions(), "input": rec.identity()}
    timings["total_analyze"] = time.perf_counter() - t_start
    run["timings_s"] = {k: round(v, 3) for k, v in timings.items()}
    run["workers"] = int(workers)
    summary["run"] = run
    result = Result(waves=linked, summary=summary, measurement=m, recording=rec, force_trace=trace,
                    parameters={**values, "sliding_sign": sliding_sign, "v0_used_m_s": v0["used_m_s"]})
    result.parameters["_fits"] = fits
    result.parameters["_path"] = input_root(path)
    return result


def _sigma_from_normal_stress(values: dict, sources: dict, files: dict) -> None:
    """σ_r/G from ``normal_stress_kpa`` when σ_r/G itself is not given.

    ``normal_stress_kpa`` is the mean contact pressure (positive when the lens
    presses on the block); the theory's σ_r is positive in tension, so
    σ_r/G = −p/G. Without G the pressure cannot be used: a warning says so.
    """
    import warnings

    from .errors import DetwaveWarning

    p = values.get("normal_stress_pa")
    if p is None or sources.get("sigma_r_over_g") not in ("default", None):
        return
    where = files.get(sources.get("normal_stress_pa")) or "recording.toml"
    if values.get("shear_modulus_pa") is None:
        warnings.warn(f"{where}: normal_stress_kpa is given but not shear_modulus_mpa, so σr/G stays "
                      f"{values['sigma_r_over_g']:g}: give shear_modulus_mpa (or --shear-modulus-mpa)",
                      DetwaveWarning, stacklevel=2)
        return
    values["sigma_r_over_g"] = check_parameter("sigma_r_over_g", -float(p) / float(values["shear_modulus_pa"]),
                                               f"{where}: normal_stress_kpa / shear_modulus_mpa")
    sources["sigma_r_over_g"] = "normal_stress_kpa"


def _empty_linked(waves: pd.DataFrame) -> pd.DataFrame:
    out = waves.copy()
    for col in _link.LINK_COLUMNS:
        out[col] = pd.Series(dtype=float if col not in ("tau_source", "link_note", "admissible") else object)
    return out


def _duration(rec) -> float:
    times = getattr(rec.metadata, "frame_times_s", None)
    if times is not None and len(times) > 1 and np.isfinite(times).any():
        return float(np.nanmax(times) - np.nanmin(times))
    fi = rec.metadata.frame_interval_s
    return float((len(rec) - 1) * fi) if fi else math.nan
