"""The job: from a recording to theory verdicts (:func:`analyze`), in named steps.

1. :func:`_check_arguments`: the explicit arguments, in SI (:mod:`pipeline.parameters`);
2. :func:`_config_layer`: ``config`` (a ``recording.toml`` or a mapping), read and validated once;
3. :func:`_open`: the recording, opened read-only by :func:`pipeline.io.open_recording`,
   which also reads the ``recording.toml`` next to the data, once;
4. :func:`_resolve`: each parameter from the first of: an explicit argument (a flag of
   ``detwave analyze``), the ``config`` file, the sidecar, the recording itself (PCO
   timestamps, TIFF tags) and the documented default; ``summary.json`` says which;
   every missing required value is named at once;
5. :func:`_force_trace`: the shear-force trace, read before the long measurement;
6. :func:`run_measurement`: the waves (:func:`pipeline.measure.measure_recording`);
7. :func:`_link_to_theory`: every wave linked to the theory (:mod:`pipeline.link`);
8. :func:`_summary`: ``summary.json`` (:func:`pipeline.summary.build_summary`) with
   provenance and the run's timings.

The result, and how it is written, is :class:`pipeline.result.Result`.

Examples
--------
>>> from pipeline import analyze                          # doctest: +SKIP
>>> result = analyze("sample_data/plus_wave")              # doctest: +SKIP
>>> result.waves[["branch", "c_m_s", "admissible"]]        # doctest: +SKIP
>>> result.save("results/plus_wave", force=True)           # doctest: +SKIP
"""
from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

from . import link as _link
from .errors import DetwaveWarning, MetadataError, ParameterError
from .forcetrace import ForceTrace, read_force_csv, stick_phase_stress, stick_phase_stress_stderr
from .inputfiles import input_root
from .parameters import METADATA, PARAMETERS, REQUIRED, SPECS, check_parameter, missing_message
from .result import Result
from .steering import steer_recording
from .summary import build_summary, v0_estimates

__all__ = ["analyze", "run_measurement"]


def run_measurement(rec, **kwargs):
    """The measurement step of :func:`analyze`: :func:`pipeline.measure.measure_recording`.

    The one seam of the job: a test that checks the link and the outputs replaces it
    (``monkeypatch.setattr(pipeline.analysis, "run_measurement", fake)``) with a
    measurement of known truth.
    """
    from .measure import measure_recording

    return measure_recording(rec, **kwargs)


def analyze(path: "str | os.PathLike[str]", *, pixel_size_m: float | None = None,
            frame_interval_s: float | None = None, v0_m_s: float | None = None,
            sliding_direction: str | None = None, nu: float | None = None, shear_modulus_pa: float | None = None,
            sigma_r_over_g: float | None = None, shear_force: "str | os.PathLike[str] | ForceTrace | None" = None,
            contact_area_m2: float | None = None, config: "str | os.PathLike[str] | Mapping[str, Any] | None" = None,
            bit_depth: int | None = None, tip_length_m: float | None = None,
            lines: "Sequence[float] | str | None" = None, line_rows: "Sequence[float] | str | None" = None,
            roi: "str | os.PathLike[str] | None" = None, frames: str | None = None, crop: str | None = None,
            workers: int = 2,
            progress: bool = True, source_label: str = "argument", argv: Sequence[str] | None = None) -> Result:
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
    lines, line_rows, roi : optional
        The space–time lines, one way (:mod:`pipeline.steering`): fractions of the
        contact strip's width, image rows at the middle column, or the line ROIs
        of an ImageJ ``.roi`` / RoiSet ``.zip`` (whose rectangle ROI is the region).
    frames, crop : str, optional
        Only frames ``"START:STOP"`` and pixels ``"X0:X1,Y0:Y1"``; frame numbers in
        the outputs then count from START, times stay the recording's.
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

    explicit = {
        "pixel_size_m": pixel_size_m, "frame_interval_s": frame_interval_s, "bit_depth": bit_depth,
        "v0_m_s": v0_m_s, "sliding_direction": sliding_direction, "nu": nu,
        "shear_modulus_pa": shear_modulus_pa, "contact_area_m2": contact_area_m2,
        "sigma_r_over_g": sigma_r_over_g, "shear_force": shear_force, "tip_length_m": tip_length_m,
        "lines": lines, "line_rows": line_rows, "roi": roi, "frames": frames, "crop": crop,
    }
    with collect_warnings() as seen:
        result = _run(os.fspath(path), explicit, config=config, workers=workers, progress=progress,
                      source_label=source_label, argv=argv)
    result.summary["warnings"] = list(seen)
    return result


@dataclass
class _Inputs:
    """What the steps before the measurement settle."""

    rec: Any
    values: dict
    sources: dict
    files: dict
    trace: ForceTrace | None
    user_lines: Any = None


