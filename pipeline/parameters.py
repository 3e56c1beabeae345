"""The analysis parameters: one table, read by the config file, the job and the CLI.

Each :class:`Parameter` says, once, everything the code needs to know about one
input of :func:`pipeline.analyze`: its SI name and unit, the lab unit of its
flag and its ``recording.toml`` key with the power of ten between them, the flag
of ``detwave analyze`` / ``detwave batch``, the key, the accepted range (in lab
units, as a user reads it), the default and the help text.

* :mod:`pipeline.config` validates ``recording.toml`` against it
  (:func:`check_file_value`) and converts keys to SI (:func:`to_si`);
* the job (:mod:`pipeline.analysis`) validates arguments with
  :func:`check_parameter`, merges the layers by :data:`SPECS` and names every
  missing required value at once (:func:`missing_message`);
* the CLI (:mod:`pipeline.cli.analyze`, :mod:`pipeline.cli.batch`) derives its
  flags from it (:func:`add_flags`) and reads them back in SI
  (:func:`kwargs_from_flags`).

Examples
--------
>>> p = SPECS["pixel_size_m"]
>>> p.flag, p.toml_key, p.lab_unit, to_si(p, 2.5)
('--pixel-size-um', 'pixel_size_um', 'µm', 2.5e-06)
>>> check_parameter("nu", 0.46)
0.46
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np

from .errors import ConfigError, ParameterError, escape_for_message

from theory.verdict import DEFAULT_TIP_LENGTH_M

__all__ = ["Parameter", "SPECS", "PARAMETERS", "METADATA", "REQUIRED", "check_parameter", "check_file_value", "to_si",
           "missing_message", "BY_KEY", "add_flags", "kwargs_from_flags", "flag_number"]


@dataclass(frozen=True)
class Parameter:
    """One analysis parameter.

    Attributes
    ----------
    name : str
        SI name: the keyword of :func:`pipeline.analyze`, the key of ``summary.json["parameters"]``.
    unit : str
        SI unit ("" for a pure number or text).
    kind : {"number", "integer", "direction", "path", "text", "fractions", "rows", "frames", "crop"}
        The last four are the measurement's steering (:mod:`pipeline.steering`): text
        (a flag, or a TOML string or array) parsed into a tuple of numbers, or kept as
        the canonical text ``START:STOP`` / ``X0:X1,Y0:Y1``.
    default : any
        Used when no layer gives a value (None: unknown until measured or given).
    lab_unit : str
        Unit of the flag and of the ``recording.toml`` key.
    exponent : int
        SI value = lab value × 10**exponent (a division by 10**-exponent when negative,
        so that 2.5 µm is exactly the double 2.5e-06 m).
    flag : str or None
        Option of ``detwave analyze`` and ``detwave batch``.
    toml_key : str or None
        Key of ``recording.toml``.
    low, high : float or None
        Accepted range, lab units.
    low_inclusive : bool
        Whether ``low`` itself is accepted.
    positive : bool
        Whether a value <= 0 is told "must be positive" (rather than "must be at least low").
    required : bool
        The measurement cannot run without it.
    words : str
        What a message calls it ("pixel size").
    help : str
        Help text of the flag.
    metavar : str or None
        Placeholder of the flag's value in ``--help``.
    in_metadata : bool
        The recording itself may tell it (:class:`pipeline.io.Metadata`: timestamps, TIFF tags, the data).
    advertised : bool
        False for a flag that exists but that summary.json does not name (the bit depth:
        the data tell it; the flag is an override of last resort).
    """

    name: str
    unit: str
    kind: str
    default: Any = None
    lab_unit: str = ""
    exponent: int = 0
    flag: str | None = None
    toml_key: str | None = None
    low: float | None = None
    high: float | None = None
    low_inclusive: bool = True
    positive: bool = False
    required: bool = False
    words: str = ""
    help: str = ""
    metavar: str | None = None
    in_metadata: bool = False
    advertised: bool = True


_TABLE = (
    Parameter("pixel_size_m", "m", "number", lab_unit="µm", exponent=-6, flag="--pixel-size-um",
              toml_key="pixel_size_um", low=1e-3, high=1e4, required=True, words="pixel size",
              help="pixel size in the object plane (µm)", metavar="UM", in_metadata=True),
    Parameter("frame_interval_s", "s", "number", lab_unit="ms", exponent=-3, flag="--frame-interval-ms",
              toml_key="frame_interval_ms", low=1e-6, high=1e6, required=True, words="frame interval",
              help="time between frames (ms)", metavar="MS", in_metadata=True),
    Parameter("bit_depth", "bits", "integer", lab_unit="bits", flag="--bit-depth", toml_key="bit_depth",
              low=1, high=32, words="bit depth", help="significant bits of the camera data (e.g. 12)",
              metavar="BITS", in_metadata=True, advertised=False),
    # below 1 nm/s the theory's V0/c underflows (no sliding a camera could see)
    Parameter("v0_m_s", "m/s", "number", lab_unit="mm/s", exponent=-3, flag="--v0-mm-s", toml_key="v0_mm_s",
              low=1e-6, high=1e4, positive=True, words="sliding speed",
              help="sliding speed V0 (mm/s); measured if not given", metavar="MM_S"),
    Parameter("sliding_direction", "", "direction", default="+x", flag="--sliding-direction",
              toml_key="sliding_direction", words="sliding direction",
              help="direction of V0 in the image (default +x); write --sliding-direction=-x", metavar="{+x,-x}"),
    Parameter("nu", "", "number", default=0.46, flag="--nu", toml_key="nu", low=0.0, high=0.5,
              words="Poisson's ratio", help="Poisson's ratio (default 0.46, PDMS)"),
    Parameter("shear_modulus_pa", "Pa", "number", lab_unit="MPa", exponent=6, flag="--shear-modulus-mpa",
              toml_key="shear_modulus_mpa", low=0.0, high=1e5, low_inclusive=False, words="shear modulus",
              help="shear modulus G (MPa)", metavar="MPA"),
    Parameter("contact_area_m2", "m^2", "number", lab_unit="mm²", exponent=-6, flag="--contact-area-mm2",
              toml_key="contact_area_mm2", low=0.0, high=1e6, low_inclusive=False, words="contact area",
              help="nominal contact area A (mm²)", metavar="MM2"),
    # tension positive (docs/theory.md)
    Parameter("sigma_r_over_g", "", "number", default=0.0, flag="--sigma-r-over-g", low=-10.0, high=10.0,
              words="σr/G", help="remote normal stress over G, tension positive (default 0, or "
              "−normal_stress_kpa/G)", metavar="X"),
    Parameter("shear_force", "", "path", flag="--shear-force", toml_key="shear_force_csv",
              words="shear-force trace", help="shear-force trace: time, force (s, N unless the header says); "
              "default: the shear_force_csv of --config, else of the recording.toml next to the data",
              metavar="CSV"),
    Parameter("normal_stress_pa", "Pa", "number", lab_unit="kPa", exponent=3, toml_key="normal_stress_kpa",
              low=0.0, high=1e6, low_inclusive=False, words="normal stress"),
    Parameter("tip_length_m", "m", "number", default=DEFAULT_TIP_LENGTH_M, lab_unit="µm", exponent=-6,
              flag="--tip-length-um", toml_key="tip_length_um", low=0.0, high=1e3, low_inclusive=False,
              words="tip length", help="tip (cohesive) length ℓ of the detached zone's edges (µm, default "
              f"{DEFAULT_TIP_LENGTH_M * 1e6:g}): "
              "the theory judges the edges' slip by their leading singular term within ℓ", metavar="UM"),
    Parameter("description", "", "text", toml_key="description", words="description"),
    # steering (pipeline.steering): what is measured; at most one way of choosing the lines
    Parameter("lines", "", "fractions", flag="--lines", toml_key="lines", words="lines",
              help="space–time lines at these fractions of the contact strip's width, 0 its top edge and 1 "
              "its bottom edge, comma-separated (default 0.25,0.5,0.75)", metavar="F,F,..."),
    Parameter("line_rows", "px", "rows", flag="--line-rows", toml_key="line_rows", words="line rows",
              help="space–time lines through these image rows at the middle column (they then run along the "
              "strip), comma-separated", metavar="ROW,ROW,..."),
    Parameter("roi", "", "path", flag="--roi", toml_key="roi_file", words="ImageJ ROI file",
              help="an ImageJ/Fiji .roi or RoiSet .zip: its line ROIs become the space–time lines, a "
              "rectangle ROI the region analysed", metavar="ROI"),
    Parameter("frames", "", "frames", flag="--frames", toml_key="frames", words="frame range",
              help="analyse only frames START:STOP (Python's rules: STOP excluded, negative from the end); "
              "frame numbers in the outputs count from START, times stay the recording's",
              metavar="START:STOP"),
    Parameter("crop", "px", "crop", flag="--crop", toml_key="crop", words="region",
              help="analyse only columns X0:X1 and rows Y0:Y1 of the frames (pixels)", metavar="X0:X1,Y0:Y1"),
)

#: The kinds parsed by pipeline.steering, and what a message says they must be.
_STEERING_KINDS = {"fractions": "comma-separated fractions", "rows": "comma-separated rows",
                   "frames": "START:STOP", "crop": "X0:X1,Y0:Y1"}

#: The table: SI name -> :class:`Parameter`, in summary.json order.
SPECS: dict[str, Parameter] = {p.name: p for p in _TABLE}

#: name -> (SI unit, default, advertised flag, recording.toml key): the table as summary.json reports it.
PARAMETERS: dict[str, tuple[str, Any, str | None, str | None]] = {
    p.name: (p.unit, p.default, p.flag if p.advertised else None, p.toml_key) for p in _TABLE}

#: recording.toml key -> :class:`Parameter`, in table order.
BY_KEY: dict[str, Parameter] = {p.toml_key: p for p in _TABLE if p.toml_key}

#: The parameters the recording itself may tell (pipeline.io.Metadata), in table order.
METADATA: tuple[str, ...] = tuple(p.name for p in _TABLE if p.in_metadata)

#: The parameters the measurement cannot do without.
REQUIRED: tuple[str, ...] = tuple(p.name for p in _TABLE if p.required)


def to_si(p: Parameter, value: float) -> float:
    """A lab-unit value of ``p`` in SI (exact powers of ten, correctly rounded).

    Examples
    --------
    >>> to_si(SPECS["shear_modulus_pa"], 0.6), to_si(SPECS["v0_m_s"], 0.5)
    (600000.0, 0.0005)
    """
    if p.exponent >= 0:
        return float(value) * 10.0 ** p.exponent
    return float(value) / 10.0 ** -p.exponent


def _is_number(value: Any) -> bool:
    # bool is an int subclass in Python: 'bit_depth = true' must not pass as 1
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def _range_problem(p: Parameter, v: float, lab: bool) -> str | None:
    """Why ``v`` (lab units if ``lab``, else SI) is outside ``p``'s range, in the flag/argument style."""
    low, high = p.low, p.high
    if not lab:
        low, high = to_si(p, low), to_si(p, high)
    if v < low or (v == low and not p.low_inclusive):
        if (p.low == 0 and not p.low_inclusive) or (p.positive and v <= 0):
            return f"must be positive, not {v:.10g}"
        return f"must be at least {low:.10g}, not {v:.10g}"
    if v > high:
        return f"must be at most {high:.10g}, not {v:.10g}"
    return None


