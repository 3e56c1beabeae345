"""The sidecar file ``recording.toml``: what the camera does not record.

A recording folder (or the folder holding a recording file) may contain a file
named ``recording.toml`` with flat ``key = value`` lines in **lab units**. Every
key is optional; command-line flags and API arguments override the file.

==================== ======== ============================================ ===================
key                  type     meaning                                      accepted range
==================== ======== ============================================ ===================
``pixel_size_um``    number   size of one pixel in the object plane, µm    1e-3 .. 1e4
``frame_interval_ms`` number  time between two frames, ms                  1e-6 .. 1e6
``bit_depth``        integer  bits of the camera's A/D (12 for a PCO dimax) 1 .. 32
``v0_mm_s``          number   sliding speed V0 (magnitude), mm/s           1e-6 .. 1e4
``sliding_direction`` string  direction of V0 in the image: "+x" or "-x"   "+x", "-x"
``nu``               number   Poisson's ratio of the soft solid            0 .. 0.5
``shear_modulus_mpa`` number  shear modulus G, MPa                         > 0 .. 1e5
``contact_area_mm2`` number   apparent contact area, mm²                   > 0 .. 1e6
``shear_force_csv``  string   shear-force trace (time, force) of the same  an existing regular
                              run, e.g. a Kistler export; relative to the  file in the TOML
                              folder of the TOML file, or absolute         file's folder or below
``normal_stress_kpa`` number  mean contact pressure, kPa (σr/G = −p/G)     > 0 .. 1e6
``tip_length_um``    number   the theory's tip (cohesive) length ℓ, µm     > 0 .. 1e3
``description``      string   free text                                    any
``lines``            array    space–time lines, fractions of the strip's   each in (0, 1)
                              width (0 top edge, 1 bottom edge)
``line_rows``        array    space–time lines through these image rows    rows >= 0
``roi_file``         string   ImageJ ``.roi`` / RoiSet ``.zip``: line ROIs an existing file in
                              are the lines, a rectangle the region        the TOML file's folder
``frames``           string   the frames analysed, "START:STOP"            Python slice rules
``crop``             string   the region analysed, "X0:X1,Y0:Y1" in px     inside the frame
==================== ======== ============================================ ===================

Example::

    # recording.toml
    pixel_size_um = 2.5
    frame_interval_ms = 0.1      # 10 000 frames per second
    bit_depth = 12
    v0_mm_s = 0.5
    sliding_direction = "+x"
    nu = 0.5
    shear_modulus_mpa = 0.3
    contact_area_mm2 = 25
    shear_force_csv = "shear_force.csv"   # next to this file
    description = "PDMS 10:1 on glass lens, R = 25 mm"

Unknown keys, wrong types, non-finite, zero, negative or absurd values, and a
``shear_force_csv`` that names no existing file, raise
:class:`pipeline.errors.ConfigError` naming the file and the key; a value or
key is quoted at most :data:`pipeline.errors.EXCERPT_CHARS` characters long,
control characters escaped.

A TOML file may name a shear-force file only in its own folder or below
(after resolving symbolic links): a recording folder shipped with its
``recording.toml`` cannot make detwave read ``/proc/self/environ``, ``~/.ssh``
or another user's data. A file elsewhere is given with ``--shear-force`` (or
the ``shear_force`` argument), which the user types themselves. The TOML file
itself must be a regular file of at most :data:`TOML_MAX_BYTES`.
:func:`load_config` returns ``shear_force_csv`` as an absolute path.
:func:`config_to_si` converts a validated dict to SI units for the code.
"""
from __future__ import annotations

import difflib
import os
from pathlib import Path
from typing import Any

from .errors import ConfigError, escape_for_message as _esc
from .inputfiles import read_regular_file
from .parameters import BY_KEY, check_file_value, to_si

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, as the 'tomli' package
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = ["SIDECAR_NAME", "KEYS", "TOML_MAX_BYTES", "load_config", "validate_config", "find_sidecar",
           "config_to_si"]

#: the largest recording.toml read (a real one has a few hundred bytes)
TOML_MAX_BYTES = 1 << 20

#: The file name of the sidecar.
SIDECAR_NAME = "recording.toml"

#: The accepted keys, in the order of the parameter table (:data:`pipeline.parameters.BY_KEY`).
KEYS: tuple[str, ...] = tuple(BY_KEY)


def _check_path(where: str, key: str, value: Any, confine: bool) -> str:
    """An existing file, relative to the folder of the TOML file `where`; returned absolute.

    With ``confine`` the file must lie in that folder or below it (real paths).
    """
    if not isinstance(value, str):
        raise ConfigError(where, f"key '{key}' must be a string (a file path), not {type(value).__name__}")
    shown = _esc(repr(value))
    if not value.strip() or "\x00" in value:
        raise ConfigError(where, f"key '{key}' must name a file, not {shown}")
    p = Path(value).expanduser()
    if not p.is_absolute():
        p = Path(where).parent / p
    p = Path(os.path.abspath(p))
    try:
        if confine:
            home = os.path.realpath(Path(os.path.abspath(where)).parent)
            real = os.path.realpath(p)
            if os.path.commonpath([home, real]) != home:
                raise ConfigError(where, f"key '{key}' = {shown} names a file outside the folder of this "
                                  "TOML file; a recording.toml may only name files in its own folder or "
                                  f"below: give that file with {BY_KEY[key].flag} instead")
        exists, is_dir = p.is_file(), p.is_dir()
    except (OSError, ValueError) as exc:  # a name too long for the file system, unencodable characters
        raise ConfigError(where, f"key '{key}' = {shown}: cannot be used as a path "
                          f"({getattr(exc, 'strerror', None) or _esc(exc)})") from None
    if is_dir:
        raise ConfigError(where, f"key '{key}' = {shown} is a folder, not a {BY_KEY[key].words} "
                          f"({_esc(p, limit=300)})")
    if not exists:
        raise ConfigError(where, f"key '{key}' = {shown}: file not found ({_esc(p, limit=300)})")
    return os.fspath(p)


