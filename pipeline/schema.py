"""Every column of every CSV of a result folder, once: name, dtype, unit, meaning, producer.

The tables of a result folder (``waves.csv``, ``bands.csv``, ``tracks.csv``,
``slip_profiles.csv``) are described here and nowhere else: ``summary.json``
documents the columns of ``waves.csv`` from :data:`FILES`, the report labels
its waves table from :attr:`Column.label` and shows an error beside a value
from :attr:`Column.stderr`, and the writers (:mod:`pipeline.exports`,
:mod:`pipeline.link`) take their column order from here. The CSV text itself
(float format, empty cells, ``true``/``false``, the optional
``# detwave <version>`` line) is :func:`csv_text`.

Conventions: every column name carries its unit (``_m``, ``_s``, ``_px``,
``_um``, ``_m_s``); a column without a suffix is a count, an index, a name or a
ratio (trackpy's ``x, y`` are pixels, by trackpy's convention). ``producer`` is
the module that computes the column's values.

Examples
--------
>>> [c.name for c in FILES["slip_profiles.csv"]]
['wave_id', 't_s', 'x_m', 'ux_m', 'method', 'frame']
>>> column("waves.csv", "c_m_s").unit
'm/s'
"""
from __future__ import annotations

import io
import math
from dataclasses import dataclass
from typing import Iterable, Mapping

__all__ = ["Column", "FILES", "FORMAT_VERSION", "FLOAT_FORMAT", "DTYPES", "REPORT_WAVE_COLUMNS",
           "column", "columns_of", "names", "meanings", "version_comment", "csv_text"]

#: Version of the result folder's file formats (bump when a column or a file changes meaning).
FORMAT_VERSION = "detwave.outputs/1"

#: printf format of every float in a CSV: 9 significant digits keep a float32 exact and a
#: float64 to 1e-9 relative, far below any stated error, while the files stay byte-reproducible
FLOAT_FORMAT = "%.9g"

#: The values of :attr:`Column.dtype`: how a cell reads back (empty cells are missing values).
DTYPES = ("int", "float", "str", "bool")

MEASURE, LINK, EXPORTS = "pipeline.measure", "pipeline.link", "pipeline.exports"


@dataclass(frozen=True)
class Column:
    """One column of an output table.

    Attributes
    ----------
    name : str
        The header.
    dtype : str
        One of :data:`DTYPES`.
    unit : str
        SI or lab unit of the values as written (``""``: a count, an index, a name or a ratio).
    meaning : str
        What the value is, in one sentence (summary.json and the report show it).
    producer : str
        The module that computes the values.
    label : str
        Header of the column in the report's waves table (``""``: not shown there).
    stderr : str
        The column holding this one's standard error (``""``: none).
    """

    name: str
    dtype: str
    unit: str
    meaning: str
    producer: str
    label: str = ""
    stderr: str = ""


def _m(name, dtype, unit, meaning, label="", stderr=""):
    return Column(name, dtype, unit, meaning, MEASURE, label, stderr)


def _l(name, dtype, unit, meaning, label="", stderr=""):
    return Column(name, dtype, unit, meaning, LINK, label, stderr)


def _x(name, dtype, unit, meaning):
    return Column(name, dtype, unit, meaning, EXPORTS)


