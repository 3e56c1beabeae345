"""Rendering and writing a synthetic recording: scene → camera → frames, plus its sidecars.

:func:`build` assembles the scene (:mod:`.scene`), the camera (:mod:`.camera`)
and the truth (:mod:`.truth`) of a configuration; :func:`render` and
:func:`iter_frames` produce the frames, :func:`write` writes them in one of
:data:`FORMATS` (:mod:`.writers`) with ``recording.toml``, ``truth.json`` and,
on request, the shear-force trace (:mod:`.force`).
"""
from __future__ import annotations

import os
from typing import Iterator

import numpy as np

from ..errors import ParameterError
from .camera import Camera
from .config import SynthConfig
from .force import FORCE_CSV_NAME, force_trace, write_force_csv
from .scene import Scene
from .truth import build_truth
from .writers import (prepare_out_dir, write_b16_sequence, write_pcoraw, write_recording_toml, write_tiff_sequence,
                      write_tiff_stack, write_truth_json)

__all__ = ["FORMATS", "build", "render", "iter_frames", "iter_detached", "strip_fraction", "write",
           "recording_toml_values"]

FORMATS = ("tiff", "sequence", "b16", "pcoraw")


def build(cfg: SynthConfig):
    """The scene, the camera and the truth of a configuration (no frames rendered).

    Examples
    --------
    >>> from pipeline.synth import SynthConfig, build
    >>> scene, camera, truth = build(SynthConfig(width=64, height=32, n_frames=5))
    >>> truth["shape"]
    [5, 32, 64]
    """
    scene = Scene(cfg)
    camera = Camera(cfg)
    return scene, camera, build_truth(scene, camera)


def _frames(scene, camera, progress: bool) -> Iterator[np.ndarray]:
    cfg = scene.cfg
    ideal = cfg.ideal_indices()
    it = ideal
    if progress:
        from tqdm import tqdm

        it = tqdm(ideal, desc="synth", unit="frame", leave=False)
    for i in it:
        t0 = float(i) * cfg.frame_interval_s
        rad, _ = scene.radiance(t0 + 0.5 * cfg.exposure)
        yield camera.expose(rad, t0, int(i))


def iter_frames(cfg: SynthConfig, *, progress: bool = False) -> Iterator[np.ndarray]:
    """Yield the output frames one by one ((h, w) uint16), without holding the recording.

    Identical, frame by frame, to :func:`render` (the noise of each frame is
    seeded by ``(seed, frame index)``).

    Examples
    --------
    >>> from pipeline.synth import SynthConfig, iter_frames
    >>> it = iter_frames(SynthConfig(width=64, height=32, n_frames=1000))
    >>> next(it).shape
    (32, 64)
    """
    scene = Scene(cfg)
    yield from _frames(scene, Camera(cfg), progress)


def iter_detached(cfg: SynthConfig) -> Iterator[np.ndarray]:
    """Yield the true detached fraction of each output frame ((h, w) float32, 0..1).

    The exposure average of the detached zones (so a fast zone is a blurred,
    partial value), zero outside the contact strip; the ground truth for a
    detached-zone mask. The contact strip itself is :func:`strip_fraction`.

    Examples
    --------
    >>> from pipeline.synth import SynthConfig, WaveSpec, iter_detached
    >>> cfg = SynthConfig(width=64, height=32, n_frames=3, waves=[WaveSpec("-", -0.02, 20e-6, t_cross_s=3e-4)])
    >>> d = list(iter_detached(cfg))[1]   # frame 1: the zone is at the centre column
    >>> bool(d[16, 31] > 0.9), bool(d[2, 31] < 0.01)
    (True, True)
    """
    scene = Scene(cfg)
    for i in cfg.ideal_indices():
        t0 = float(i) * cfg.frame_interval_s
        _, det = scene.radiance(t0 + 0.5 * cfg.exposure)
        yield det.astype(np.float32)


def strip_fraction(cfg: SynthConfig) -> np.ndarray:
    """The adhesive contact strip (light region) as a (h, w) float32 fraction 0..1 (soft edges).

    Examples
    --------
    >>> from pipeline.synth import SynthConfig, strip_fraction
    >>> s = strip_fraction(SynthConfig(width=64, height=32))
    >>> s.shape, bool(s[16, 32] > 0.99 and s[0, 32] < 0.01)
    ((32, 64), True)
    """
    return Scene(cfg).strip.astype(np.float32)


def render(cfg: SynthConfig, *, progress: bool = False) -> tuple[np.ndarray, dict]:
    """Render a whole recording in memory.

    Returns
    -------
    frames : numpy.ndarray
        (n_frames, height, width) uint16.
    truth : dict
        What ``truth.json`` holds (see :mod:`pipeline.synth.truth`).

    Examples
    --------
    >>> from pipeline.synth import SynthConfig, WaveSpec, render
    >>> cfg = SynthConfig(width=96, height=32, n_frames=10, frame_interval_s=5e-4,
    ...                   waves=[WaveSpec("-", -0.02, 20e-6, t_cross_s=2.5e-3)])
    >>> frames, truth = render(cfg)
    >>> int(frames.max()) <= 4095, truth["waves"][0]["branch"], truth["waves"][0]["frame_first"] is not None
    (True, '-', True)
    """
    scene, camera, truth = build(cfg)
    frames = np.empty((cfg.n_frames, cfg.height, cfg.width), dtype=np.uint16)
    for j, fr in enumerate(_frames(scene, camera, progress)):
        frames[j] = fr
    return frames, truth