def check_parameter(name: str, value: Any, where: str | None = None, *, lab: bool = False) -> Any:
    """Validate one analysis parameter (an argument or a flag); None passes through.

    Parameters
    ----------
    name : str
        A key of :data:`SPECS`.
    value : any
        The value, in SI units (in lab units with ``lab``).
    where : str, optional
        What to name in the error (a flag, a file); defaults to ``name``.
    lab : bool
        ``value`` is in the lab unit of the flag.

    Returns
    -------
    any
        The value (a float for numbers, an int for integers), in the unit given.

    Raises
    ------
    ParameterError
        For a non-number, NaN, infinite, zero/negative or absurd value.

    Examples
    --------
    >>> check_parameter("v0_m_s", 5e-4), check_parameter("v0_m_s", 0.5, "--v0-mm-s", lab=True)
    (0.0005, 0.5)
    """
    where = where or name
    p = SPECS[name]
    if value is None or p.kind in ("path", "text"):
        return value
    if p.kind in _STEERING_KINDS:
        return _steering_value(p, value, where)
    if p.kind == "direction":
        if value not in ("+x", "-x"):
            raise ParameterError(where, f'must be "+x" or "-x", not {value!r}')
        return value
    if p.kind == "integer":
        # a flag arrives as a float ("12" -> 12.0); an argument must be an int already
        whole = isinstance(value, (int, np.integer)) or (lab and _is_number(value) and float(value).is_integer())
        if not _is_number(value) or not whole or not p.low <= value <= p.high:
            raise ParameterError(where, f"must be an integer from {p.low:g} to {p.high:g}, not {value!r}")
        return int(value)
    if not _is_number(value):
        raise ParameterError(where, f"must be a number, not {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(where, f"must be a finite number, not {value!r}")
    problem = _range_problem(p, v, lab)
    if problem:
        raise ParameterError(where, problem)
    return v


def _steering_value(p: Parameter, value: Any, where: str) -> Any:
    """A steering value (text, or a sequence of numbers for lines and rows) parsed and normalised."""
    from . import steering

    if p.kind in ("fractions", "rows") and isinstance(value, (list, tuple, np.ndarray)):
        if not all(_is_number(v) for v in value):
            raise ParameterError(where, f"must be {_STEERING_KINDS[p.kind]}, not {value!r}")
        value = ",".join(repr(float(v)) for v in value)
    if not isinstance(value, str):
        raise ParameterError(where, f"must be {_STEERING_KINDS[p.kind]}, not {value!r}")
    if p.kind == "fractions":
        return steering.parse_fractions(value, where=where)
    if p.kind == "rows":
        return steering.parse_rows(value, where=where)
    if p.kind == "frames":
        r = steering.parse_frame_range(value, where=where)
        return f"{'' if r.start is None else r.start}:{'' if r.stop is None else r.stop}"
    c = steering.parse_crop(value, where=where)
    return f"{c.x0}:{c.x1},{c.y0}:{c.y1}"


def _file_range_problem(p: Parameter, key: str, value: float) -> str | None:
    too_low = value < p.low if p.low_inclusive else value <= p.low
    if not too_low and value <= p.high:
        return None
    if p.low == 0.0 and not p.low_inclusive and value <= 0:
        return f"key '{key}' must be positive, not {value!r}"
    bracket = "[" if p.low_inclusive else "("
    unit = f" {p.lab_unit}" if p.lab_unit else ""
    return (f"key '{key}' = {value!r} is outside the plausible range {bracket}{p.low:g}, {p.high:g}]{unit}"
            + (" (it must be positive)" if p.kind == "number" and value <= 0 < p.low else ""))


def check_file_value(where: str, key: str, value: Any) -> Any:
    """Validate one ``recording.toml`` value (lab units) that is not a path.

    Parameters
    ----------
    where : str
        The file, named in the error.
    key : str
        A ``toml_key`` of the table.
    value : any
        As the TOML parser read it.

    Returns
    -------
    any
        A float for numbers, an int for integers, the text otherwise.

    Raises
    ------
    ConfigError
        A wrong type, a non-finite or out-of-range value, naming the file and the key.

    Examples
    --------
    >>> check_file_value("recording.toml", "pixel_size_um", 2)
    2.0
    """
    p = BY_KEY[key]
    if p.kind in _STEERING_KINDS:
        try:
            return _steering_value(p, value, f"key '{key}'")
        except ParameterError as exc:
            raise ConfigError(where, f"{exc.where}: {exc.problem}") from None
    if p.kind == "text":
        if not isinstance(value, str):
            raise ConfigError(where, f"key '{key}' must be a string, not {type(value).__name__}")
        return value
    if p.kind == "direction":
        if value not in ("+x", "-x"):
            raise ConfigError(where, f"key '{key}' must be \"+x\" or \"-x\", not {escape_for_message(repr(value))}")
        return value
    if not _is_number(value):
        what = "an integer" if p.kind == "integer" else "a number"
        raise ConfigError(where, f"key '{key}' must be {what}, not {type(value).__name__} "
                          f"{escape_for_message(repr(value))}")
    if p.kind == "integer" and not isinstance(value, (int, np.integer)):
        raise ConfigError(where, f"key '{key}' must be an integer, not {value!r}")
    if not math.isfinite(value):
        raise ConfigError(where, f"key '{key}' must be finite, not {value!r}")
    problem = _file_range_problem(p, key, value)
    if problem:
        raise ConfigError(where, problem)
    return int(value) if p.kind == "integer" else float(value)



def missing_message(names: Iterable[str]) -> str:
    """What to say when required values are unknown: all of them, and how to give each.

    Examples
    --------
    >>> missing_message(["pixel_size_m", "frame_interval_s"])  # doctest: +NORMALIZE_WHITESPACE
    "the pixel size and the frame interval are unknown: give --pixel-size-um and
    --frame-interval-ms on the command line or 'pixel_size_um = ...' and
    'frame_interval_ms = ...' in recording.toml"
    """
    specs = [SPECS[n] for n in names]
    what = " and ".join(f"the {p.words}" for p in specs)
    verb = "is" if len(specs) == 1 else "are"
    flags = " and ".join(p.flag for p in specs if p.flag and p.advertised)
    keys = " and ".join(f"'{p.toml_key} = ...'" for p in specs if p.toml_key)
    if flags:
        return f"{what} {verb} unknown: give {flags} on the command line or {keys} in recording.toml"
    return f"{what} {verb} unknown: give {keys} in recording.toml"


# ----------------------------------------------------------------------------- the CLI's flags
def flag_number(text: str) -> "float | str":
    """argparse ``type`` of a numeric flag: a float, or the raw text so that the error names the flag."""
    try:
        return float(text)
    except ValueError:
        return text


def add_flags(group, names: Iterable[str], *, help_override: Mapping[str, str] | None = None) -> None:
    """Add the flags of the parameters ``names`` to an argparse parser or group.

    Parameters
    ----------
    group : argparse.ArgumentParser or argument group
    names : iterable of str
        Keys of :data:`SPECS` (those without a flag are skipped).
    help_override : mapping, optional
        name -> help text where a subcommand means something else by the flag.

    Examples
    --------
    >>> import argparse
    >>> parser = argparse.ArgumentParser()
    >>> add_flags(parser, ["nu", "v0_m_s"])
    >>> parser.parse_args(["--nu", "0.5"]).nu
    0.5
    """
    override = dict(help_override or {})
    for name in names:
        p = SPECS[name]
        if not p.flag:
            continue
        kwargs: dict[str, Any] = {"help": override.get(name, p.help), "dest": _dest(p)}
        if p.metavar:
            kwargs["metavar"] = p.metavar
        if p.kind in ("number", "integer"):
            kwargs["type"] = flag_number
        group.add_argument(p.flag, **kwargs)


def _dest(p: Parameter) -> str:
    return p.flag.removeprefix("--").replace("-", "_")


def kwargs_from_flags(args, names: Iterable[str]) -> dict:
    """The SI keyword arguments of :func:`pipeline.analyze` given as flags.

    Each value is checked in lab units, naming its flag (:class:`ParameterError`, exit 2).

    Examples
    --------
    >>> import argparse
    >>> kwargs_from_flags(argparse.Namespace(pixel_size_um=2.5, nu=None), ["pixel_size_m", "nu"])
    {'pixel_size_m': 2.5e-06}
    """
    out: dict[str, Any] = {}
    for name in names:
        p = SPECS[name]
        if not p.flag:
            continue
        value = getattr(args, _dest(p), None)
        if value is None:
            continue
        value = check_parameter(name, value, p.flag, lab=True)
        out[name] = to_si(p, value) if p.kind == "number" else value
    return out