_WAVES = (
    _m("wave_id", "int", "", "the wave's number in the recording, in time order (from 0)", "wave"),
    _m("branch", "str", "", "+ (Schallamach wave, c > 0) or − (separation pulse, c < 0)", "branch"),
    _m("c_m_s", "float", "m/s", "wave speed along the strip, signed: > 0 along V0 (m/s)", "c (m/s)", "c_stderr_m_s"),
    _m("c_stderr_m_s", "float", "m/s", "standard error of c_m_s (m/s)"),
    _m("dx_um", "float", "µm", "unit slip Δx from the texture's shift across the wave, positive along V0 (µm)",
       "Δx (µm)", "dx_stderr_um"),
    _m("dx_stderr_um", "float", "µm", "standard error of dx_um (µm)"),
    _m("dx_tracks_um", "float", "µm", "unit slip from the particles' step, independent of dx_um (µm; empty when too "
       "few particles agree)", stderr="dx_tracks_stderr_um"),
    _m("zone_width_um", "float", "µm", "width of the detached zone along the strip on its centre line at "
       "mid-crossing, the exposure's motion blur removed (µm; empty when the smear exceeds 1.5 widths)",
       "zone W (µm)", "zone_width_stderr_um"),
    _m("frame_first", "int", "", "first frame in which the wave is seen (index from 0)"),
    _m("frame_last", "int", "", "last frame in which the wave is seen (index from 0)"),
    _m("t_first_s", "float", "s", "time of frame_first (s)", "t first (s)"),
    _m("t_last_s", "float", "s", "time of frame_last (s)"),
    _m("t_center_s", "float", "s", "time the zone's centre crosses the middle of the view (s; empty when outside "
       "the recording)"),
    _m("x_first_px", "float", "px", "the zone centre's fitted x at t_first_s, image column (px)"),
    _m("x_last_px", "float", "px", "the zone centre's fitted x at t_last_s, image column (px)"),
    _m("n_frames_fit", "int", "", "frames in the centre's straight-line fit"),
    _m("lines_used", "str", "", "the lines P1–P3 whose fit entered c_m_s, comma-separated (long form: bands.csv)"),
    _m("dx_agreement_um", "float", "µm", "dx_tracks_um − dx_um (µm)"),
    _m("dx_tracks_stderr_um", "float", "µm", "standard error of dx_tracks_um (µm)"),
    _m("n_slip_windows", "int", "", "texture windows whose shifts gave dx_um"),
    _m("c_lines_m_s", "str", "m/s", "speed fitted on each line, as line=value;… in m/s (long form: bands.csv, v_m_s "
       "along the image axis)"),
    _m("zone_width_stderr_um", "float", "µm", "standard error of zone_width_um (µm)"),
    _m("zone_width_over_dx", "float", "", "zone_width_um / |dx_um|: the detached zone's width in units of the unit "
       "slip (the theory predicts 1)", "W/Δx (theory: 1)"),
    _m("complete", "bool", "", "true when the wave entered and left the view inside the recording (false: cut off "
       "by its start or end)", "complete"),
    _l("v0_m_s", "float", "m/s", "sliding speed V0 used for the link (m/s)"),
    _l("v0_over_c", "float", "", "V0/c, signed: > 0 on the + branch, < 0 on the − branch", "V0/c", "v0_over_c_stderr"),
    _l("alpha", "float", "rad", "half-width of the detached zone in co-moving angle, π|V0/c| (rad)", "α"),
    _l("a", "float", "", "tan(α/2)"),
    _l("k_per_m", "float", "1/m", "wavenumber 2π|V0/c|/Δx (1/m)", "k (1/m)"),
    _l("tau_r_over_g_fit", "float", "", "τ_r/G fitted to the observed slip profile (empty when the slip is not "
       "resolved)", "τr/G fit", "tau_r_over_g_fit_stderr"),
    _l("tau_r_over_g_fit_stderr", "float", "", "standard error of tau_r_over_g_fit"),
    _l("fit_time_offset_s", "float", "s", "time the centre of the detached zone passes the mean observation point (s)"),
    _l("tau_r_over_g_force", "float", "", "τ_r/G from the shear force over the stick phase before the wave",
       "τr/G force", "tau_r_over_g_force_stderr"),
    _l("tau_r_over_g_used", "float", "", "τ_r/G used for the verdict (force if given, else fit)",
       stderr="tau_r_over_g_used_stderr"),
    _l("tau_source", "str", "", "where τ_r/G for the verdict came from: force, fit or none", "τ used"),
    _l("max_abs_v0_over_c", "float", "", "existence boundary: largest |V0/c| admitted at this τ_r/G", "bound |V0/c|"),
    _l("tau_r_over_g_admissible_max", "float", "", "largest τ_r/G at which the theory admits this V0/c (needs no "
       "τ_r/G)", "max τr/G"),
    _l("admissible", "str", "", "the verdict: yes, no, marginal (the 95 % region of the measured point straddles "
       "the existence boundary) or undecided (no τ_r/G)", "admissible"),
    _l("margin", "float", "", "distance to the existence boundary in |V0/c| (theory.existence.margin; > 0 inside)",
       "margin", "margin_stderr"),
    _l("slip_profile_rmse", "float", "", "RMSE of observed − predicted u_x over the samples inside the slip ramp "
       "(|η| < α), at the τ_r/G used, in units of Δx; empty with fewer than 3 such samples", "slip RMSE (Δx)"),
    _l("slip_fit_rmse", "float", "", "RMSE of the free fit of τ_r/G and time offset over all samples (plateaus "
       "included), in units of Δx"),
    _l("slip_profile_points", "int", "", "number of slip samples fitted"),
    _l("link_note", "str", "", "why a link quantity is missing"),
    _l("v0_over_c_stderr", "float", "", "standard error of V0/c (from those of c and V0)"),
    _l("tau_r_over_g_force_stderr", "float", "", "standard error of tau_r_over_g_force (the trace's noise about the "
       "stick-phase ramp)"),
    _l("tau_r_over_g_used_stderr", "float", "", "standard error of tau_r_over_g_used (a slip fit's includes a "
       "systematic 0.25, docs/verdicts.md)"),
    _l("p_admissible", "float", "", "probability that the wave is admissible, given the errors of V0/c and τ_r/G",
       "P(admissible)"),
    _l("margin_stderr", "float", "", "standard error of margin"),
    _l("slip_ramp_points", "int", "", "slip samples inside the slip ramp (|η| < α) of the prediction used"),
    _l("gap_ok", "bool", "", "whether the detached zone stays open (u_z away from the indenter) at the measured "
       "point: the gap condition, reported beside the verdict, which is the slip condition's (docs/theory.md)"),
    _l("min_gap_over_dx", "float", "", "smallest normal opening over the zone, in units of Δx (< 0: the zone would "
       "overlap)"),
    _l("binding", "str", "", "which condition fails (slip, gap, both) or, if both hold, which is closer to failing"),
    _l("tip_zone_delta", "float", "", "the theory's tip rule δ = 2ℓ/Δx used for this wave"),
    _l("tip_length_flip_m", "float", "m", "tip length ℓ (m) within 10× of the one used at which the slip verdict "
       "would flip (empty: none)"),
)