def recording_toml_values(cfg: SynthConfig) -> dict:
    """The flat lab-unit keys of ``recording.toml`` for a config.

    Examples
    --------
    >>> from pipeline.synth import SynthConfig, recording_toml_values
    >>> recording_toml_values(SynthConfig())["pixel_size_um"]
    2.8
    """
    return {
        "pixel_size_um": float(f"{cfg.pixel_size_m * 1e6:.12g}"),
        "frame_interval_ms": float(f"{cfg.frame_interval_s * 1e3:.12g}"),
        "bit_depth": int(cfg.bit_depth),
        "v0_mm_s": float(f"{cfg.v0_m_s * 1e3:.12g}"),
        "sliding_direction": cfg.sliding_direction,
        "nu": float(cfg.nu),
        "description": cfg.description or "synthetic recording (detwave synth)",
    }


def write(cfg: SynthConfig, out_dir: str | os.PathLike, *, fmt: str = "tiff", compress: bool = False,
          prefix: str | None = None, overwrite: bool = False, progress: bool = False,
          sidecar: bool = True, bigtiff: bool | None = None, shear_force: bool | dict = False) -> dict:
    """Render and write a recording with its ``recording.toml`` and ``truth.json``.

    Parameters
    ----------
    cfg : SynthConfig
    out_dir : path
        Folder to create (must be empty or absent unless `overwrite`).
    fmt : {'tiff', 'sequence', 'b16'}
        One multi-page TIFF ``<prefix>.tif``; numbered TIFFs ``<prefix>_000001.tif``;
        or numbered PCO ``.b16`` files.
    compress : bool
        zlib-compress TIFF pages.
    prefix : str, optional
        File name stem (default: the folder's name).
    sidecar : bool
        Write ``recording.toml`` (the truth is always written).
    bigtiff : bool or None
        Multi-page TIFF as BigTIFF (None: only when larger than 3.5 GiB).
    shear_force : bool or dict
        Also write the shear-force trace ``shear_force.csv`` (:func:`force_trace`;
        a dict gives its keyword arguments, e.g. ``shear_modulus_pa``,
        ``contact_area_m2``), reference it from ``recording.toml``
        (``shear_force_csv``, ``shear_modulus_mpa``, ``contact_area_mm2``) and put
        its model and per-wave τ_r/G under ``truth["shear_force"]``.

    Returns
    -------
    dict
        The truth, with ``files`` (names written) added.

    Examples
    --------
    >>> import tempfile, os
    >>> from pipeline.synth import SynthConfig, write
    >>> d = os.path.join(tempfile.mkdtemp(), "rec")
    >>> truth = write(SynthConfig(width=64, height=32, n_frames=4), d, fmt="b16")
    >>> sorted(os.listdir(d))[:2], truth["n_files"]
    (['rec_000001.b16', 'rec_000002.b16'], 4)
    """
    if fmt not in FORMATS:
        raise ParameterError("fmt", f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    out = prepare_out_dir(out_dir, overwrite)
    prefix = prefix or out.name or "recording"
    scene, camera, truth = build(cfg)
    frames = _frames(scene, camera, progress)
    files = _write_frames(out, frames, cfg, fmt, prefix, compress=compress, bigtiff=bigtiff)
    toml = recording_toml_values(cfg)
    if shear_force:
        kw = dict(shear_force) if isinstance(shear_force, dict) else {}
        df = force_trace(cfg, truth, **kw)
        write_force_csv(out / FORCE_CSV_NAME, df)
        truth["shear_force"] = df.attrs["truth"]
        toml["shear_force_csv"] = FORCE_CSV_NAME
        toml["shear_modulus_mpa"] = float(f"{df.attrs['truth']['shear_modulus_mpa']:.12g}")
        toml["contact_area_mm2"] = float(f"{df.attrs['truth']['contact_area_mm2']:.12g}")
    truth["format"] = fmt
    truth["files"] = files if len(files) <= 3 else [files[0], "...", files[-1]]
    truth["n_files"] = len(files)
    if sidecar:
        write_recording_toml(out / "recording.toml", toml)
    write_truth_json(out / "truth.json", truth)
    return truth


def _write_frames(out, frames, cfg: SynthConfig, fmt: str, prefix: str, *, compress: bool, bigtiff) -> list[str]:
    """Write the frames in format ``fmt`` into the folder ``out``; the names of the files written."""
    px = cfg.pixel_size_m
    bw_max = (1 << cfg.bit_depth) - 1
    if cfg.msb_aligned:
        bw_max <<= 16 - cfg.bit_depth
    if fmt == "tiff":
        name = f"{prefix}.tif"
        write_tiff_stack(out / name, frames, n_frames=cfg.n_frames, frame_shape=(cfg.height, cfg.width),
                         pixel_size_m=px, compress=compress, bigtiff=bigtiff)
        files = [name]
    elif fmt == "sequence":
        files = write_tiff_sequence(out, frames, prefix, pixel_size_m=px, compress=compress)
    elif fmt == "pcoraw":
        files = [f"{prefix}.pcoraw"]
        write_pcoraw(out / files[0], frames, frame_interval_s=cfg.frame_interval_s,
                     exposure_s=cfg.exposure_s or cfg.frame_interval_s,
                     pixel_size_m=px)
    else:
        files = write_b16_sequence(out, frames, prefix, bw_max=bw_max)
    return files