def _check_value(path: str, key: str, value: Any, confine: bool = False) -> Any:
    if BY_KEY[key].kind == "path":
        return _check_path(path, key, value, confine)
    return check_file_value(path, key, value)


def _unknown_key(where: str, key: str, value: Any) -> ConfigError:
    """The error for a key the table does not know, with the closest known key if there is one."""
    # 0.7: a misspelling or a missing unit suffix (pixel_size, bitdepth) is close; another
    # quantity (frame_rate_hz against frame_interval_ms, 0.6) is not
    close = difflib.get_close_matches(key, KEYS, n=1, cutoff=0.7)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    if isinstance(value, dict):
        return ConfigError(where, f"unexpected table [{_esc(key)}]{hint}: recording.toml is flat; "
                           f"known keys: {', '.join(KEYS)}")
    return ConfigError(where, f"unknown key '{_esc(key)}'{hint}; known keys: {', '.join(KEYS)}")


def validate_config(cfg: dict, path: "str | os.PathLike[str]" = "recording.toml", *,
                    confine: bool = False) -> dict:
    """Validate a flat dict of ``recording.toml`` keys (lab units).

    Parameters
    ----------
    cfg : dict
        Key/value pairs as read from the TOML file.
    path : str or path-like
        Where they came from (used in error messages; a relative
        ``shear_force_csv`` is taken relative to its folder).
    confine : bool
        ``shear_force_csv`` must lie in the folder of ``path`` or below
        (:func:`load_config` sets it: a file may not reach outside its folder).

    Returns
    -------
    dict
        The same keys with floats as ``float``, ``bit_depth`` as ``int`` and
        ``shear_force_csv`` as an absolute path.

    Raises
    ------
    ConfigError
        On an unknown key, a wrong type, a non-finite or out-of-range value.
    """
    where = os.fspath(path)
    out: dict[str, Any] = {}
    for key, value in cfg.items():
        if key not in BY_KEY:
            raise _unknown_key(where, key, value)
        out[key] = _check_value(where, key, value, confine)
    return out


def load_config(path: "str | os.PathLike[str]") -> dict:
    """Read and validate a ``recording.toml`` file.

    Parameters
    ----------
    path : str or path-like
        The TOML file.

    Returns
    -------
    dict
        Validated keys in lab units (see the module docstring); absent keys are absent.

    Raises
    ------
    ConfigError
        The file is missing, not a regular file, larger than :data:`TOML_MAX_BYTES`,
        not UTF-8 TOML, or holds an unknown key or a bad value.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "recording.toml").write_text('pixel_size_um = 2.5\\nframe_interval_ms = 0.1\\n')
    >>> load_config(d / "recording.toml")
    {'pixel_size_um': 2.5, 'frame_interval_ms': 0.1}
    """
    p = Path(path)
    raw = read_regular_file(p, max_bytes=TOML_MAX_BYTES, what="TOML file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(p, "is not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(p, f"is not valid TOML: {_esc(exc, limit=200)}") from None
    except RecursionError:
        raise ConfigError(p, "is not a flat recording.toml: its arrays or tables nest too deeply to be read") \
            from None
    return validate_config(data, p, confine=True)


def find_sidecar(recording_path: "str | os.PathLike[str]") -> Path | None:
    """Find the ``recording.toml`` belonging to a recording.

    A folder recording looks inside itself first, then in its parent; a file
    (or the first file / glob of a sequence) looks in its own folder.

    Parameters
    ----------
    recording_path : str or path-like
        What was passed to :func:`pipeline.io.open_recording`.

    Returns
    -------
    Path or None
        The sidecar, or None if there is none.
    """
    p = Path(recording_path)
    candidates: list[Path] = []
    if p.is_dir():
        candidates += [p / SIDECAR_NAME, p.parent / SIDECAR_NAME]
    else:
        # a file, the first file of a sequence, or a glob pattern: the folder holding the data
        candidates.append(p.parent / SIDECAR_NAME)
    for c in candidates:
        if c.is_file():
            return c
    return None


def config_to_si(cfg: dict) -> dict:
    """Convert validated lab-unit keys to SI names and units.

    Only keys present in ``cfg`` appear in the result:
    ``pixel_size_m, frame_interval_s, bit_depth, v0_m_s, sliding_sign`` (+1 for
    "+x", -1 for "-x"), ``nu, shear_modulus_pa, contact_area_m2, normal_stress_pa,
    shear_force_path`` (absolute path of ``shear_force_csv``), ``description``.

    Examples
    --------
    >>> config_to_si({"pixel_size_um": 2.5, "sliding_direction": "-x"})
    {'pixel_size_m': 2.5e-06, 'sliding_sign': -1}
    """
    out: dict[str, Any] = {}
    for key, value in cfg.items():
        p = BY_KEY[key]
        if p.kind == "number":
            out[p.name] = to_si(p, value)
        elif p.kind == "direction":
            out["sliding_sign"] = +1 if value == "+x" else -1
        elif p.kind == "path":
            name = "shear_force_path" if p.name == "shear_force" else p.name
            out[name] = os.path.abspath(os.fspath(value))
        else:
            out[p.name] = value
    return out