_BANDS = (
    _x("wave_id", "int", "", "the wave (waves.csv's wave_id)"),
    _x("line", "str", "", "the fitted line: P1…, centre, edge_lo and edge_hi (the band's two edges) or halfpeak"),
    _x("frame_first", "int", "", "the wave's first frame (waves.csv)"),
    _x("frame_last", "int", "", "the wave's last frame (waves.csv)"),
    _x("t_first_s", "float", "s", "first time of the fit (s)"),
    _x("t_last_s", "float", "s", "last time of the fit (s)"),
    _x("t_ref_s", "float", "s", "reference time t_ref of the line x(t) = x_ref + v (t − t_ref) (s)"),
    _x("x_ref_m", "float", "m", "x at t_ref along the image axis, from the left edge (m)"),
    _x("v_m_s", "float", "m/s", "the band's speed along the image axis (m/s)"),
    _x("v_stderr_m_s", "float", "m/s", "standard error of v_m_s (m/s)"),
    _x("x_first_m", "float", "m", "the fitted x at t_first_s (m)"),
    _x("x_last_m", "float", "m", "the fitted x at t_last_s (m)"),
    _x("x_ref_px", "float", "px", "x_ref_m in pixels (px)"),
    _x("v_px_s", "float", "px/s", "v_m_s in pixels per second (px/s)"),
    _x("n_points", "int", "", "points in the straight-line fit"),
)

_TRACKS = (
    _x("particle", "int", "", "the particle's number, unique over the recording (trackpy's particle)"),
    _x("frame", "int", "", "the frame (index from 0)"),
    _x("x", "float", "px", "x in pixels of the frame (trackpy's convention)"),
    _x("y", "float", "px", "y in pixels of the frame (trackpy's convention)"),
    _x("x_um", "float", "µm", "x in µm"),
    _x("y_um", "float", "µm", "y in µm"),
    _x("t_s", "float", "s", "the frame's time (s)"),
    _x("wave_id", "int", "", "the wave whose unit slip the particle's step measures (−1: none)"),
)