def _run(path: str, explicit: dict, *, config, workers, progress, source_label, argv) -> Result:
    """:func:`analyze` without its warnings' collection."""
    from . import provenance

    t_start = time.perf_counter()
    run = provenance.run_info(argv)
    timings: dict[str, float] = {}
    _check_arguments(explicit, workers)
    t0 = time.perf_counter()
    inputs = _resolve(path, explicit, config, source_label)
    timings["open"] = time.perf_counter() - t0
    values = inputs.values
    sliding_sign = +1 if values["sliding_direction"] == "+x" else -1
    t0 = time.perf_counter()
    m = run_measurement(inputs.rec, v0_m_s=values["v0_m_s"], sliding_sign=sliding_sign, workers=int(workers),
                        progress=progress, user_lines=inputs.user_lines)
    timings["measure"] = time.perf_counter() - t0
    # the measurement's own stages (mask model, streaming pass, detection, per-wave stage)
    timings.update({f"measure.{k.removesuffix('_s')}": float(v) for k, v in m.timings.items()})
    msum = dict(m.summary)
    v0 = v0_estimates(msum, values["v0_m_s"], inputs.sources["v0_m_s"])
    t0 = time.perf_counter()
    linked, fits = _link_to_theory(m, values, v0, inputs.trace, sliding_sign, progress)
    timings["link"] = time.perf_counter() - t0
    summary = _summary(inputs, msum, linked, v0)
    timings["total_analyze"] = time.perf_counter() - t_start
    run["timings_s"] = {k: round(v, 3) for k, v in timings.items()}
    run["workers"] = int(workers)
    summary["run"] = run
    result = Result(waves=linked, summary=summary, measurement=m, recording=inputs.rec, force_trace=inputs.trace,
                    parameters={**values, "sliding_sign": sliding_sign, "v0_used_m_s": v0["used_m_s"]})
    result.parameters["_fits"] = fits
    result.parameters["_path"] = input_root(path)
    return result


def _check_arguments(explicit: Mapping[str, Any], workers: Any) -> None:
    """Step 1: every explicit argument (SI) and ``workers``, before anything is read."""
    for name, value in explicit.items():
        check_parameter(name, value)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1 or workers > 256:
        raise ParameterError("workers", f"must be an integer from 1 to 256, not {workers!r}")


def _config_layer(config: "str | os.PathLike[str] | Mapping[str, Any]") -> tuple[dict, str]:
    """Step 2: ``config`` validated (a file is read once) and in SI; and how summary.json names it."""
    from .config import config_to_si, load_config, validate_config

    if isinstance(config, Mapping):
        return _si_layer(config_to_si(validate_config(dict(config), "config"))), "<dict>"
    return _si_layer(config_to_si(load_config(config))), os.fspath(config)


def _si_layer(si: dict) -> dict:
    """A config's SI keys as parameter names (``sliding_sign`` and ``shear_force_path`` renamed)."""
    out = {k: v for k, v in si.items() if k in SPECS}
    if "sliding_sign" in si:
        out["sliding_direction"] = "+x" if si["sliding_sign"] > 0 else "-x"
    if "shear_force_path" in si:  # recording.toml key shear_force_csv
        out["shear_force"] = si["shear_force_path"]
    return out


def _open(path: str, layers: list[tuple[str, dict]]):
    """Step 3: the recording, with the first layer's metadata as arguments; its sidecar is read here, once."""
    from .io import open_recording

    def first(name):
        return next((layer[name] for _source, layer in layers if name in layer), None)

    return open_recording(path, **{name: first(name) for name in METADATA})


def _same_file(a: str | None, b: str | None) -> bool:
    return a is not None and b is not None and Path(a).resolve() == Path(b).resolve()


def _resolve(path: str, explicit: Mapping[str, Any], config: Any, label: str) -> _Inputs:
    """Steps 2–5: values and sources of every parameter (explicit > config > sidecar > recording >
    default), the recording and the force trace."""
    layers: list[tuple[str, dict]] = [(label, {k: v for k, v in explicit.items() if v is not None})]
    files: dict[str, str | None] = {"config": None, "sidecar": None}
    if config is not None:
        layer, files["config"] = _config_layer(config)
        layers.append(("config", layer))
    rec = _open(path, layers)
    md = rec.metadata
    # the same file given as --config and found next to the data counts once, as --config
    if md.sidecar_path is not None and not _same_file(files["config"], md.sidecar_path):
        layers.append(("sidecar", _si_layer(md.sidecar)))
        files["sidecar"] = os.fspath(md.sidecar_path)
    values: dict[str, Any] = {}
    sources: dict[str, str | None] = {}
    for name, spec in SPECS.items():
        for source, layer in layers:
            if name in layer:
                values[name], sources[name] = layer[name], source
                break
        else:
            values[name] = spec.default
            sources[name] = "default" if spec.default is not None else None
    for name in METADATA:   # the recording's own value, unless an argument (or --config) overrode it
        src = (md.sources or {}).get(name)
        values[name] = getattr(md, name)
        sources[name] = sources[name] if src == "argument" else src
    missing = [name for name in REQUIRED if values[name] is None]
    if missing:
        raise MetadataError(rec.path, missing_message(missing))
    _sigma_from_normal_stress(values, sources, files)
    trace = _force_trace(values, label)
    rec, user_lines = steer_recording(rec, frames=values["frames"], crop=values["crop"], roi=values["roi"],
                                      lines=values["lines"], line_rows=values["line_rows"])
    return _Inputs(rec, values, sources, files, trace, user_lines)


def _force_trace(values: Mapping[str, Any], label: str) -> ForceTrace | None:
    """Step 5: the shear-force trace, and the two parameters it needs, before the long measurement."""
    sf = values["shear_force"]
    if sf is None:
        return None
    trace = sf if isinstance(sf, ForceTrace) else read_force_csv(sf)
    why = {"contact_area_m2": "to turn force into stress", "shear_modulus_pa": "τ_r/G needs G"}
    missing = [name for name in why if values[name] is None]
    if missing:      # every one missing at once, by its flag on the command line
        where = " and ".join(SPECS[n].flag if label == "flag" else n for n in missing)
        raise ParameterError(where, f"{'is' if len(missing) == 1 else 'are'} needed with a shear-force trace "
                             f"({'; '.join(why[n] for n in missing)})")
    return trace


def _sigma_from_normal_stress(values: dict, sources: dict, files: dict) -> None:
    """σ_r/G from ``normal_stress_kpa`` when σ_r/G itself is not given.

    ``normal_stress_kpa`` is the mean contact pressure (positive when the lens
    presses on the block); the theory's σ_r is positive in tension, so
    σ_r/G = −p/G. Without G the pressure cannot be used: a warning says so.
    """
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


def _link_to_theory(m, values: Mapping[str, Any], v0: Mapping[str, Any], trace: ForceTrace | None, sliding_sign: int,
          progress: bool) -> tuple[pd.DataFrame, dict]:
    """Step 7: the waves linked to the theory, and the slip-profile fits (for the figures)."""
    waves = m.waves.copy()
    if not len(waves):
        return _empty_linked(waves), {}
    tau_force: dict[Any, float] = {}
    tau_force_se: dict[Any, float] = {}
    if trace is not None:
        starts, ends = waves["t_first_s"].to_numpy(float), waves["t_last_s"].to_numpy(float)
        g = values["shear_modulus_pa"]
        stress = stick_phase_stress(trace, values["contact_area_m2"], starts, ends)
        stress_se = stick_phase_stress_stderr(trace, values["contact_area_m2"], starts, ends)
        tau_force = dict(zip(waves["wave_id"].tolist(), (stress / g).tolist()))
        tau_force_se = dict(zip(waves["wave_id"].tolist(), (stress_se / g).tolist()))
    linked = _link.link_waves(waves, m.slip_profiles, v0_m_s=v0["used_m_s"], v0_stderr_m_s=v0["used_stderr_m_s"],
                              nu=float(values["nu"]), sigma_r_over_g=float(values["sigma_r_over_g"]),
                              tau_r_over_g_force=tau_force, tau_r_over_g_force_stderr=tau_force_se,
                              tip_length_m=float(values["tip_length_m"]), sliding_sign=sliding_sign,
                              progress=progress)
    fits = linked.attrs.get("fits", {})
    linked.attrs = {}
    return linked, fits


def _empty_linked(waves: pd.DataFrame) -> pd.DataFrame:
    out = waves.copy()
    for col in _link.LINK_COLUMNS:
        out[col] = pd.Series(dtype=float if col not in ("tau_source", "link_note", "admissible") else object)
    return out


def _summary(inputs: _Inputs, msum: dict, linked: pd.DataFrame, v0: Mapping[str, Any]) -> dict:
    """Step 8: summary.json (its ``run`` and ``warnings`` are added by the caller)."""
    from . import provenance
    from .exports import FORMAT_VERSION

    rec = inputs.rec
    summary = build_summary(rec, msum, linked, inputs.values, inputs.sources, inputs.files, v0, _duration(rec),
                            inputs.trace, PARAMETERS)
    summary = {"schema": summary.pop("schema"), "format_version": FORMAT_VERSION, **summary}
    summary["provenance"] = {"software": provenance.software_versions(), "input": rec.identity()}
    return summary


def _duration(rec) -> float:
    times = rec.metadata.frame_times_s
    if times is not None and len(times) > 1 and np.isfinite(times).any():
        return float(np.nanmax(times) - np.nanmin(times))
    fi = rec.metadata.frame_interval_s
    return float((len(rec) - 1) * fi) if fi else math.nan