_SLIP = (
    _x("wave_id", "int", "", "the wave (waves.csv's wave_id)"),
    _x("t_s", "float", "s", "time of the sample (s)"),
    _x("x_m", "float", "m", "the observation point along the image axis, from the left edge (m)"),
    _x("ux_m", "float", "m", "the material's displacement since before the wave, along the image axis (+ to the "
       "right; m)"),
    _x("method", "str", "", "texture (texture registration) or marker (a particle followed through the zone)"),
    _x("frame", "int", "", "the frame of the sample (index from 0)"),
)

#: The columns of each table of a result folder, in the order they are written.
FILES: Mapping[str, tuple[Column, ...]] = {
    "waves.csv": _WAVES, "bands.csv": _BANDS, "tracks.csv": _TRACKS, "slip_profiles.csv": _SLIP,
}

#: The columns of the report's waves table, in its order (each has a :attr:`Column.label`).
REPORT_WAVE_COLUMNS = ("wave_id", "branch", "c_m_s", "dx_um", "zone_width_um", "zone_width_over_dx", "t_first_s", "v0_over_c", "alpha", "k_per_m",
                       "tau_r_over_g_force", "tau_r_over_g_fit", "tau_source", "max_abs_v0_over_c",
                       "tau_r_over_g_admissible_max", "admissible", "p_admissible", "margin",
                       "slip_profile_rmse", "complete")


def column(file: str, name: str) -> Column:
    """The column ``name`` of ``file`` (a KeyError names both when there is none).

    Examples
    --------
    >>> column("tracks.csv", "x").unit
    'px'
    """
    for c in FILES[file]:
        if c.name == name:
            return c
    raise KeyError(f"{file} has no column {name!r}")


def columns_of(file: str, *, producer: str | None = None) -> tuple[Column, ...]:
    """The columns of ``file`` in their order, optionally only those of one producer.

    Examples
    --------
    >>> [c.name for c in columns_of("waves.csv", producer="pipeline.link")][:3]
    ['v0_m_s', 'v0_over_c', 'alpha']
    """
    return tuple(c for c in FILES[file] if producer is None or c.producer == producer)


def names(file: str, *, producer: str | None = None) -> tuple[str, ...]:
    """The column names of ``file`` in their order (see :func:`columns_of`).

    Examples
    --------
    >>> names("tracks.csv")[:4]
    ('particle', 'frame', 'x', 'y')
    """
    return tuple(c.name for c in columns_of(file, producer=producer))


def meanings(file: str, *, exclude: Iterable[str] = ()) -> dict[str, str]:
    """name -> meaning of the columns of ``file``, in their order.

    Examples
    --------
    >>> meanings("slip_profiles.csv")["method"][:7]
    'texture'
    """
    skip = set(exclude)
    return {c.name: c.meaning for c in FILES[file] if c.name not in skip}


def version_comment() -> str:
    """The ``# detwave <version>`` line (with its newline) that may head a CSV.

    Examples
    --------
    >>> version_comment().startswith("# detwave ")
    True
    """
    from ._version import __version__

    return f"# detwave {__version__} ({FORMAT_VERSION})\n"


def _cell(v):
    """An object cell as written: missing -> empty, a bool -> true/false, anything else as it is."""
    import numpy as np

    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    return v


def csv_text(df, *, comment: bool = False) -> str:
    """A table as CSV text: :data:`FLOAT_FORMAT`, missing values empty, booleans ``true``/``false``,
    ``\\n`` line ends, no index; with ``comment`` the :func:`version_comment` line first.

    Examples
    --------
    >>> import pandas as pd
    >>> print(csv_text(pd.DataFrame({"a": [0.1 + 0.2, float("nan")], "ok": [True, None]})), end="")
    a,ok
    0.3,true
    ,
    """
    import pandas as pd

    out = df.copy()
    for col in out.columns:
        if out[col].dtype == object:
            out[col] = out[col].map(_cell)
        elif pd.api.types.is_bool_dtype(out[col]):
            out[col] = out[col].map(lambda v: str(bool(v)).lower())
    buf = io.StringIO()
    if comment:
        buf.write(version_comment())
    out.to_csv(buf, index=False, float_format=FLOAT_FORMAT, lineterminator="\n", na_rep="")
    return buf.getvalue()
